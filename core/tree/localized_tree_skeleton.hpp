#pragma once
// Private to core/tree: the kernels of the localized tree (dwplan/tree/localized_tree.hpp) —
// the blocked interpolative decomposition of step 1 and deterministic parallel sparse products.
// All functions run their parallel loops on the calling oneTBB arena.
#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <cstdint>
#include <vector>

namespace dwplan::detail {

using SparseMatrixD = Eigen::SparseMatrix<double>;

struct SkeletonOptions {
  double tolerance = 0;                 ///< τ: absolute column-norm threshold of every QR
  std::int64_t leaf_size = 128;         ///< anchors per leaf of the bisection
  std::int64_t merge_candidates = 512;  ///< merge siblings while their skeleton union is ≤ this
  /// Later passes are skipped once a pass keeps ≥ this share of the columns (the caller then keeps
  /// the whole level: LocalizedTreeOptions::identity_ratio).
  double identity_ratio = 1.0;
};

struct Skeleton {
  std::vector<std::int64_t> columns;  ///< S: kept columns of K, ascending
  SparseMatrixD X;                    ///< |S| × K.cols(): K ≈ K[:, S] X, X[:, S] = I
  std::int64_t leaf_blocks = 0, final_blocks = 0;
};

/// Interpolative decomposition of K's columns (K: rows × n, column c anchored at coords.row(c)),
/// blocked by recursive coordinate bisection of coords and merged hierarchically (see
/// LocalizedTreeOptions::merge_candidates). Deterministic for any thread count.
/// When a pass ends with several blocks, the next pass (up to 3) IDs its skeleton again with the
/// bisection planes turned (45°, then 22.5°, in the first two coordinates): columns kept on both
/// sides of a block boundary were never compared, and near-duplicates there made cond(G) explode
/// (depth 2, ε = 1e-3: cond(Φ_3ᵀΦ_3) = 1e16 with one pass, 3e10 with two, 1e8 for one global ID).
Skeleton blocked_interpolative_decomposition(const SparseMatrixD& K, const Eigen::MatrixXd& coords,
                                             const SkeletonOptions& options);

/// A · B with B's columns split into fixed chunks computed in parallel, assembled in order.
SparseMatrixD parallel_product(const SparseMatrixD& A, const SparseMatrixD& B);

/// Drops the entries of each column below drop · (max |entry| of that column); drop = 0 keeps all.
SparseMatrixD drop_relative(const SparseMatrixD& A, double drop);

/// 2-norm of each column.
Eigen::VectorXd column_norms(const SparseMatrixD& A);

}  // namespace dwplan::detail
