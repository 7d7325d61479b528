// The Galerkin pencil M w = λ G w of one tree level (eq. lin_Bellman3 with the Gram matrix of a
// non-orthonormal basis; dwplan/planning/galerkin_planner.hpp): dense by Cholesky reduction,
// sparse by shift-invert inverse iteration.
#include <Eigen/Dense>
#include <Eigen/SparseCore>
#include <Eigen/UmfPackSupport>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <complex>
#include <limits>
#include <sstream>
#include <type_traits>

#include "dwplan/error.hpp"
#include "dwplan/planning/galerkin_planner.hpp"

namespace dwplan {
namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

/// λ = wᵀ M w / wᵀ G w and the verified residual ‖M w − λ G w‖ / ‖G w‖ of a pencil pair.
template <class MatM, class MatG>
void rayleigh(const MatM& M, const MatG& G, const Eigen::VectorXd& w, double& lambda,
              double& residual) {
  const Eigen::VectorXd mw = M * w;
  const Eigen::VectorXd gw = G * w;
  const double wgw = w.dot(gw);
  lambda = wgw != 0 ? w.dot(mw) / wgw : std::numeric_limits<double>::quiet_NaN();
  const double norm_gw = gw.norm();
  residual = norm_gw > 0 && std::isfinite(lambda) ? (mw - lambda * gw).norm() / norm_gw
                                                  : std::numeric_limits<double>::infinity();
}

bool lu_ok(const Eigen::UmfPackLU<SparseMatrixD>& lu) { return lu.info() == Eigen::Success; }
bool lu_ok(const Eigen::PartialPivLU<Eigen::MatrixXd>&) { return true; }  // checked by the solve

constexpr int kStallSteps = 25;  // inverse_iteration's stall rule (see there)

/// Inverse iteration x ← (M − σ G)⁻¹ G x from `start` (validated by the caller), LU of type LU.
template <class Mat, class LU>
PencilSolution inverse_iteration(const Mat& M, const Mat& G, const Eigen::VectorXd& start,
                                 double tolerance, int max_iterations, int max_refactorizations,
                                 double initial_shift = std::numeric_limits<double>::quiet_NaN()) {
  const auto t0 = std::chrono::steady_clock::now();
  PencilSolution out;
  Eigen::VectorXd x = start / start.norm();
  double rho = 0, residual = 0;
  rayleigh(M, G, x, rho, residual);
  out.w = x;
  out.lambda = rho;
  out.residual = residual;
  if (residual <= tolerance) {
    out.status = EigenStatus::converged;
    out.seconds = seconds_since(t0);
    return out;
  }
  if (!std::isfinite(rho)) {
    out.status = EigenStatus::numerical_issue;
    out.message = "the start's Rayleigh quotient is not finite";
    out.seconds = seconds_since(t0);
    return out;
  }
  // σ just above the warm start's quotient: the warm start's eigenvalue is the coarser level's,
  // a Ritz value of a subspace, hence (nearly) below λ̂_j; the residual bounds the distance.
  auto shift_for = [](double quotient, double res) {
    return quotient + std::max(2.0 * res, 1e-10 * std::max(std::abs(quotient), 1e-300));
  };
  double sigma = std::isnan(initial_shift) ? shift_for(rho, residual) : initial_shift;
  Mat shifted;  // UmfPackLU reads the factorized matrix again in solve(): keep it alive
  LU lu;
  auto factorize = [&](double s) {
    shifted = M - s * G;
    if constexpr (std::is_same_v<Mat, SparseMatrixD>) shifted.makeCompressed();
    lu.compute(shifted);
    ++out.factorizations;
    return lu_ok(lu) && std::isfinite(s);
  };
  std::ostringstream detail;
  bool converged = false, issue = false;
  if (!factorize(sigma)) {
    issue = true;
    detail << "LU factorization of (M - sigma G) failed at sigma = " << sigma;
  }
  double previous = residual;
  double best = residual;
  int since_best = 0;
  bool stalled = false;
  for (int k = 0; !issue && k < max_iterations; ++k) {
    const Eigen::VectorXd gx = G * x;
    Eigen::VectorXd next = lu.solve(gx);
    ++out.iterations;
    if (!lu_ok(lu) || !next.allFinite() || !(next.norm() > 0)) {
      issue = true;
      detail << "LU solve failed or produced NaN/Inf at iteration " << k + 1;
      break;
    }
    next /= next.norm();
    if (next.dot(x) < 0) next = -next;
    x = next;
    rayleigh(M, G, x, rho, residual);
    if (residual <= tolerance) {
      converged = true;
      break;
    }
    // A residual that has not dropped by 10 % in kStallSteps steps, with the shift already moved,
    // sits on the pencil's round-off floor (cond(G_j) reaches 1e11 at fine localized levels):
    // further steps change nothing but the time (measured, depth-5 fractal task: level 11, 2,499
    // bases, 300 dense steps per solve and three solves, 32 s of a 46 s plan).
    if (residual < 0.9 * best) {
      best = residual;
      since_best = 0;
    } else if (++since_best >= kStallSteps && out.factorizations > 1) {
      stalled = true;
      break;
    }
    // Stalling (less than a halving per step) with the shift far from the quotient: move σ next
    // to the current quotient (Rayleigh-quotient iteration, a few factorizations at most).
    if (residual > 0.5 * previous && out.factorizations <= max_refactorizations) {
      const double candidate = shift_for(rho, residual);
      if (std::abs(sigma - candidate) > 0.5 * std::abs(sigma - rho)) {
        sigma = candidate;
        if (!factorize(sigma)) {
          issue = true;
          detail << "LU factorization failed at sigma = " << sigma;
          break;
        }
      }
    }
    previous = residual;
  }
  const Eigen::VectorXd& s = start;
  if (x.dot(s) < 0) x = -x;
  out.w = x;
  out.lambda = rho;
  out.residual = residual;
  if (issue) {
    out.status = EigenStatus::numerical_issue;
  } else if (converged) {
    out.status = EigenStatus::converged;
  } else {
    out.status = EigenStatus::not_converged;
    detail << "residual " << residual << " after " << out.iterations << " inverse iterations ("
           << out.factorizations << " factorizations), tolerance " << tolerance
           << (stalled ? " (stalled: no 10 % gain in the last steps)" : "");
  }
  out.message = detail.str();
  out.seconds = seconds_since(t0);
  return out;
}

}  // namespace

