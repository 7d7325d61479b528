// The task-independent products of a localized tree level (GalerkinOperators) and the task's
// Galerkin matrix M_l = Φ_lᵀ Q P Φ_l by the background/region split (issue 15; see
// dwplan/planning/galerkin_planner.hpp).
#include <Eigen/SparseCore>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <vector>

#include "dwplan/error.hpp"
#include "dwplan/kernels/parallel.hpp"
#include "dwplan/planning/galerkin_planner.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "dwplan/tree/tree_io.hpp"
#include "galerkin_products.hpp"

namespace dwplan {

namespace detail {

SparseMatrixD blocked_product(const SparseMatrixD& A, const SparseMatrixD& B, int threads) {
  DWPLAN_DEMAND(A.cols() == B.rows(),
                "A " << A.rows() << "x" << A.cols() << ", B " << B.rows() << "x" << B.cols());
  const Eigen::Index n = B.cols();
  const Eigen::Index blocks = (n + kGalerkinColumnBlock - 1) / kGalerkinColumnBlock;
  std::vector<SparseMatrixD> parts(static_cast<std::size_t>(blocks));
  kernels::parallel_for_chunks(blocks, 1, threads, [&](std::int64_t b0, std::int64_t b1) {
    for (std::int64_t b = b0; b < b1; ++b) {
      const Eigen::Index c0 = b * kGalerkinColumnBlock;
      const Eigen::Index width = std::min(kGalerkinColumnBlock, n - c0);
      SparseMatrixD part = A * SparseMatrixD(B.middleCols(c0, width));
      part.makeCompressed();
      parts[static_cast<std::size_t>(b)] = std::move(part);
    }
  });
  // Concatenate the compressed blocks (copies, so the bits are the blocks' bits).
  Eigen::Index nnz = 0;
  for (const SparseMatrixD& p : parts) nnz += p.nonZeros();
  SparseMatrixD out(A.rows(), n);
  out.resizeNonZeros(nnz);
  auto* outer = out.outerIndexPtr();
  Eigen::Index at = 0, col = 0;
  outer[0] = 0;
  for (const SparseMatrixD& p : parts) {
    std::copy(p.innerIndexPtr(), p.innerIndexPtr() + p.nonZeros(), out.innerIndexPtr() + at);
    std::copy(p.valuePtr(), p.valuePtr() + p.nonZeros(), out.valuePtr() + at);
    for (Eigen::Index c = 0; c < p.cols(); ++c)
      outer[col + c + 1] = static_cast<int>(at + p.outerIndexPtr()[c + 1]);
    at += p.nonZeros();
    col += p.cols();
  }
  return out;
}

}  // namespace detail

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

/// The most frequent value of q (bitwise equal entries; the smallest such value on a tie): the
/// background weight of a task whose cost is a constant plus local regions.
double background_weight(const Eigen::VectorXd& q) {
  std::vector<double> sorted(q.data(), q.data() + q.size());
  std::sort(sorted.begin(), sorted.end());
  double best = sorted.front();
  std::size_t best_run = 0;
  for (std::size_t i = 0; i < sorted.size();) {
    std::size_t k = i;
    while (k < sorted.size() && sorted[k] == sorted[i]) ++k;
    if (k - i > best_run) {
      best_run = k - i;
      best = sorted[i];
    }
    i = k;
  }
  return best;
}

}  // namespace

GalerkinOperators GalerkinOperators::build(const LocalizedTree& tree, const TransitionMatrix& P,
                                           int level, int threads) {
  const auto t0 = std::chrono::steady_clock::now();
  DWPLAN_REQUIRE(level >= 0 && level <= tree.levels(),
                 "GalerkinOperators::build: level = " << level << " must be in [0, "
                                                      << tree.levels() << "] (the tree's levels)");
  DWPLAN_REQUIRE(threads >= 0,
                 "GalerkinOperators::build: threads = " << threads << " must be >= 0");
  DWPLAN_REQUIRE(P.rows() == tree.states() && P.cols() == tree.states(),
                 "GalerkinOperators::build: P is " << P.rows() << "x" << P.cols()
                                                   << ", the tree has " << tree.states()
                                                   << " states");
  const std::uint64_t fingerprint = ::dwplan::chain_fingerprint(P);
  DWPLAN_REQUIRE(fingerprint == tree.chain_fingerprint(),
                 "GalerkinOperators::build: P's chain fingerprint "
                     << fingerprint << " differs from the tree's " << tree.chain_fingerprint()
                     << " (a tree of another chain)");
  GalerkinOperators ops;
  ops.level_ = level;
  ops.states_ = tree.states();
  ops.dim_ = tree.dim(level);
  ops.fingerprint_ = fingerprint;
  const SparseMatrixD& phi = tree.scaling_functions(level);
  const SparseMatrixD p_col = P;  // column-major copy for the sparse products
  ops.propagated_ = detail::blocked_product(p_col, phi, threads);  // K_l = P Φ_l
  const SparseMatrixD phi_t = phi.transpose();
  ops.background_ = detail::blocked_product(phi_t, ops.propagated_, threads);  // A_l = Φ_lᵀ K_l
  ops.phi_rows_ = phi;
  ops.propagated_rows_ = ops.propagated_;
  const ReversibilityCheck balance = detect_reversibility(P);
  if (balance.reversible) ops.log_r_ = balance.r.array().log().matrix();
  ops.seconds_ = seconds_since(t0);
  return ops;
}

