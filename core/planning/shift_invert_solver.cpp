#include <Eigen/SparseCore>
#include <Eigen/UmfPackSupport>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "dwplan/error.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "perron_common.hpp"

namespace dwplan {
namespace {

using ColMatrix = Eigen::SparseMatrix<double, Eigen::ColMajor, int>;

// Collatz–Wielandt bounds min/max over x_i > 0 of (A x)_i / x_i; for a nonnegative A and x > 0
// they enclose the Perron root.
void collatz_wielandt(const Eigen::VectorXd& x, const Eigen::VectorXd& y, double& lo, double& hi) {
  lo = std::numeric_limits<double>::infinity();
  hi = -std::numeric_limits<double>::infinity();
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    if (x[i] > 0) {
      const double ratio = y[i] / x[i];
      lo = std::min(lo, ratio);
      hi = std::max(hi, ratio);
    }
  }
}

}  // namespace

EigenResult shift_invert(const QPOperator& A, const EigenOptions& options) {
  detail::WallTimer timer;
  const Eigen::Index n = A.rows();
  options.validate(n);
  EigenResult result;
  const TransitionMatrix qp = qp_matrix(A.P(), A.weights());
  // Gershgorin: λ ≤ max row sum of the nonnegative Q P.
  double row_sum_max = 0;
  for (Eigen::Index i = 0; i < n; ++i) row_sum_max = std::max(row_sum_max, qp.row(i).sum());

  Eigen::VectorXd x = detail::start_vector(options, n).cwiseAbs();
  x /= x.norm();
  Eigen::VectorXd y(n);
  A.perform_op(x.data(), y.data());
  ++result.matvecs;
  double lo = 0, hi = 0;
  collatz_wielandt(x, y, lo, hi);
  const bool start_positive = (x.array() > 0).all();
  double upper = start_positive ? std::min(hi, row_sum_max) : row_sum_max;
  if (!(upper > 0)) {
    result.status = EigenStatus::numerical_issue;
    result.message = "shift_invert: Q P has no positive row sum";
    result.residual = std::numeric_limits<double>::infinity();
    result.seconds = timer.seconds();
    return result;
  }
  double sigma = upper * (1 + options.shift_margin);
  // A known λ (EigenOptions::eigenvalue_hint): start next to it, from above.
  if (options.eigenvalue_hint > 0) {
    const double hinted = options.eigenvalue_hint * (1 + 1e-8);
    if (start_positive && hinted < sigma && hinted > lo) sigma = hinted;
  }

  const ColMatrix identity = [&] {
    ColMatrix I(n, n);
    I.setIdentity();
    return I;
  }();
  const ColMatrix qp_col = qp;
  // UmfPackLU keeps a reference to the factorized matrix (umfpack_di_solve reads it again), so
  // the shifted matrix must outlive every solve.
  ColMatrix M;
  Eigen::UmfPackLU<ColMatrix> lu;
  auto factorize = [&](double shift) {
    M = shift * identity - qp_col;
    M.makeCompressed();
    lu.compute(M);
    ++result.factorizations;
    return lu.info() == Eigen::Success;
  };
  std::ostringstream detail;
  if (!factorize(sigma)) {
    detail << "UMFPACK factorization of (sigma I - Q P) failed at sigma = " << sigma;
    result.status = EigenStatus::numerical_issue;
    result.message = detail.str();
    result.residual = std::numeric_limits<double>::infinity();
    result.seconds = timer.seconds();
    return result;
  }
  bool converged = false, issue = false;
  double lambda = 0, residual = std::numeric_limits<double>::infinity();
  for (int k = 0; k < options.max_iterations; ++k) {
    Eigen::VectorXd next = lu.solve(x);
    ++result.iterations;
    if (lu.info() != Eigen::Success || !next.allFinite() || !(next.norm() > 0)) {
      issue = true;
      detail << "UMFPACK solve failed or produced NaN/Inf at iteration " << k + 1;
      break;
    }
    if (next.sum() < 0) next = -next;
    x = next / next.norm();
    A.perform_op(x.data(), y.data());
    ++result.matvecs;
    lambda = x.dot(y);
    residual = (y - lambda * x).norm();
    if (residual <= options.tolerance) {
      converged = true;
      break;
    }
    // Move σ towards λ from above while that halves the distance or better.
    collatz_wielandt(x, y, lo, hi);
    if (result.factorizations <= options.max_refactorizations && std::isfinite(hi) &&
        std::isfinite(lo)) {
      const double candidate = hi + std::max(2.0 * (hi - lo), 1e-9 * std::abs(hi));
      if (candidate < sigma && sigma - candidate >= 0.5 * (sigma - lambda)) {
        if (!factorize(candidate)) {
          issue = true;
          detail << "UMFPACK factorization failed at sigma = " << candidate;
          break;
        }
        sigma = candidate;
      }
    }
  }
  result.z = x;
  result.lambda = lambda;
  result.residual = residual;
  detail::finalize(A, options, converged, true, detail.str(), result);
  if (issue) result.status = EigenStatus::numerical_issue;
  result.seconds = timer.seconds();
  return result;
}

}  // namespace dwplan
