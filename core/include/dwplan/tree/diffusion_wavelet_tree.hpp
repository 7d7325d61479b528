#pragma once
// Phase (ii): the diffusion wavelet tree of T = Pᵀ (paper Section III-B, Algorithm 1;
// Coifman & Maggioni, "Diffusion wavelets", ACHA 21, 2006).
//
// Quick reference for users of the tree (e.g. the multiscale planner, Algorithm 2):
//   DiffusionWaveletTree tree = DiffusionWaveletTree::build(chain.P, TreeOptions{}, &coords);
//   tree.levels()            J, the number of basis changes; levels are j = 0 … J
//   tree.dim(j)              |X_j| (dim(0) = |X|), non-increasing in j
//   tree.basis_change(j)     [Φ_{j+1}]_{Φ_j}, |X_j| × |X_{j+1}|, j = 0 … J−1   (Alg. 1 line 2)
//   tree.operator_at(j)      T_j = [T^{2^j}]_{Φ_j}^{Φ_j}, |X_j| × |X_j|, j = 0 … J (Alg. 1 line 3)
//   tree.wavelets(j)         [Ψ_j]_{Φ_j}, |X_j| × dim W_j, j = 0 … J−1          (Alg. 1 line 4)
//   tree.scaling_functions(j)  unpacked Φ_j = [Φ_1]_{Φ_0} ⋯ [Φ_j]_{Φ_{j−1}}, |X| × |X_j| (cached)
//   tree.wavelet_functions(j)  unpacked Ψ_j = Φ_j [Ψ_j]_{Φ_j}, |X| × dim W_j (computed on demand)
//   tree.summary()           per-level figures (TreeLevelSummary), easy to write as JSON
// All matrices are Eigen::SparseMatrix<double> (column-major). Save/load: dwplan/tree/tree_io.hpp.
//
// Guarantees (checked by tests/tree_test.cpp, measured per level in the summary):
//   ‖[Φ_{j+1}]ᵀ[Φ_{j+1}] − I‖_max ≤ 1e-10 (and the same for the unpacked Φ_j and for Ψ_j);
//   [Ψ_j]ᵀ[Φ_{j+1}] = 0 to 1e-10; dim V_j = dim V_{j+1} + dim W_j;
//   span precision ‖T_j − Q Qᵀ T_j‖_F / ‖T_j‖_F ≤ ε (Gram–Schmidt engine; see
//   TreeOptions::precision for the exact stopping rule and the small allowance for dropped
//   entries); results are bit-identical for any thread count.
// Nothing of size |X| × |X| is ever formed densely; all levels use the sparse kernels.
#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <cstdint>
#include <string>
#include <vector>

#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/kernels/sparse_qr.hpp"

