#pragma once
// Multiscale planning on a Kronecker chain P = P_0 ⊗ P_1 (⊗ P_2) of two or three subspaces
// (paper Section VI-B; the 3-D translational reduced model (x, v_x) ⊗ (y, v_y) ⊗ (z, v_z) beyond
// the paper) with a cost q that need not be separable (obstacles, a goal region).
//
// Each subspace f has its own chain P_f (n_f states) and wavelet tree; the level-j bases of the
// product space are
//   Φ_j = Φ^(0)_j ⊗ Φ^(1)_j (⊗ Φ^(2)_j),   |X_j| = Π_f k_f,  k_f = |X^(f)_j|
// (never materialized; Φ_0 = I), with the ordering of kronecker.hpp (the last subspace's index
// varies fastest: for two factors state (x̄_i, x̃_k) has index i · ñ + k, basis (a, c) index
// a · k̃ + c). The compressed operator of eq. lin_Bellman3,
//   M_j = Φ_jᵀ Q (⊗_f P_f) Φ_j,   Q = diag(exp(−h q)),
// is formed by a contraction that never builds an N-row dense matrix or anything N × N.
//
// Two factors (P̄ ⊗ P̃): with A = P̄ Φ̄_j (n̄ × k̄) and B = P̃ Φ̃_j (ñ × k̃),
//   S_i = Φ̃_jᵀ diag(Q_{i·}) B   (k̃ × k̃, one per position slice i of the first subspace),
//   M[(a,c),(b,d)] = Σ_i Φ̄_{ia} A_{ib} S_i[c,d],
// at cost O(n̄ ñ k̃² + n̄ k̄² k̃²); with a rank-r expansion of the weights W (n̄ × ñ) =
// Σ_t α_t β_tᵀ (separable_expansion) the n̄ slices become r ≤ n̄ terms:
//   M = Σ_t (Φ̄ᵀ diag(α_t) A) ⊗ (Φ̃ᵀ diag(β_t) B).
// Three factors: the weights as W (n_0 × n_1 n_2) = Σ_t α_t β_tᵀ and each β_t, as an n_1 × n_2
// matrix, again = Σ_s γ_ts δ_tsᵀ (kronecker_weight_expansion), so
//   M = Σ_t X_t ⊗ N_t,   X_t = Φ^(0)ᵀ diag(α_t) P_0 Φ^(0),
//   N_t = Σ_s (Φ^(1)ᵀ diag(γ_ts) P_1 Φ^(1)) ⊗ (Φ^(2)ᵀ diag(δ_ts) P_2 Φ^(2))
// (N_t is the two-factor M of the weights β_t). With r_0 outer and r_1 = max_t r_t inner terms,
// the cost is O(r_0 n_0 k_0² + r_0 r_1 (n_1 k_1² + n_2 k_2²) + r_0 r_1 (k_1 k_2)² + r_0 |X_j|²)
// flops and O(r_0 (k_1 k_2)² + |X_j|²) memory; the expansion costs one QR of the
// n_1 n_2 × n_0 matrix Wᵀ (O(n_0² n_1 n_2), e.g. 3.2·10^9 flops for 200³ states) and r_0
// QRs of n_1 × n_2. Nothing N-sized but the weight vector and its copy as W is formed. For the
// 8·10^6-state task of bench/kronecker_benchmark.cpp (obstacles and a goal that depend on the
// positions, a separable velocity cost) r_0 ≤ 20 and r_t ≤ 20 (the position grids).
// Levels too large to store M_j densely use the same product as a structured mat-vec,
// M_j w = (⊗ Φ^(f)ᵀ) Q (⊗ P_f Φ^(f)) w, two Kronecker mat-vecs through N values.
// Measured on the 8·10^6-state task (bench/kronecker_benchmark.cpp, BM_ThreeFactorPlan, 2
// threads on a shared 2-core box): level 4 (37³ = 50,653 bases, matrix-free, warm-started
// Arnoldi) in 5–9 s against 34 s (power) and 43 s (Arnoldi) at full resolution, λ error 1.2e-3.
// Its mat-vec (dense 200 × 37 factors, ≈ 7·10^8 flops) costs ≈ 0.4–0.5 of a full-resolution
// one, so the speed-up is bounded by that and the iteration counts; levels ≥ 5 (explicit M_j)
// take ≈ 2 s, most of it the weights' expansion and the unpacking of ẑ to 8·10^6 values.
//
// The planner follows Algorithm 2 (multiscale_planner.hpp): coarse to fine from J to l, dense
// eigen-solve at small levels, power iteration (or Arnoldi) from the warm start
// w̃_j = [Φ_{j+1}]_{Φ_j} w_{j+1} = (⊗_f [Φ^(f)_{j+1}]_{Φ^(f)_j}) w_{j+1} above, and
// ẑ_l = Φ_l w_l with the floor policy of floor_desirability. The trees span powers of Pᵀ, so
// for l ≥ 2 the rows of Φ̄_l vanish at states with no incoming transition (in the reduced model
// (∓2 m, ±1 m/s): at the wall, moving inward at full speed), and ẑ_l is floored there (v̂ =
// −log z_floor). Those states are never a successor, so a policy, which reads z at successors
// (eq. opt_con), does not depend on them. Every result is bit-identical for
// any thread count (each block row a of M_j is one task: a GEMM of fixed sizes, Σ_t in Eigen's
// fixed blocking order; each N_t is one task; the mat-vecs follow kronecker.hpp).
#include <Eigen/Core>

