#pragma once
// Rank-revealing, locality-preserving sparse QR of one diffusion-wavelet level (paper Algorithm 1,
// line 2: [Φ_{j+1}]_{Φ_j} ← SparseQR(T_j, ε)), blocked and parallel.
//
// The blocked driver (blocked_sparse_qr):
//   1. Orders the columns of A spatially: a k-d bisection of their coordinates (median split on
//      the widest axis, ties by index) down to leaves of ≤ block_size columns.
//   2. Assigns coupling ("separator") columns top-down: at a node with children L and R, every
//      column still in L whose pattern shares a row with a column still in R is moved up to the
//      node. Afterwards columns of different children share no row, so every vector built from
//      them in one subtree is exactly orthogonal (disjoint support) to every vector of the other.
//   3. Processes the tree bottom-up, nodes of one depth in parallel (oneTBB): a node's engine
//      orthogonalizes the node's columns against all vectors of its subtree and then among
//      themselves. The union is orthonormal and every column of A is within `tolerance` (2-norm)
//      of its span. Node order, pivots and sums never depend on scheduling → identical results
//      for any thread count.
//
// Engines (the exact rule of each):
//   kGramSchmidt: pivoted Gram–Schmidt. Repeatedly takes the remaining column with the largest
//     remaining norm (ties: lowest index), forms its residual by modified Gram–Schmidt against the
//     overlapping accepted vectors, drops entries below drop_threshold·‖r‖, runs modified
//     Gram–Schmidt a second time (re-orthogonalization), drops entries below 1e-14 (round-off),
//     and accepts it if ‖r‖ ≥ tolerance. Stops when the largest remaining norm (downdated,
//     ‖c‖² − Σ(qᵢᵀc)²) is below `tolerance`.
//   kSpqr: SuiteSparseQR (SuiteSparse 5.12, COLAMD fill-reducing column order, Heath's rank
//     detection: a column whose norm at its elimination step is ≤ tolerance is dropped) on the
//     node's columns after projecting out the subtree's vectors; the rank-sized Q is then
//     re-orthogonalized once against the subtree's vectors (MGS) and pruned at 1e-14. Its rank
//     can exceed the Gram–Schmidt rank (rank detection is heuristic); pivots are reported as −1.
#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <cstdint>
#include <string>
#include <vector>

// The QR's companions (products and checks, the RCM order), declared here before the split.
#include "dwplan/kernels/reverse_cuthill_mckee.hpp"
#include "dwplan/kernels/sparse_products.hpp"

namespace dwplan::kernels {

enum class QrEngineKind { kGramSchmidt, kSpqr };

/// "gram-schmidt" / "spqr".
std::string to_string(QrEngineKind kind);
/// Inverse of to_string; throws InputError naming the value and the accepted names.
QrEngineKind qr_engine_from_string(const std::string& name);

struct SparseQrOptions {
  QrEngineKind engine = QrEngineKind::kGramSchmidt;
  double tolerance = 1e-8;         ///< absolute column-residual threshold (> 0)
  double drop_threshold = 0;       ///< relative, [0, 1e-2) (see kGramSchmidt above)
  std::int64_t block_size = 1024;  ///< columns per leaf (≥ 16)
  int threads = 0;                 ///< 0 = all cores
  /// ≥ 1: stop as soon as the nodes finished so far (checked after each depth of the k-d tree,
  /// bottom-up, so the decision does not depend on scheduling) have accepted at least this many
  /// vectors; the result then has `stopped = true` and an empty Q. For callers that replace a
  /// near-full-rank result anyway (the tree's identity_rank_ratio). −1: never.
  std::int64_t stop_rank = -1;
};

struct SparseQrResult {
  Eigen::SparseMatrix<double> Q;     ///< rows(A) × rank, orthonormal columns
  std::vector<std::int64_t> pivots;  ///< column of A each Q column came from (−1: unknown)
  std::int64_t blocks = 0;           ///< leaves of the k-d tree
  std::int64_t separator_columns = 0;
  int depth = 0;         ///< k-d tree depth
  bool stopped = false;  ///< stop_rank was reached: Q is empty (m × 0), pivots too
};

/// Blocked QR of A (m × n, column-major). `coordinates` is n × d (d ≥ 1), one row per column of A.
/// Throws InputError for mismatched sizes or bad options.
SparseQrResult blocked_sparse_qr(const Eigen::SparseMatrix<double>& A,
                                 const Eigen::MatrixXd& coordinates,
                                 const SparseQrOptions& options);

/// Orthonormal basis of the orthogonal complement of span(Q) in R^m (Q: m × r, orthonormal),
/// i.e. QR(I − QQᵀ) of Algorithm 1 line 4: pivoted Gram–Schmidt (twice) over the columns e_k of
/// the identity against Q, largest remaining norm first (ties: lowest k), until m − r vectors
/// are accepted. Entries below 1e-14 are dropped. Sequential (parallelism is across levels).
/// Dense kernels when Q is at least 10 % full (see orthonormality_error in sparse_products.hpp).
Eigen::SparseMatrix<double> orthogonal_complement(const Eigen::SparseMatrix<double>& Q);

}  // namespace dwplan::kernels