namespace dwplan {

using SparseMatrixD = Eigen::SparseMatrix<double>;  ///< column-major, the tree's matrix type

struct TreeOptions {
  /// ε > 0 (1e-12 … 0.5). Stopping rule of the level-j QR: a column of T_j is accepted as a new
  /// basis direction while its remaining norm (after projecting out the accepted directions) is
  /// ≥ τ_j = ε · ‖T_j‖_F / sqrt(|X_j|), i.e. ε times the RMS column norm. Every rejected column
  /// is then within τ_j of the span, so the level's span precision is ≤ ε (plus ≤ ε/10 from
  /// dropped entries at the default drop_threshold).
  double precision = 1e-6;
  int max_levels = 40;        ///< J ≥ 1: at most this many basis changes
  std::int64_t stop_dim = 1;  ///< StopFcns ≥ 1: stop once dim V_j ≤ stop_dim
  kernels::QrEngineKind engine = kernels::QrEngineKind::kGramSchmidt;
  int threads = 0;  ///< 0 = all cores; results do not depend on it
  /// Relative drop threshold δ ≥ 0 (< 1e-2): entries below δ·‖r‖ are dropped from a new basis
  /// vector before its re-orthogonalization, and entries below δ·max|T_{j+1}| from the compressed
  /// operator. Negative = the default 1e-3 · ε.
  double drop_threshold = -1;
  /// Columns per leaf block of the blocked QR (≥ 16). Fixed, never derived from `threads`, so
  /// the result is independent of the thread count.
  std::int64_t block_size = 1024;
  /// When the level-j QR finds rank ≥ identity_rank_ratio · |X_j| (in (0, 1]), the level is
  /// not compressed: [Φ_{j+1}]_{Φ_j} = I (exact span, no wavelets, T_{j+1} = T_j²). Near-full-rank
  /// levels are where Gram–Schmidt fills in worst (nearly dense Q); 1.0 keeps only exact full rank.
  double identity_rank_ratio = 0.9;
  /// Before the level-j QR, count the singular values of T_j that are ≥ τ_j
  /// (kernels::count_singular_values_at_least: the inertia of T_jᵀT_j − τ_j² I, one sparse LDLᵀ)
  /// and, when the count is ≥ identity_rank_ratio · |X_j|, keep the identity without running the
  /// QR. The identity is exact, so a miscount can only cost compression, never precision. On the
  /// 2,500-state fractal chain this skips the QRs of levels 0 and 1 (14 s → 0.1 s); at 12,500
  /// states 178 s → 1 s. false: always run the QR (the rule before this option existed).
  bool count_rank_first = true;
  bool compute_wavelets = true;  ///< false: wavelets(j) are empty |X_j| × 0 matrices
  /// Throws InputError naming the field, its value and the bound.
  void validate() const;
};

/// Figures for level j (j = 0 … J). Fields about the basis change j → j+1 are 0 at j = J.
struct TreeLevelSummary {
  int level = 0;
  std::int64_t dim = 0;               ///< |X_j|
  std::int64_t next_dim = 0;          ///< |X_{j+1}|
  std::int64_t wavelet_dim = 0;       ///< dim W_j = |X_j| − |X_{j+1}|
  std::int64_t nnz_operator = 0;      ///< nnz T_j
  std::int64_t nnz_basis_change = 0;  ///< nnz [Φ_{j+1}]_{Φ_j}
  std::int64_t nnz_wavelets = 0;      ///< nnz [Ψ_j]_{Φ_j}
  std::int64_t nnz_scaling = 0;       ///< nnz of the unpacked Φ_j (|X| × |X_j|)
  double tolerance = 0;               ///< τ_j, the absolute column-norm threshold of the QR
  double precision = 0;  ///< ‖T_j − QQᵀT_j‖_F / ‖T_j‖_F, Q = [Φ_{j+1}]_{Φ_j}
  double orthonormality_error = 0;          ///< ‖QᵀQ − I‖_max
  double scaling_orthonormality_error = 0;  ///< ‖Φ_jᵀΦ_j − I‖_max (unpacked)
  double wavelet_orthonormality_error = 0;  ///< ‖[Ψ_j]ᵀ[Ψ_j] − I‖_max
  double wavelet_scaling_error = 0;         ///< ‖[Ψ_j]ᵀ Q‖_max (orthogonality to V_{j+1})
  /// True when the QR found T_j of full numerical rank; [Φ_{j+1}]_{Φ_j} is then the identity
  /// (V_{j+1} = V_j exactly, no wavelets at this level; T_{j+1} = T_j²).
  bool identity_basis = false;
  /// Singular values of T_j ≥ τ_j as counted before the QR (TreeOptions::count_rank_first);
  /// −1 when not counted or when the count was refused (see count_singular_values_at_least).
  /// When it is ≥ identity_rank_ratio · |X_j| the QR was skipped (qr_seconds is the count's time).
  std::int64_t rank_count = -1;
  std::int64_t blocks = 0;             ///< leaf blocks of the blocked QR
  std::int64_t separator_columns = 0;  ///< columns handled at separator (coupling) nodes
  double qr_seconds = 0, operator_seconds = 0, wavelet_seconds = 0, check_seconds = 0;
  double seconds = 0;  ///< total for the level
};

struct TreeSummary {
  std::vector<TreeLevelSummary> levels;  ///< J + 1 entries
  std::string engine;                    ///< "gram-schmidt" or "spqr"
  /// Why the tree has J levels: "stop_dim" (dim V_J ≤ stop_dim), "max_levels" (J =
  /// max_levels), "stationary" (level J was not compressed and T_J² = T_J to the precision ε:
  /// deeper levels would repeat it — e.g. a chain with several closed classes keeps one
  /// function per class) or "operator_growth" (‖T_{J+1}‖_F would exceed its exact bound
  /// sqrt(|X_{J+1}| |X|): compression errors amplified by the squarings; level J+1 is dropped).
  std::string stop_reason;
  int threads = 0;  ///< resolved thread count used
  double precision = 0, drop_threshold = 0;
  double max_precision_error = 0;       ///< max over levels of `precision`
  double max_orthonormality_error = 0;  ///< max over levels and all orthonormality figures
  std::int64_t total_nnz = 0;           ///< Σ_j nnz basis_change + nnz wavelets + nnz T_j
  double seconds = 0;
};

class DiffusionWaveletTree {
 public:
  DiffusionWaveletTree() = default;

