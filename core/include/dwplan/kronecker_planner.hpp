#pragma once
// Multiscale planning on a two-factor Kronecker chain P = P̄ ⊗ P̃ (paper Section VI-B) with a
// cost q that need not be separable (obstacles, a goal region).
//
// Each subspace has its own chain and wavelet tree; the level-j bases of the product space are
//   Φ_j = Φ̄_j ⊗ Φ̃_j,   |X_j| = |X̄_j| · |X̃_j|   (never materialized; Φ_0 = I),
// with the ordering of kronecker.hpp (state (x̄_i, x̃_k) has index i · ñ + k, basis (a, c) has
// index a · k̃ + c). The compressed operator of eq. lin_Bellman3,
//   M_j = Φ_jᵀ Q (P̄ ⊗ P̃) Φ_j,   Q = diag(exp(−h q)),
// is formed by a contraction that never builds an N-row dense matrix or anything N × N: with
// A = P̄ Φ̄_j (n̄ × k̄) and B = P̃ Φ̃_j (ñ × k̃),
//   S_i = Φ̃_jᵀ diag(Q_{i·}) B   (k̃ × k̃, one per position slice i of the first subspace),
//   M[(a,c),(b,d)] = Σ_i Φ̄_{ia} A_{ib} S_i[c,d],
// at cost O(n̄ ñ k̃² + n̄ k̄² k̃²); with a rank-r expansion of the weights (separable_expansion)
// the n̄ slices become r ≤ n̄ terms (kronecker_compressed_matrix). Levels too large to store
// M_j densely use the same product as a structured mat-vec, M_j w = (Φ̄ᵀ ⊗ Φ̃ᵀ) Q (A ⊗ B) w.
//
// The planner follows Algorithm 2 (multiscale_planner.hpp): coarse to fine from J to l, dense
// eigen-solve at small levels, power iteration (or Arnoldi) from the warm start
// w̃_j = [Φ_{j+1}]_{Φ_j} w_{j+1} = ([Φ̄_{j+1}]_{Φ̄_j} ⊗ [Φ̃_{j+1}]_{Φ̃_j}) w_{j+1} above, and
// ẑ_l = Φ_l w_l with the floor policy of floor_desirability. The trees span powers of Pᵀ, so
// for l ≥ 2 the rows of Φ̄_l vanish at states with no incoming transition (in the reduced model
// (∓2 m, ±1 m/s): at the wall, moving inward at full speed), and ẑ_l is floored there (v̂ =
// −log z_floor). Those states are never a successor, so a policy, which reads z at successors
// (eq. opt_con), does not depend on them. Every result is bit-identical for
// any thread count (each block row a of M_j is one task: a GEMM of fixed sizes, Σ_t in Eigen's
// fixed blocking order; the mat-vecs follow kronecker.hpp).
#include <Eigen/Core>

#include <cstdint>
#include <vector>

#include "dwplan/diffusion_wavelet_tree.hpp"
#include "dwplan/kronecker.hpp"
#include "dwplan/linear_operator.hpp"
#include "dwplan/markov_chain.hpp"
#include "dwplan/multiscale_planner.hpp"
#include "dwplan/task.hpp"

