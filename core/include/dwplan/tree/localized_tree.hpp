#pragma once
// Phase (ii), issue 13: the localized diffusion wavelet tree of T = Pᵀ — paper Section III-B,
// Algorithm 1, with exact orthonormality relaxed and locality kept (the bases are
// "well-localized"). An interpolative-decomposition (ID) tree: each level keeps a subset of the
// previous level's functions (the skeleton, chosen block by block by column-pivoted QR) and the
// new scaling functions are the kept functions diffused once more.
//
// Quick reference:
//   LocalizedTree tree = LocalizedTree::build(chain.P, LocalizedTreeOptions{}, &coords);
//   tree.levels()              J, the number of basis changes; levels j = 0 … J
//   tree.dim(j)                n_j = dim V_j (n_0 = |X|)
//   tree.anchors(j)            S_j ⊂ S_{j−1} ⊂ … ⊂ {0 … |X|−1}: the state each function of level j
//                              is anchored at (ascending); anchors(0) = all states
//   tree.basis_change(j)       C_j (n_j × n_{j+1}, sparse): Φ_{j+1} = Φ_j C_j (nested)
//   tree.interpolation(j)      X_j (n_{j+1} × n_j, sparse): R_j ≈ C_j X_j
//   tree.operator_at(j)        R_j (n_j × n_j, sparse): T^{2^j} Φ_j ≈ Φ_j R_j (R_0 = T)
//   tree.gram(j)               G_j = Φ_jᵀ Φ_j (n_j × n_j, sparse, unit diagonal)
//   tree.scaling_functions(j)  unpacked Φ_j (|X| × n_j, sparse, unit-norm columns; Φ_0 = I)
//   tree.wavelet_indices(j)    the columns of Φ_j that level j+1 does not keep (span W_j)
//   tree.wavelet_functions(j)  unpacked Ψ_j = Φ_j[:, wavelet_indices(j)]
//   tree.summary()             per-level figures (LocalizedLevelSummary)
//   tree.chain_fingerprint()   the chain it was built from (save/load: dwplan/tree/tree_io.hpp)
//
// Construction of level j+1 from level j (K_j = Φ_j R_j: the functions T^{2^j}φ, unpacked):
//  1. Skeleton: a blocked interpolative decomposition of K_j's columns. The anchors S_j are split
//     into spatial blocks by recursive coordinate bisection (deterministic; never depends on the
//     thread count). Per block, a column-pivoted QR of K_j[:, block] — computed as a pivoted
//     Cholesky of the block's Gram matrix K_bᵀK_b, the same pivots and R in exact arithmetic at a
//     cost independent of the functions' support — stops when the largest remaining column norm
//     is < τ_j = ε · RMS column norm of K_j; the pivots are the block's skeleton and
//     X_b = R11⁻¹R12. Sibling blocks are merged (the union of their skeletons is ID'd again and
//     the interpolation matrices composed) while the union has ≤ merge_candidates columns, so
//     coarse levels end as one block. A pass that ends with several blocks is followed by up to
//     two more over its skeleton, with the bisection planes turned by 45° and 22.5°: columns kept
//     on both sides of a block boundary were never compared (depth 2: cond(G_3) 1e16 → 5e10).
//     Blocks run in parallel (oneTBB); results are assembled in block order, so any thread count
//     gives the same bits.
//  2. C_j = R_j[:, S] D (D scales the new functions Φ_j C_j to unit 2-norm), X_j = D⁻¹ X (X with
//     entries below operator_drop · column max dropped).
//     Algorithm 2's recursion M_{j+1} = C_jᵀ M_j C_j is then exact for any Galerkin matrix
//     M_j = Φ_jᵀ A Φ_j (e.g. A = Q P), and G_{j+1} = C_jᵀ G_j C_j.
//  3. R_{j+1} = X_j R_j C_j (T^{2^{j+1}} Φ_{j+1} ≈ Φ_j R_j R_j C_j ≈ Φ_{j+1} X_j R_j C_j), entries
//     below operator_drop · (max |entry| of their column) dropped.
//     The stored unpacked Φ_{j+1} drops round-off tails below basis_drop (option).
//  4. Wavelets: W_j = span of the level-j functions whose anchors level j+1 drops, so
//     dim V_j = dim V_{j+1} + dim W_j ([C_j, E_{not S}] is nonsingular iff R_j[S, S] is).
//  5. A level that keeps ≥ identity_ratio of its functions keeps V_j (C_j = I). Stop at stop_dim,
//     max_levels, or after max_stalled_levels levels without compression.
// Nothing |X| × |X| is formed densely. Orthonormality is NOT enforced: use the pencil (Φᵀ A Φ, G).
#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <cstdint>
#include <string>
#include <vector>

