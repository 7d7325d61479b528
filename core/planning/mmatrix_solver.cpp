// Cholesky of the symmetrized Bellman M-matrix, else LU (dwplan/planning/mmatrix_solver.hpp).
#include "dwplan/planning/mmatrix_solver.hpp"

#include <Eigen/CholmodSupport>
#include <Eigen/UmfPackSupport>

#include <algorithm>
#include <cmath>
#include <limits>

#include "dwplan/error.hpp"

namespace dwplan {
namespace {

using ColMatrix = Eigen::SparseMatrix<double>;
using RowMatrix = MMatrixSolver::RowMatrix;

// The centred log μ may span this much either way: S's entries μ_n M_nm and the Cholesky
// factor's products stay inside double's range (e^{±709}) with room for M's own entries.
constexpr double kMaxLogMeasure = 650;
constexpr double kRowTolerance = 1e-9;
// diag(μ) M must be symmetric to this (relative, per entry pair) for the Cholesky: the row check
// alone cannot see a slightly different matrix when M is nearly singular (the goal balls' shifts
// sit 1e-10 above the root), so the symmetry is checked before factorizing.
constexpr double kSymmetryTolerance = 1e-12;

// max over stored off-diagonal pairs of |μ_n M_nm − μ_m M_mn| / max(|·|, |·|); infinity when the
// pattern is not symmetric. Rows must have sorted columns (Eigen's compressed storage).
double asymmetry(const RowMatrix& M, const Eigen::VectorXd& mu) {
  const int* outer = M.outerIndexPtr();
  const int* inner = M.innerIndexPtr();
  const double* value = M.valuePtr();
  double worst = 0;
  for (Eigen::Index n = 0; n < M.rows(); ++n)
    for (int k = outer[n]; k < outer[n + 1]; ++k) {
      const int m = inner[k];
      if (m <= n) continue;  // each pair once, from its upper entry
      const int* it = std::lower_bound(inner + outer[m], inner + outer[m + 1], static_cast<int>(n));
      if (it == inner + outer[m + 1] || *it != n) {
        if (value[k] != 0) return std::numeric_limits<double>::infinity();
        continue;
      }
      const double forward = mu[n] * value[k], backward = mu[m] * value[it - inner];
      const double scale = std::max(std::abs(forward), std::abs(backward));
      if (scale > 0) worst = std::max(worst, std::abs(forward - backward) / scale);
    }
  return worst;
}

// |M x − b|_n ≤ kRowTolerance (|M| |x| + |b|)_n for every row, all finite.
bool rows_check(const RowMatrix& M, const Eigen::VectorXd& x, const Eigen::VectorXd& b) {
  if (x.size() != M.cols() || !x.allFinite()) return false;
  for (Eigen::Index n = 0; n < M.outerSize(); ++n) {
    double residual = -b[n], scale = std::abs(b[n]);
    for (RowMatrix::InnerIterator it(M, n); it; ++it) {
      residual += it.value() * x[it.col()];
      scale += std::abs(it.value() * x[it.col()]);
    }
    if (!(std::abs(residual) <= kRowTolerance * scale)) return false;
  }
  return true;
}

}  // namespace

struct MMatrixSolver::Impl {
  RowMatrix M;              // by rows, as assembled
  ColMatrix M_columns;      // for the LU only (UmfPackLU reads it again in solve(): kept alive)
  Eigen::VectorXd measure;  // μ, centred (empty: no symmetric path)
  Eigen::CholmodSimplicialLLT<ColMatrix, Eigen::Lower> cholesky;
  Eigen::UmfPackLU<ColMatrix> lu;
  bool cholesky_ok = false, lu_done = false, lu_ok = false;
  const char* method = "";