namespace dwplan {

/// The factors of Φ_j = Φ̄_j ⊗ Φ̃_j (the unpacked scaling functions of each tree at level j;
/// identities at level 0), for kronecker_apply: ẑ = Φ_j w. Throws InputError unless
/// 0 ≤ j ≤ min(levels).
std::vector<KroneckerFactor> kronecker_basis(const DiffusionWaveletTree& tree_bar,
                                             const DiffusionWaveletTree& tree_tilde, int j);

/// The weights as an n̄ × ñ matrix W(i, k) = weights[i · ñ + k], expanded as
/// W = Σ_{t<r} α_t β_tᵀ by a column-pivoting Householder QR (W Π = Q R, α = Q_{:,<r},
/// βᵀ = R_{<r,:} Πᵀ) that drops pivots |R_tt| ≤ 1e-15 |R_00|: exact to ~1e-14 ‖W‖. The rank r
/// is ≤ min(n̄, ñ); it is small when the cost is a few separable terms plus a function of a few
/// coordinates (e.g. r ≤ 20 for position-dependent obstacles on the 20 × 10 axis grids plus
/// separable velocity costs), and the contraction below then costs r instead of n̄ slices.
struct SeparableExpansion {
  Eigen::MatrixXd alpha;  ///< n̄ × r
  Eigen::MatrixXd beta;   ///< ñ × r
};
/// Throws InputError if weights does not have n_bar · n_tilde finite entries.
SeparableExpansion separable_expansion(const Eigen::VectorXd& weights, Eigen::Index n_bar,
                                       Eigen::Index n_tilde);

/// M = (Φ̄ ⊗ Φ̃)ᵀ diag(weights) (P̄ ⊗ P̃) (Φ̄ ⊗ Φ̃) as a dense k̄k̃ × k̄k̃ matrix by the contraction
/// above, generalized to the expansion W = Σ_t α_t β_tᵀ: M = Σ_t (Φ̄ᵀ diag(α_t) A) ⊗
/// (Φ̃ᵀ diag(β_t) B), cost O(r (n̄ k̄² + ñ k̃²) + r k̄² k̃²) (the slice-by-slice sum over i is the
/// case α_t = e_i, β_t = W(i, ·)). Φ̄ is n̄ × k̄ (any real matrix, orthonormal columns not
/// required), P̄ is n̄ × n̄, likewise for the second subspace; weights has n̄ · ñ entries (index
/// i · ñ + k), finite and ≥ 0. Agrees with the explicit product to ~1e-14 relative.
/// Throws InputError for inconsistent sizes, bad weights, k̄k̃ > 20,000 (3.2 GB), or
/// r · max(k̄², k̃²) > 2^27 (the slices would need more than 1 GB). threads: 0 = all cores.
Eigen::MatrixXd kronecker_compressed_matrix(const TransitionMatrix& P_bar,
                                            const SparseMatrixD& phi_bar,
                                            const TransitionMatrix& P_tilde,
                                            const SparseMatrixD& phi_tilde,
                                            const Eigen::VectorXd& weights, int threads = 0);
/// Same with a precomputed expansion of the weights (the planner computes it once per task).
Eigen::MatrixXd kronecker_compressed_matrix(const TransitionMatrix& P_bar,
                                            const SparseMatrixD& phi_bar,
                                            const TransitionMatrix& P_tilde,
                                            const SparseMatrixD& phi_tilde,
                                            const SeparableExpansion& expansion, int threads = 0);

/// The same M_j as a matrix-free operator: y = (Φ̄ᵀ ⊗ Φ̃ᵀ) Q ((P̄ Φ̄) ⊗ (P̃ Φ̃)) x, two
/// Kronecker mat-vecs through N = n̄ ñ values (cost ≈ that of two mat-vecs with Q (P̄ ⊗ P̃) when
/// Φ̄, Φ̃ are sparse; more when they are dense). Owns its factors (P Φ stored densely when more
/// than 30% full). Same input checks as kronecker_compressed_matrix (without the size limits).
class KroneckerCompressedOperator final : public LinearOperator {
 public:
  KroneckerCompressedOperator(const TransitionMatrix& P_bar, const SparseMatrixD& phi_bar,
                              const TransitionMatrix& P_tilde, const SparseMatrixD& phi_tilde,
                              Eigen::VectorXd weights, int threads = 0);
  Eigen::Index rows() const override { return rows_; }
  void perform_op(const double* x, double* y) const override;

 private:
  std::vector<KroneckerFactor> in_, out_;
  Eigen::VectorXd weights_;
  int threads_ = 0;
  Eigen::Index rows_ = 0;
};

/// Options of plan_kronecker; the fields shared with PlannerOptions mean the same.
struct KroneckerPlannerOptions {
  int level = 0;      ///< l: the output level, 0 ≤ l ≤ coarsest
  int coarsest = -1;  ///< J; −1 = min(tree_bar.levels(), tree_tilde.levels())
  LevelSolver solver = LevelSolver::power;
  /// Levels with |X_j| ≤ this are solved with dense_eigen (≥ 0, ≤ 3000; 0 = never dense).
  std::int64_t dense_max_size = 400;
  /// Levels j ≥ 1 with |X_j| ≤ this have M_j formed explicitly (dense, by the contraction);
  /// larger ones (and level 0, where M_0 = Q (P̄ ⊗ P̃)) use matrix-free operators. In [0, 20000].
  std::int64_t explicit_max_size = 6000;
  double tolerance = 1e-8;      ///< residual ‖M_j w − λ̂ w‖/‖w‖ at every level (> 0)
  int max_iterations = 100000;  ///< per level, ≥ 1
  int krylov_dimension = 0;     ///< Arnoldi ncv; 0 = min(|X_j|, 20)
  double z_floor = 1e-12;       ///< floor of ẑ relative to max ẑ, in (0, 1)
  int threads = 0;              ///< 0 = all cores
  /// Throws InputError naming the field, its value and the bound (levels = the trees' common
  /// number of levels).
  void validate(int levels) const;
};

/// Algorithm 2 on P = P̄ ⊗ P̃ with bases Φ̄_j ⊗ Φ̃_j. The trees must be built from P̄ and P̃;
/// the task has n̄ · ñ costs (index i · ñ + k). PlanResult as in plan_multiscale; per level,
/// `nnz` is |X_j|² for explicit levels and 0 for matrix-free ones, whose `method` is suffixed
/// "/kronecker" ("power/kronecker"). Throws InputError for bad options or sizes; numerical
/// failures are reported in the statuses.
PlanResult plan_kronecker(const TransitionMatrix& P_bar, const DiffusionWaveletTree& tree_bar,
                          const TransitionMatrix& P_tilde, const DiffusionWaveletTree& tree_tilde,
                          const Task& task, const KroneckerPlannerOptions& options);

}  // namespace dwplan
