// Cholesky of the symmetrized Bellman M-matrix, else LU (dwplan/planning/mmatrix_solver.hpp).
#include "dwplan/planning/mmatrix_solver.hpp"

#include <Eigen/CholmodSupport>
#include <Eigen/UmfPackSupport>

#include <cmath>
#include <vector>

#include "dwplan/error.hpp"

namespace dwplan {
namespace {

using ColMatrix = Eigen::SparseMatrix<double>;

// The centred log μ may span this much either way: S's entries μ_n M_nm and the Cholesky
// factor's products stay inside double's range (e^{±709}) with room for M's own entries.
constexpr double kMaxLogMeasure = 650;
constexpr double kRowTolerance = 1e-9;

// |M x − b|_n ≤ kRowTolerance (|M| |x| + |b|)_n for every row, all finite.
bool rows_check(const ColMatrix& M, const Eigen::VectorXd& x, const Eigen::VectorXd& b) {
  if (x.size() != M.cols() || !x.allFinite()) return false;
  Eigen::VectorXd residual = -b, scale = b.cwiseAbs();
  for (Eigen::Index c = 0; c < M.outerSize(); ++c)
    for (ColMatrix::InnerIterator it(M, c); it; ++it) {
      residual[it.row()] += it.value() * x[c];
      scale[it.row()] += std::abs(it.value() * x[c]);
    }
  for (Eigen::Index n = 0; n < residual.size(); ++n)
    if (!(std::abs(residual[n]) <= kRowTolerance * scale[n])) return false;
  return true;
}

}  // namespace

struct MMatrixSolver::Impl {
  ColMatrix M;                 // UmfPackLU reads the matrix again in solve(): keep it alive
  Eigen::VectorXd measure;     // μ, centred (empty: no symmetric path)
  Eigen::CholmodSimplicialLLT<ColMatrix, Eigen::Lower> cholesky;
  Eigen::UmfPackLU<ColMatrix> lu;
  bool cholesky_ok = false, lu_done = false, lu_ok = false;
  const char* method = "";

  bool factorize_lu() {
    if (!lu_done) {
      lu.compute(M);
      lu_done = true;
      lu_ok = lu.info() == Eigen::Success;
    }
    return lu_ok;
  }
};

MMatrixSolver::MMatrixSolver() : impl_(std::make_unique<Impl>()) {}
MMatrixSolver::~MMatrixSolver() = default;

bool MMatrixSolver::factorize(const Eigen::SparseMatrix<double>& M,
                              const Eigen::VectorXd& log_measure) {
  DWPLAN_REQUIRE(M.rows() == M.cols(), "MMatrixSolver: M is " << M.rows() << " x " << M.cols());
  DWPLAN_REQUIRE(log_measure.size() == 0 || log_measure.size() == M.rows(),
                 "MMatrixSolver: the measure has " << log_measure.size() << " entries for "
                                                   << M.rows() << " rows");
  impl_ = std::make_unique<Impl>();
  Impl& s = *impl_;
  s.M = M;
  s.M.makeCompressed();
  if (log_measure.size() > 0 && log_measure.allFinite()) {
    const double centre = 0.5 * (log_measure.maxCoeff() + log_measure.minCoeff());
    if (log_measure.maxCoeff() - centre <= kMaxLogMeasure) {
      s.measure = (log_measure.array() - centre).exp().matrix();
      // S = diag(μ) M, its lower triangle (column c, rows ≥ c); the upper is its mirror.
      std::vector<Eigen::Triplet<double>> lower;
      lower.reserve(static_cast<std::size_t>(s.M.nonZeros() / 2 + s.M.rows()));
      for (Eigen::Index c = 0; c < s.M.outerSize(); ++c)
        for (ColMatrix::InnerIterator it(s.M, c); it; ++it)
          if (it.row() >= c) lower.emplace_back(it.row(), c, s.measure[it.row()] * it.value());
      ColMatrix S(s.M.rows(), s.M.cols());
      S.setFromTriplets(lower.begin(), lower.end());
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
    DWPLAN_REQUIRE(n >= 0 && n < log_r.size(), "bellman_log_measure: row " << n
                                                                           << " out of range");
    out[static_cast<Eigen::Index>(i)] = log_r[n] - std::log(q_weights[n]);
  }
  return out;
}

}  // namespace dwplan