  bool factorize_lu() {
    if (!lu_done) {
      M_columns = M;
      lu.compute(M_columns);
      lu_done = true;
      lu_ok = lu.info() == Eigen::Success;
    }
    return lu_ok;
  }
};

MMatrixSolver::MMatrixSolver() : impl_(std::make_unique<Impl>()) {}
MMatrixSolver::~MMatrixSolver() = default;

bool MMatrixSolver::factorize(const RowMatrix& M, const Eigen::VectorXd& log_measure) {
  RowMatrix copy = M;
  return factorize(std::move(copy), log_measure);
}

bool MMatrixSolver::factorize(RowMatrix&& M, const Eigen::VectorXd& log_measure) {
  DWPLAN_REQUIRE(M.rows() == M.cols(), "MMatrixSolver: M is " << M.rows() << " x " << M.cols());
  DWPLAN_REQUIRE(log_measure.size() == 0 || log_measure.size() == M.rows(),
                 "MMatrixSolver: the measure has " << log_measure.size() << " entries for "
                                                   << M.rows() << " rows");
  impl_ = std::make_unique<Impl>();
  Impl& s = *impl_;
  s.M.swap(M);  // Eigen 3.4's SparseMatrix has no move constructor: swap, not copy
  s.M.makeCompressed();
  if (log_measure.size() > 0 && log_measure.allFinite()) {
    const double centre = 0.5 * (log_measure.maxCoeff() + log_measure.minCoeff());
    if (log_measure.maxCoeff() - centre <= kMaxLogMeasure)
      s.measure = (log_measure.array() - centre).exp().matrix();
    if (s.measure.size() > 0 && !(asymmetry(s.M, s.measure) <= kSymmetryTolerance))
      s.measure.resize(0);  // not symmetrized by this measure: the LU
    if (s.measure.size() > 0) {
      // The lower triangle of S = diag(μ) M by columns is its upper triangle by rows (S is
      // symmetric): column c holds S_cr = μ_c M_cr for r ≥ c, read from M's row c directly.
      const Eigen::Index m = s.M.rows();
      ColMatrix S(m, m);
      S.resizeNonZeros(s.M.nonZeros());
      Eigen::Index at = 0;
      S.outerIndexPtr()[0] = 0;
      for (Eigen::Index c = 0; c < m; ++c) {
        for (RowMatrix::InnerIterator it(s.M, c); it; ++it) {
          if (it.col() < c) continue;
          S.innerIndexPtr()[at] = static_cast<int>(it.col());
          S.valuePtr()[at] = s.measure[c] * it.value();
          ++at;
        }
        S.outerIndexPtr()[c + 1] = static_cast<int>(at);
      }
      S.resizeNonZeros(at);
      s.cholesky.cholmod().print = 0;  // a matrix that is not positive definite is expected: the LU
      s.cholesky.compute(S);
      s.cholesky_ok = s.cholesky.info() == Eigen::Success;
    }
  }
  if (s.cholesky_ok) return true;
  s.measure.resize(0);
  return s.factorize_lu();
}

Eigen::VectorXd MMatrixSolver::solve(const Eigen::VectorXd& b) {
  Impl& s = *impl_;
  DWPLAN_REQUIRE(b.size() == s.M.rows(),
                 "MMatrixSolver: b has " << b.size() << " entries for " << s.M.rows() << " rows");
  if (s.cholesky_ok) {
    Eigen::VectorXd x = s.cholesky.solve(s.measure.cwiseProduct(b));
    if (rows_check(s.M, x, b)) {
      s.method = "cholmod_cholesky";
      return x;
    }
    // The measure did not symmetrize M (or round-off beyond the bound): the LU from now on.
    s.cholesky_ok = false;
  }
  if (!s.factorize_lu()) return Eigen::VectorXd();
  s.method = "umfpack_lu";
  return s.lu.solve(b);
}

const char* MMatrixSolver::method() const { return impl_->method; }

Eigen::VectorXd bellman_log_measure(const Eigen::VectorXd& log_r, const Eigen::VectorXd& q_weights,
                                    const std::vector<Eigen::Index>& rows) {
  DWPLAN_REQUIRE(log_r.size() == q_weights.size(), "bellman_log_measure: log r has "
                                                       << log_r.size() << " entries, q has "
                                                       << q_weights.size());
  Eigen::VectorXd out(static_cast<Eigen::Index>(rows.size()));
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const Eigen::Index n = rows[i];
    DWPLAN_REQUIRE(n >= 0 && n < log_r.size(), "bellman_log_measure: row " << n << " out of range");
    out[static_cast<Eigen::Index>(i)] = log_r[n] - std::log(q_weights[n]);
  }
  return out;
}

}  // namespace dwplan