#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/tree/diffusion_wavelet_tree.hpp"

namespace dwplan {

struct LocalizedTreeOptions {
  /// ε in [1e-6, 0.5] (the ID works on squared norms, see step 1): relative precision of each ID
  /// (τ_j = ε · RMS column norm of K_j, see the header). Issue 13: 1e-3 plans as well as the
  /// orthonormal tree with cond(G) ~ 1e6; 1e-6 gives the same plans with cond(G) ~ 1e13.
  double precision = 1e-3;
  int max_levels = 40;        ///< J in [1, 64]
  std::int64_t stop_dim = 1;  ///< ≥ 1: stop once n_j ≤ stop_dim
  /// Relative drop threshold δ in [0, 1e-1) for R_{j+1} and X_j: entries below δ · (max |entry|
  /// of their column) are dropped. Negative = the default 1e-2 · ε. It bounds the fill of R and C
  /// (hence of the unpacked Φ) and of the composed interpolations (depth 4, level 1: nnz X_1
  /// 19.6 M undropped); its effect on the span precision is measured per level (after the drop).
  double operator_drop = -1;
  /// Relative drop threshold in [0, 1e-3] for the stored unpacked Φ_{j+1} = Φ_j C_j: entries
  /// below basis_drop · (max |entry| of their column) are dropped, so Φ_{j+1} equals the product
  /// to this relative accuracy and its nnz follows the functions' support, not the reach of the
  /// products (at 0 the coarse functions fill the whole world with round-off-sized tails).
  /// Negative = the default 1e-6 · ε (far below the summary's support level 1e-6).
  double basis_drop = -1;
  /// A level whose ID keeps ≥ identity_ratio · n_j functions (in (0, 1]) is not compressed:
  /// C_j = X_j = I, V_{j+1} = V_j exactly, R_{j+1} = R_j², no wavelets (the orthonormal tree's
  /// rule). Keeping 98 % of T's columns would only diffuse the basis and cost conditioning
  /// (depth 2: cond(G_1) 1e9) and accuracy for 2 % fewer functions.
  double identity_ratio = 0.9;
  /// Anchors per leaf block of the bisection (≥ 8); fixed, never derived from `threads`.
  std::int64_t leaf_size = 128;
  /// Sibling blocks are merged while the union of their skeletons has ≤ this many columns (≥ 1;
  /// each merge is a pivoted Cholesky of a candidates × candidates Gram matrix).
  std::int64_t merge_candidates = 512;
  /// Stop after this many consecutive levels (≥ 1) whose ID kept every function, once some level
  /// has compressed (a level that does not compress only squares the operator).
  int max_stalled_levels = 3;
  /// Random probes per level for the span-precision estimate (≥ 1), seeded by the level index.
  int precision_probes = 4;
  /// cond(G_j) is computed densely (all eigenvalues) when n_j ≤ this bound, else estimated by a
  /// 40-step Lanczos run (a lower bound on the true condition number).
  std::int64_t dense_condition_max = 800;
  int threads = 0;  ///< 0 = all cores; results do not depend on it
  /// Throws InputError naming the field, its value and the bound.
  void validate() const;
};

/// Figures for level j (j = 0 … J). Fields about the step j → j+1 are 0 at j = J.
struct LocalizedLevelSummary {
  int level = 0;
  std::int64_t dim = 0;                                          ///< n_j
  std::int64_t next_dim = 0;                                     ///< n_{j+1}
  std::int64_t wavelet_dim = 0;                                  ///< n_j − n_{j+1}
  std::int64_t nnz_basis_change = 0, nnz_interpolation = 0;      ///< nnz C_j, X_j
  std::int64_t nnz_operator = 0, nnz_gram = 0, nnz_scaling = 0;  ///< nnz R_j, G_j, unpacked Φ_j
  double tolerance = 0;                                          ///< τ_j
  /// max over probes c of ‖Φ_j (R_j − C_j X_j) c‖ / ‖Φ_j R_j c‖: span precision of V_{j+1} for
  /// T_j (an upper bound of the relative projection error along c).
  double span_precision = 0;
  bool identity_basis =
      false;  ///< the step j → j+1 kept V_j (LocalizedTreeOptions::identity_ratio)
  double gram_condition = 0;  ///< cond(G_j) (dense, or a Lanczos lower bound; see options)
  bool gram_condition_dense = false;
  /// Support of the unpacked φ (states with |φ| ≥ 1e-6 · max |φ|): median and 95th percentile.
  std::int64_t support_median = 0, support_p95 = 0;
  std::int64_t leaf_blocks = 0;   ///< leaf blocks of the bisection
  std::int64_t final_blocks = 0;  ///< blocks after merging (1 = one global ID)
  double id_seconds = 0, product_seconds = 0, check_seconds = 0, seconds = 0;
  double peak_rss_mib = 0;  ///< process peak RSS when the level was done
};

struct LocalizedTreeSummary {
  std::vector<LocalizedLevelSummary> levels;  ///< J + 1 entries
  std::string stop_reason;                    ///< "stop_dim", "max_levels" or "stalled"
  int threads = 0;
  double precision = 0, operator_drop = 0, basis_drop = 0;
  double max_span_precision = 0, max_gram_condition = 0;
  double seconds = 0;
};

class LocalizedTree {
 public:
  LocalizedTree() = default;