PencilSolution solve_pencil_dense(const Eigen::MatrixXd& M, const Eigen::MatrixXd& G,
                                  double tolerance) {
  const auto t0 = std::chrono::steady_clock::now();
  const Eigen::Index n = M.rows();
  DWPLAN_REQUIRE(n > 0 && M.cols() == n && G.rows() == n && G.cols() == n,
                 "solve_pencil_dense: M is " << M.rows() << "x" << M.cols() << ", G is " << G.rows()
                                             << "x" << G.cols()
                                             << " (square, same size, non-empty)");
  DWPLAN_REQUIRE(tolerance > 0, "solve_pencil_dense: tolerance = " << tolerance << " must be > 0");
  PencilSolution out;
  out.residual = std::numeric_limits<double>::infinity();
  // S has the pencil's eigenvalues: L⁻¹ M L⁻ᵀ for a symmetric G = L Lᵀ, else (a balanced
  // pencil, G' = D⁻¹ G D) G⁻¹ M by an LU.
  Eigen::MatrixXd S;
  if (G.isApprox(G.transpose(), 0.0)) {
    const Eigen::LLT<Eigen::MatrixXd> llt(G);
    if (llt.info() != Eigen::Success) {
      out.status = EigenStatus::numerical_issue;
      out.message = "Cholesky of the Gram matrix failed (not numerically positive definite)";
      out.seconds = seconds_since(t0);
      return out;
    }
    const auto L = llt.matrixL();
    const Eigen::MatrixXd X = L.solve(M);
    S = L.solve(X.transpose()).transpose();
  } else {
    S = Eigen::PartialPivLU<Eigen::MatrixXd>(G).solve(M);
  }
  // Eigenvalues only (Hessenberg QR, ~10 n³, vs ~25 n³ with the vectors); the top vector then
  // comes from inverse iteration on the pencil itself at σ next to the top eigenvalue, which also
  // avoids the accuracy lost in the reduction when cond(G) is large.
  const Eigen::EigenSolver<Eigen::MatrixXd> es(S, false);
  if (es.info() != Eigen::Success) {
    out.status = EigenStatus::numerical_issue;
    out.message = "EigenSolver failed on L^-1 M L^-T";
    out.seconds = seconds_since(t0);
    return out;
  }
  Eigen::Index top = 0;
  for (Eigen::Index i = 1; i < n; ++i)
    if (es.eigenvalues()[i].real() > es.eigenvalues()[top].real()) top = i;
  const std::complex<double> mu = es.eigenvalues()[top];
  const double sigma = mu.real() + 1e-10 * std::max(std::abs(mu.real()), 1e-300);
  const PencilSolution polished =
      inverse_iteration<Eigen::MatrixXd, Eigen::PartialPivLU<Eigen::MatrixXd>>(
          M, G, Eigen::VectorXd::Ones(n), tolerance, 20, 2, sigma);
  Eigen::VectorXd w = polished.w;
  out.w = w;
  out.lambda = polished.lambda;
  out.residual = polished.residual;
  out.iterations = polished.iterations;
  out.factorizations = polished.factorizations;
  // Dense results are exact to working precision: allow the round-off of the reduction.
  const double noise = 1000.0 * static_cast<double>(n) * std::numeric_limits<double>::epsilon() *
                       std::max(S.norm(), 1.0);
  if (std::abs(mu.imag()) > 1e-8 * std::abs(mu)) {
    std::ostringstream m;
    m << "complex top eigenvalue " << mu.real() << (mu.imag() < 0 ? " - " : " + ")
      << std::abs(mu.imag()) << "i of the Galerkin pencil";
    out.status = EigenStatus::numerical_issue;
    out.message = m.str();
  } else if (!w.allFinite() || !std::isfinite(out.residual)) {
    out.status = EigenStatus::numerical_issue;
    out.message = "the dense pencil eigenvector is not finite";
  } else if (out.residual <= std::max(tolerance, noise)) {
    out.status = EigenStatus::converged;
  } else {
    std::ostringstream m;
    m << "dense pencil residual " << out.residual << " above max(tolerance, round-off) "
      << std::max(tolerance, noise) << " (ill-conditioned Gram matrix)";
    out.status = EigenStatus::numerical_issue;
    out.message = m.str();
  }
  out.seconds = seconds_since(t0);
  return out;
}