  /// Builds the tree of T = Pᵀ (Algorithm 1). P: square, row-stochastic (rows summing to 1 within
  /// 1e-8), no NaN/Inf, else InputError. `coordinates` (|X| × d, optional): the states, used to
  /// form spatially coherent blocks; without them a reverse Cuthill–McKee order of P's pattern
  /// is used as a 1-D coordinate.
  static DiffusionWaveletTree build(const TransitionMatrix& P, const TreeOptions& options,
                                    const Eigen::MatrixXd* coordinates = nullptr);

  int levels() const { return static_cast<int>(basis_change_.size()); }  ///< J
  std::int64_t states() const { return dim(0); }                         ///< |X|
  /// |X_j| for 0 ≤ j ≤ J (InputError otherwise).
  std::int64_t dim(int j) const;
  /// [Φ_{j+1}]_{Φ_j}, |X_j| × |X_{j+1}|, orthonormal columns; 0 ≤ j < J.
  const SparseMatrixD& basis_change(int j) const;
  /// [Ψ_j]_{Φ_j}, |X_j| × dim W_j, orthonormal columns ⟂ [Φ_{j+1}]_{Φ_j}; 0 ≤ j < J.
  const SparseMatrixD& wavelets(int j) const;
  /// T_j, the compressed operator on V_j (T_0 = T = Pᵀ); 0 ≤ j ≤ J.
  const SparseMatrixD& operator_at(int j) const;
  /// Unpacked Φ_j, |X| × |X_j| (Φ_0 = I); cached at build time; 0 ≤ j ≤ J.
  const SparseMatrixD& scaling_functions(int j) const;
  /// Unpacked Ψ_j = Φ_j [Ψ_j]_{Φ_j}, |X| × dim W_j; computed on each call; 0 ≤ j < J.
  SparseMatrixD wavelet_functions(int j) const;
  /// For each column of [Φ_{j+1}]_{Φ_j}: the column of T_j it was pivoted from (−1 when the
  /// engine does not report one, e.g. SPQR); 0 ≤ j < J.
  const std::vector<std::int64_t>& pivots(int j) const;

  const TreeSummary& summary() const { return summary_; }
  const TreeOptions& options() const { return options_; }
  /// Fingerprint of the chain the tree was built from (dwplan/tree/tree_io.hpp: chain_fingerprint).
  std::uint64_t chain_fingerprint() const { return fingerprint_; }

 private:
  friend struct TreeAccess;  // serialization (core/tree/tree_io.cpp)
  TreeOptions options_;
  TreeSummary summary_;
  std::uint64_t fingerprint_ = 0;
  std::vector<std::int64_t> dims_;
  std::vector<SparseMatrixD> basis_change_, wavelets_, operators_, scaling_;
  std::vector<std::vector<std::int64_t>> pivots_;
};

}  // namespace dwplan