#include <cstdint>
#include <functional>
#include <mutex>
#include <vector>

#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/planning/linear_operator.hpp"
#include "dwplan/planning/multiscale_planner.hpp"
#include "dwplan/planning/task.hpp"
#include "dwplan/quadrotor/kronecker.hpp"
#include "dwplan/tree/diffusion_wavelet_tree.hpp"

namespace dwplan {

/// One subspace of a Kronecker chain for the planner: its chain P_f and the wavelet tree built
/// from it. Holds pointers: both must outlive the call that uses it.
struct KroneckerSubspace {
  KroneckerSubspace(const TransitionMatrix& chain, const DiffusionWaveletTree& wavelet_tree)
      : P(&chain), tree(&wavelet_tree) {}
  const TransitionMatrix* P;
  const DiffusionWaveletTree* tree;
};

/// One subspace at one level for the contraction: its chain P_f (n_f × n_f) and a basis Φ_f
/// (n_f × k_f; any real matrix, orthonormal columns not required). Holds pointers: both must
/// outlive the call (or the object) that uses it.
struct SubspaceBasis {
  SubspaceBasis(const TransitionMatrix& chain, const SparseMatrixD& basis)
      : P(&chain), phi(&basis) {}
  const TransitionMatrix* P;
  const SparseMatrixD* phi;
};

/// The factors of Φ_j = ⊗_f Φ^(f)_j (the unpacked scaling functions of each tree at level j;
/// identities at level 0), for kronecker_apply: ẑ = Φ_j w. Throws InputError unless there are
/// 2 or 3 trees and 0 ≤ j ≤ min(levels).
std::vector<KroneckerFactor> kronecker_basis(
    const std::vector<std::reference_wrapper<const DiffusionWaveletTree>>& trees, int j);
/// Two trees (Φ̄_j ⊗ Φ̃_j).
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

/// The weights of a chain of 2 or 3 subspaces (sizes n_f) expanded for the contraction:
/// `outer` expands W (n_0 × n_1 ⋯) as separable_expansion does (same rank rule; for three
/// subspaces through a blocked QR of the tall Wᵀ followed by the column-pivoting QR of its n_0 ×
/// n_0 triangle, which is faster for wide W) and, for three subspaces, inner[t] =
/// separable_expansion(outer.beta.col(t), n_1, n_2), so that
/// W(i, k, m) = Σ_t α_t(i) Σ_s γ_ts(k) δ_ts(m) to ~1e-14 ‖W‖ (α = outer.alpha, γ_ts =
/// inner[t].alpha.col(s), δ_ts = inner[t].beta.col(s)); inner is empty for two subspaces.
struct KroneckerWeightExpansion {
  std::vector<Eigen::Index> sizes;  ///< n_f
  SeparableExpansion outer;
  std::vector<SeparableExpansion> inner;
};
/// Throws InputError unless sizes has 2 or 3 entries ≥ 1 with product weights.size() and the
/// weights are finite. threads (0 = all cores) parallelizes the inner expansions (each is one
/// task: the result does not depend on it).
KroneckerWeightExpansion kronecker_weight_expansion(const Eigen::VectorXd& weights,
                                                    const std::vector<Eigen::Index>& sizes,
                                                    int threads = 0);

/// M = (⊗ Φ_f)ᵀ diag(weights) (⊗ P_f) (⊗ Φ_f) as a dense |X| × |X| matrix, |X| = Π k_f, by the
/// contraction above (2 or 3 subspaces); weights has Π n_f entries (kronecker.hpp order), finite
/// and ≥ 0. Agrees with the explicit product to ~1e-14 relative (tested to 1e-12 for three
/// factors). Throws InputError for 0, 1 or > 3 subspaces, inconsistent sizes, bad weights,
/// |X| > 20,000 (3.2 GB), or slices above 2^27 values (1 GB): r · max(k_0², k_1²) for two
/// factors; r_0 · (k_1 k_2)² and r_t · max(k_1², k_2²) for three. threads: 0 = all cores.
Eigen::MatrixXd kronecker_compressed_matrix(const std::vector<SubspaceBasis>& subspaces,
                                            const Eigen::VectorXd& weights, int threads = 0);
/// Same with a precomputed expansion of the weights (the planner computes it once per task).
Eigen::MatrixXd kronecker_compressed_matrix(const std::vector<SubspaceBasis>& subspaces,
                                            const KroneckerWeightExpansion& expansion,
                                            int threads = 0);

/// Two subspaces: M = (Φ̄ ⊗ Φ̃)ᵀ diag(weights) (P̄ ⊗ P̃) (Φ̄ ⊗ Φ̃), cost
/// O(r (n̄ k̄² + ñ k̃²) + r k̄² k̃²) (the slice-by-slice sum over i is the case α_t = e_i,
/// β_t = W(i, ·)). Same contract as the vector form.
Eigen::MatrixXd kronecker_compressed_matrix(const TransitionMatrix& P_bar,
                                            const SparseMatrixD& phi_bar,
                                            const TransitionMatrix& P_tilde,
                                            const SparseMatrixD& phi_tilde,
                                            const Eigen::VectorXd& weights, int threads = 0);
/// Same with a precomputed two-factor expansion.
Eigen::MatrixXd kronecker_compressed_matrix(const TransitionMatrix& P_bar,
                                            const SparseMatrixD& phi_bar,
                                            const TransitionMatrix& P_tilde,
                                            const SparseMatrixD& phi_tilde,
                                            const SeparableExpansion& expansion, int threads = 0);

/// The same M_j as a matrix-free operator: y = (⊗ Φ_fᵀ) Q (⊗ P_f Φ_f) x, two Kronecker
/// mat-vecs through N = Π n_f values (cost ≈ that of two mat-vecs with Q (⊗ P_f) when the Φ_f
/// are sparse; more when they are dense: for three 200 × 37 dense factors ≈ 7·10^8 flops per
/// product at N = 8·10^6). Owns its factors (P Φ stored densely when more than 30% full) and
/// one N-sized scratch vector (reused; concurrent perform_op calls on one object are serialized
/// by a mutex). Same input checks as kronecker_compressed_matrix (without the size limits).
class KroneckerCompressedOperator final : public LinearOperator {
 public:
  KroneckerCompressedOperator(const std::vector<SubspaceBasis>& subspaces, Eigen::VectorXd weights,
                              int threads = 0);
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
  mutable std::mutex mutex_;
  mutable Eigen::VectorXd scratch_;
};

/// Options of plan_kronecker; the fields shared with PlannerOptions mean the same.
struct KroneckerPlannerOptions {
  int level = 0;      ///< l: the output level, 0 ≤ l ≤ coarsest
  int coarsest = -1;  ///< J; −1 = the trees' common number of levels (min over subspaces)
  LevelSolver solver = LevelSolver::power;
  /// Levels with |X_j| ≤ this are solved with dense_eigen (≥ 0, ≤ 3000; 0 = never dense).
  std::int64_t dense_max_size = 400;
  /// Levels j ≥ 1 with |X_j| ≤ this have M_j formed explicitly (dense, by the contraction);
  /// larger ones (and level 0, where M_0 = Q (⊗ P_f)) use matrix-free operators. In [0, 20000].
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

/// Algorithm 2 on P = ⊗_f P_f (2 or 3 subspaces) with bases Φ_j = ⊗_f Φ^(f)_j. Each tree must
/// be built from its chain; the task has Π n_f costs (kronecker.hpp order). PlanResult as in
/// plan_multiscale; per level, `nnz` is |X_j|² for explicit levels and 0 for matrix-free ones,
/// whose `method` is suffixed "/kronecker" ("power/kronecker"). Memory beyond the inputs: for a
/// matrix-free level a few N-sized vectors (the weights, the operator's scratch, ẑ and v̂: ≈ 5 N
/// doubles, 320 MB at N = 8·10^6) plus the solver's vectors of |X_j|; for an explicit level
/// |X_j|² doubles and the expansion's copy of the weights. Throws InputError for fewer than 2 or
/// more than 3 subspaces, bad options or sizes; numerical failures are reported in the statuses.
PlanResult plan_kronecker(const std::vector<KroneckerSubspace>& subspaces, const Task& task,
                          const KroneckerPlannerOptions& options);
/// Two subspaces (P̄ ⊗ P̃, the 4-D reduced model).
PlanResult plan_kronecker(const TransitionMatrix& P_bar, const DiffusionWaveletTree& tree_bar,
                          const TransitionMatrix& P_tilde, const DiffusionWaveletTree& tree_tilde,
                          const Task& task, const KroneckerPlannerOptions& options);

}  // namespace dwplan
