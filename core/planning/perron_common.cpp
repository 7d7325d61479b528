#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "dwplan/error.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "perron_common.hpp"

namespace dwplan {

const char* to_string(EigenStatus status) {
  switch (status) {
    case EigenStatus::converged:
      return "converged";
    case EigenStatus::not_converged:
      return "not_converged";
    case EigenStatus::numerical_issue:
      return "numerical_issue";
  }
  return "unknown";
}

std::ostream& operator<<(std::ostream& out, EigenStatus status) { return out << to_string(status); }

const char* to_string(PerronSolver solver) {
  switch (solver) {
    case PerronSolver::power:
      return "power";
    case PerronSolver::arnoldi_spectra:
      return "arnoldi_spectra";
    case PerronSolver::arnoldi_arpack:
      return "arnoldi_arpack";
    case PerronSolver::lanczos:
      return "lanczos";
    case PerronSolver::shift_invert:
      return "shift_invert";
    case PerronSolver::dense:
      return "dense";
  }
  return "unknown";
}

PerronSolver parse_perron_solver(const std::string& name) {
  for (PerronSolver s :
       {PerronSolver::power, PerronSolver::arnoldi_spectra, PerronSolver::arnoldi_arpack,
        PerronSolver::lanczos, PerronSolver::shift_invert, PerronSolver::dense})
    if (name == to_string(s)) return s;
  DWPLAN_REQUIRE(false, "unknown solver '" << name
                                           << "' (expected power, arnoldi_spectra, arnoldi_arpack,"
                                              " lanczos, shift_invert or dense)");
}

void EigenOptions::validate(std::int64_t n) const {
  DWPLAN_REQUIRE(n >= 1, "eigensolver: operator has " << n << " rows, need >= 1");
  DWPLAN_REQUIRE(std::isfinite(tolerance) && tolerance > 0,
                 "EigenOptions.tolerance = " << tolerance << " must be > 0");
  DWPLAN_REQUIRE(max_iterations >= 1,
                 "EigenOptions.max_iterations = " << max_iterations << " must be >= 1");
  if (start.size() != 0) {
    DWPLAN_REQUIRE(start.size() == n,
                   "EigenOptions.start has " << start.size() << " values, operator has " << n);
    DWPLAN_REQUIRE(start.allFinite(), "EigenOptions.start holds NaN or Inf");
    DWPLAN_REQUIRE(start.cwiseAbs().maxCoeff() > 0, "EigenOptions.start is the zero vector");
  }
  DWPLAN_REQUIRE(krylov_dimension == 0 || (krylov_dimension >= 3 && krylov_dimension <= n),
                 "EigenOptions.krylov_dimension = " << krylov_dimension
                                                    << " must be 0 or in [3, n = " << n << "]");
  DWPLAN_REQUIRE(std::isfinite(positivity_tolerance) && positivity_tolerance >= 0,
                 "EigenOptions.positivity_tolerance = " << positivity_tolerance << " must be >= 0");
  DWPLAN_REQUIRE(std::isfinite(shift_margin) && shift_margin > 0,
                 "EigenOptions.shift_margin = " << shift_margin << " must be > 0");
  DWPLAN_REQUIRE(max_refactorizations >= 0,
                 "EigenOptions.max_refactorizations = " << max_refactorizations << " must be >= 0");
  DWPLAN_REQUIRE(
      std::isfinite(eigenvalue_hint) && eigenvalue_hint >= 0,
      "EigenOptions.eigenvalue_hint = " << eigenvalue_hint << " must be finite and >= 0");
}

namespace detail {

Eigen::VectorXd start_vector(const EigenOptions& options, Eigen::Index n) {
  if (options.start.size() == 0) return Eigen::VectorXd::Ones(n);
  return options.start;
}

int krylov_dimension(const EigenOptions& options, Eigen::Index n) {
  if (options.krylov_dimension > 0) return options.krylov_dimension;
  return static_cast<int>(std::min<Eigen::Index>(n, 20));
}

void verify_residual(const LinearOperator& A, EigenResult& result) {
  const Eigen::VectorXd& z = result.z;
  Eigen::VectorXd y(z.size());
  A.perform_op(z.data(), y.data());
  ++result.matvecs;
  const double zz = z.squaredNorm();
  result.lambda = z.dot(y) / zz;
  result.residual = (y - result.lambda * z).norm() / std::sqrt(zz);
}

void finalize(const LinearOperator& A, const EigenOptions& options, bool claimed,
              bool residual_known, const std::string& detail, EigenResult& result) {
  auto fail = [&](EigenStatus status, const std::string& why) {
    result.status = status;
    result.message = detail.empty() ? why : detail + ": " + why;
  };
  if (result.z.size() == 0) {
    result.residual = std::numeric_limits<double>::infinity();
    fail(claimed ? EigenStatus::numerical_issue : EigenStatus::not_converged,
         "no eigenvector approximation available");
    return;
  }
  if (!result.z.allFinite()) {
    result.residual = std::numeric_limits<double>::infinity();
    fail(EigenStatus::numerical_issue, "eigenvector holds NaN or Inf");
    return;
  }
  bool changed = false;
  Eigen::VectorXd& z = result.z;
  if (options.perron) {
    if (z.sum() < 0) z = -z;  // the sign flip leaves the residual unchanged
    const double zmax = z.maxCoeff();
    if (!(zmax > 0)) {
      fail(EigenStatus::numerical_issue, "eigenvector has no positive entry");
      return;
    }
    Eigen::Index imin = 0;
    const double zmin = z.minCoeff(&imin);
    if (zmin < -options.positivity_tolerance * zmax) {
      std::ostringstream why;
      why << "not a Perron vector: z[" << imin << "] = " << zmin / zmax << " · max z is below -"
          << options.positivity_tolerance << " (positivity_tolerance)";
      if (!residual_known) verify_residual(A, result);
      fail(EigenStatus::numerical_issue, why.str());
      return;
    }
    if (zmin <= 0) {
      double smallest_positive = zmax;
      for (Eigen::Index n = 0; n < z.size(); ++n)
        if (z[n] > 0) smallest_positive = std::min(smallest_positive, z[n]);
      for (Eigen::Index n = 0; n < z.size(); ++n)
        if (z[n] <= 0) {
          z[n] = smallest_positive;
          ++result.nonpositive;
        }
      changed = true;
    }
    z /= z.maxCoeff();  // scaling leaves λ and the relative residual unchanged
  }
  if (changed || !residual_known) verify_residual(A, result);
  if (!std::isfinite(result.lambda) || !std::isfinite(result.residual)) {
    fail(EigenStatus::numerical_issue, "eigenvalue or residual is not finite");
    return;
  }
  if (result.residual <= options.tolerance) {
    result.status = EigenStatus::converged;
    result.message = detail;
    return;
  }
  std::ostringstream why;
  why << "verified residual " << result.residual << " > tolerance " << options.tolerance;
  if (claimed)
    fail(EigenStatus::numerical_issue, "library reported convergence but " + why.str());
  else
    fail(EigenStatus::not_converged, why.str());
}

}  // namespace detail

EigenResult dense_eigen(const Eigen::MatrixXd& A, const EigenOptions& options) {
  detail::WallTimer timer;
  DWPLAN_REQUIRE(A.rows() == A.cols(),
                 "dense_eigen: matrix is " << A.rows() << " x " << A.cols() << ", must be square");
  options.validate(A.rows());
  DWPLAN_REQUIRE(A.allFinite(), "dense_eigen: matrix holds NaN or Inf");
  EigenResult result;
  DenseOperator op(A);
  Eigen::EigenSolver<Eigen::MatrixXd> solver(A, true);
  if (solver.info() != Eigen::Success) {
    result.status = EigenStatus::numerical_issue;
    result.message = "Eigen::EigenSolver failed (QR algorithm did not converge)";
    result.residual = std::numeric_limits<double>::infinity();
    result.seconds = timer.seconds();
    return result;
  }
  const auto& values = solver.eigenvalues();
  Eigen::Index best = 0;
  for (Eigen::Index i = 1; i < values.size(); ++i)
    if (values[i].real() > values[best].real()) best = i;
  result.iterations = 1;
  if (std::abs(values[best].imag()) > 1e-8 * std::abs(values[best])) {
    std::ostringstream why;
    why << "top eigenvalue is complex: " << values[best].real() << " + " << values[best].imag()
        << "i";
    result.status = EigenStatus::numerical_issue;
    result.message = why.str();
    result.lambda = values[best].real();
    result.residual = std::numeric_limits<double>::infinity();
    result.seconds = timer.seconds();
    return result;
  }
  result.z = solver.eigenvectors().col(best).real();
  EigenOptions dense_options = options;
  const double working_precision =
      1000.0 * static_cast<double>(A.rows()) * std::numeric_limits<double>::epsilon() * A.norm();
  dense_options.tolerance = std::max(options.tolerance, working_precision);
  detail::finalize(op, dense_options, true, false, "", result);
  result.seconds = timer.seconds();
  return result;
}

EigenResult solve_perron(PerronSolver solver, const QPOperator& A, const EigenOptions& options) {
  switch (solver) {
    case PerronSolver::power:
      return power_iteration(A, options);
    case PerronSolver::arnoldi_spectra:
      return arnoldi_spectra(A, options);
    case PerronSolver::arnoldi_arpack:
      return arnoldi_arpack(A, options);
    case PerronSolver::lanczos: {
      ReversibilityCheck check = detect_reversibility(A.P());
      DWPLAN_REQUIRE(check.reversible, "lanczos: the chain is not reversible ("
                                           << check.message
                                           << "); Q P is not known to be similar to a symmetric "
                                              "matrix, choose another solver");
      return lanczos_reversible(A, check.r, options);
    }
    case PerronSolver::shift_invert:
      return shift_invert(A, options);
    case PerronSolver::dense: {
      DWPLAN_REQUIRE(A.rows() <= 5000,
                     "dense solver: " << A.rows() << " states is above the limit of 5000");
      Eigen::MatrixXd dense = Eigen::MatrixXd(qp_matrix(A.P(), A.weights()));
      return dense_eigen(dense, options);
    }
  }
  DWPLAN_DEMAND(false, "unhandled PerronSolver " << static_cast<int>(solver));
}

}  // namespace dwplan