  /// P: square, row-stochastic (rows sum to 1 within 1e-8), finite and ≥ 0, else InputError.
  /// `coordinates` (|X| × d, optional) place the anchors for the blocking; without them the state
  /// index is the (1-D) coordinate.
  static LocalizedTree build(const TransitionMatrix& P, const LocalizedTreeOptions& options,
                             const Eigen::MatrixXd* coordinates = nullptr);

  int levels() const { return static_cast<int>(basis_change_.size()); }  ///< J
  std::int64_t states() const { return dim(0); }
  std::int64_t dim(int j) const;                                  ///< 0 ≤ j ≤ J
  const std::vector<std::int64_t>& anchors(int j) const;          ///< 0 ≤ j ≤ J
  const SparseMatrixD& basis_change(int j) const;                 ///< C_j, 0 ≤ j < J
  const SparseMatrixD& interpolation(int j) const;                ///< X_j, 0 ≤ j < J
  const SparseMatrixD& operator_at(int j) const;                  ///< R_j, 0 ≤ j ≤ J
  const SparseMatrixD& gram(int j) const;                         ///< G_j, 0 ≤ j ≤ J
  const SparseMatrixD& scaling_functions(int j) const;            ///< Φ_j, 0 ≤ j ≤ J
  const std::vector<std::int64_t>& wavelet_indices(int j) const;  ///< 0 ≤ j < J, ascending
  SparseMatrixD wavelet_functions(int j) const;                   ///< Ψ_j, 0 ≤ j < J

  const LocalizedTreeSummary& summary() const { return summary_; }
  const LocalizedTreeOptions& options() const { return options_; }
  /// Fingerprint of the chain the tree was built from (dwplan/tree/tree_io.hpp: chain_fingerprint).
  std::uint64_t chain_fingerprint() const { return fingerprint_; }

 private:
  friend struct LocalizedTreeAccess;  // serialization (core/tree/localized_tree_io.cpp)
  void check_level(int j, bool allow_last, const char* what) const;
  LocalizedTreeOptions options_;
  LocalizedTreeSummary summary_;
  std::uint64_t fingerprint_ = 0;
  std::vector<std::vector<std::int64_t>> anchors_, wavelet_indices_;
  std::vector<SparseMatrixD> basis_change_, interpolation_, operators_, gram_, scaling_;
};

}  // namespace dwplan