SparseMatrixD GalerkinOperators::galerkin_matrix(const Eigen::VectorXd& q_weights, int threads,
                                                 std::int64_t* region_rows) const {
  DWPLAN_REQUIRE(level_ >= 0, "GalerkinOperators::galerkin_matrix: operators not built");
  DWPLAN_REQUIRE(q_weights.size() == states_, "GalerkinOperators::galerkin_matrix: q_weights has "
                                                  << q_weights.size() << " entries, the chain has "
                                                  << states_ << " states");
  DWPLAN_REQUIRE(q_weights.allFinite(),
                 "GalerkinOperators::galerkin_matrix: q_weights holds NaN or Inf");
  DWPLAN_REQUIRE(threads >= 0,
                 "GalerkinOperators::galerkin_matrix: threads = " << threads << " must be >= 0");
  const double c = background_weight(q_weights);
  std::vector<Eigen::Index> region;
  for (Eigen::Index n = 0; n < q_weights.size(); ++n)
    if (q_weights[n] != c) region.push_back(n);
  if (region_rows) *region_rows = static_cast<std::int64_t>(region.size());
  SparseMatrixD M = c * background_;
  if (region.empty()) return M;
  // Φ_l[R, :]ᵀ diag(Q_R − c) as an n_l × |R| column-major matrix: its column r is row R_r of Φ_l
  // scaled, i.e. the row-major storage of Φ_l's rows copied in order.
  const Eigen::Index R = static_cast<Eigen::Index>(region.size());
  SparseMatrixD phi_rt(dim_, R), k_r_cols;
  {
    Eigen::Index nnz_phi = 0;
    for (Eigen::Index n : region)
      nnz_phi += phi_rows_.outerIndexPtr()[n + 1] - phi_rows_.outerIndexPtr()[n];
    phi_rt.resizeNonZeros(nnz_phi);
    Eigen::Index at = 0;
    phi_rt.outerIndexPtr()[0] = 0;
    for (Eigen::Index r = 0; r < R; ++r) {
      const Eigen::Index n = region[static_cast<std::size_t>(r)];
      const double scale = q_weights[n] - c;
      for (Eigen::Index k = phi_rows_.outerIndexPtr()[n]; k < phi_rows_.outerIndexPtr()[n + 1];
           ++k, ++at) {
        phi_rt.innerIndexPtr()[at] = phi_rows_.innerIndexPtr()[k];
        phi_rt.valuePtr()[at] = scale * phi_rows_.valuePtr()[k];
      }
      phi_rt.outerIndexPtr()[r + 1] = static_cast<int>(at);
    }
  }
  {
    // K_l[R, :] (|R| × n_l), rows copied from the row-major K_l, then column-major.
    Eigen::SparseMatrix<double, Eigen::RowMajor> k_r(R, dim_);
    Eigen::Index nnz_k = 0;
    for (Eigen::Index n : region)
      nnz_k += propagated_rows_.outerIndexPtr()[n + 1] - propagated_rows_.outerIndexPtr()[n];
    k_r.resizeNonZeros(nnz_k);
    Eigen::Index at = 0;
    k_r.outerIndexPtr()[0] = 0;
    for (Eigen::Index r = 0; r < R; ++r) {
      const Eigen::Index n = region[static_cast<std::size_t>(r)];
      for (Eigen::Index k = propagated_rows_.outerIndexPtr()[n];
           k < propagated_rows_.outerIndexPtr()[n + 1]; ++k, ++at) {
        k_r.innerIndexPtr()[at] = propagated_rows_.innerIndexPtr()[k];
        k_r.valuePtr()[at] = propagated_rows_.valuePtr()[k];
      }
      k_r.outerIndexPtr()[r + 1] = static_cast<int>(at);
    }
    k_r_cols = k_r;
  }
  M += detail::blocked_product(phi_rt, k_r_cols, threads);
  return M;
}

}  // namespace dwplan