PencilSolution solve_pencil_shift_invert(const SparseMatrixD& M, const SparseMatrixD& G,
                                         const Eigen::VectorXd& start, double tolerance,
                                         int max_iterations, int max_refactorizations,
                                         double initial_shift) {
  const Eigen::Index n = M.rows();
  DWPLAN_REQUIRE(n > 0 && M.cols() == n && G.rows() == n && G.cols() == n,
                 "solve_pencil_shift_invert: M is " << M.rows() << "x" << M.cols() << ", G is "
                                                    << G.rows() << "x" << G.cols()
                                                    << " (square, same size, non-empty)");
  DWPLAN_REQUIRE(
      start.size() == n && start.allFinite() && start.norm() > 0,
      "solve_pencil_shift_invert: start must have " << n << " finite entries, not all 0");
  DWPLAN_REQUIRE(tolerance > 0,
                 "solve_pencil_shift_invert: tolerance = " << tolerance << " must be > 0");
  DWPLAN_REQUIRE(max_iterations >= 1, "solve_pencil_shift_invert: max_iterations = "
                                          << max_iterations << " must be >= 1");
  DWPLAN_REQUIRE(max_refactorizations >= 0, "solve_pencil_shift_invert: max_refactorizations = "
                                                << max_refactorizations << " must be >= 0");
  return inverse_iteration<SparseMatrixD, Eigen::UmfPackLU<SparseMatrixD>>(
      M, G, start, tolerance, max_iterations, max_refactorizations, initial_shift);
}

PencilSolution solve_pencil_dense_shift_invert(const Eigen::MatrixXd& M, const Eigen::MatrixXd& G,
                                               const Eigen::VectorXd& start, double tolerance,
                                               int max_iterations, int max_refactorizations,
                                               double initial_shift) {
  const Eigen::Index n = M.rows();
  DWPLAN_REQUIRE(n > 0 && M.cols() == n && G.rows() == n && G.cols() == n,
                 "solve_pencil_dense_shift_invert: M is "
                     << M.rows() << "x" << M.cols() << ", G is " << G.rows() << "x" << G.cols()
                     << " (square, same size, non-empty)");
  DWPLAN_REQUIRE(
      start.size() == n && start.allFinite() && start.norm() > 0,
      "solve_pencil_dense_shift_invert: start must have " << n << " finite entries, not all 0");
  DWPLAN_REQUIRE(tolerance > 0,
                 "solve_pencil_dense_shift_invert: tolerance = " << tolerance << " must be > 0");
  DWPLAN_REQUIRE(max_iterations >= 1, "solve_pencil_dense_shift_invert: max_iterations = "
                                          << max_iterations << " must be >= 1");
  DWPLAN_REQUIRE(max_refactorizations >= 0,
                 "solve_pencil_dense_shift_invert: max_refactorizations = " << max_refactorizations
                                                                            << " must be >= 0");
  return inverse_iteration<Eigen::MatrixXd, Eigen::PartialPivLU<Eigen::MatrixXd>>(
      M, G, start, tolerance, max_iterations, max_refactorizations, initial_shift);
}

}  // namespace dwplan
