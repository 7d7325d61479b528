#pragma once
// Issue 15 (closed loop at scale, the quadrotor): Algorithm 2 on a Kronecker chain
// P = P_0 ⊗ P_1 (⊗ P_2) whose subspaces carry LOCALIZED trees (dwplan/tree/localized_tree.hpp),
// i.e. non-orthonormal bases. The counterpart of plan_kronecker (kronecker_planner.hpp) for the
// Galerkin pencil of plan_galerkin (dwplan/planning/galerkin_planner.hpp).
//
// Quick reference:
//   LocalizedTree tx = LocalizedTree::build(x.chain.P, {}, &coords_x), ty = …;
//   PlanResult plan = plan_kronecker_galerkin({{x.chain.P, tx}, {y.chain.P, ty}}, task, options);
//   raw ẑ_l (before the floor, e.g. for the Bellman completion):
//     kronecker_apply(kronecker_localized_basis(subspaces, l), plan.levels.front().w)
//   plan.levels[j − l].method: "dense/whitened", "<solver>/whitened", "identity", … (see below)
//
// Per subspace f and level j the tree gives Φ^(f)_j (n_f × k_f), its Gram G^(f)_j = Φ^(f)ᵀ Φ^(f)
// (SPD, unit diagonal) and C^(f)_j (Φ^(f)_{j+1} = Φ^(f)_j C^(f)_j). With the product basis
// Φ_j = ⊗_f Φ^(f)_j (never materialized) each level is the Galerkin pencil of eq. lin_Bellman3
//   M_j w = λ̂_j G_j w,   M_j = Φ_jᵀ Q (⊗_f P_f) Φ_j,   G_j = ⊗_f G^(f)_j,
// since (⊗Φ_f)ᵀ(⊗Φ_f) = ⊗(Φ_fᵀΦ_f). M_j is formed by the contraction of kronecker_planner.hpp
// (kronecker_compressed_matrix, any real Φ_f) when |X_j| ≤ explicit_max_size, else applied as the
// matrix-free KroneckerCompressedOperator; the weights' expansion is computed once per task.
//
// Solving each level, coarse (J) to fine (l). G_j = ⊗ G^(f)_j, so G_j^{-1/2} is the Kronecker
// product of the factors' — but cond(G_j) is the PRODUCT of the factors' (default axis trees of the
// quadrotor: ~2·10^7 each at level 4, ~4·10^14 for G_4; at precision 1e-5 ~10^12 each), and the
// plain reduction L⁻¹ M L⁻ᵀ then has spurious eigenvalues of round-off (measured: λ̂_4 = 4,241
// for λ = 0.33). Each factor is therefore whitened with truncation:
//   G^(f)_j = U Λ Uᵀ,  W_f = U_r Λ_r^{-1/2} over the eigenvalues ≥ gram_cutoff · max Λ,
// so B_j = ⊗_f Φ^(f)_j W_f is an orthonormal basis of the numerically resolved part of span Φ_j
// (all of it when no eigenvalue is cut) and the level is the standard problem
//   S_j y = λ̂_j y,   S_j = B_jᵀ Q (⊗ P_f) B_j,   w_j = (⊗ W_f) y
// (S_j = (⊗W_f)ᵀ M_j (⊗W_f): the same pencil restricted to the kept span), S_j formed by the
// contraction with the factors Φ^(f) W_f (|S_j| ≤ explicit_max_size) or applied matrix-free.
//   - |S_j| ≤ dense_max_size: "dense/whitened", solve_pencil_dense(S_j, I) (all eigenvalues, the
//     top by largest real part, a complex top reported as numerical_issue).
//   - larger: "<solver>/whitened" (Arnoldi by default: S_j is not symmetric) from the warm start
//     y₀ = (⊗ W_f⁺) w̃_j, W_f⁺ = Λ_r^{1/2} U_rᵀ, w̃_j = (⊗_f C^(f)_j) w_{j+1} (Alg. 2 lines 6–9);
//     "/kronecker" when matrix-free.
//   - levels with Φ_j = I in every subspace (below the trees' first compression, e.g. level 0)
//     are the plain problem Q (⊗ P_f) (methods "dense", "<solver>", "<solver>/kronecker").
//   - a step j → j+1 that keeps V_j in every subspace (C^(f)_j = I, identity_basis) reuses level
//     j+1's pencil and solution ("identity").
//   λ̂_j and the residual recorded are those of S_j (‖S y − λ̂ y‖/‖y‖, y = the whitened vector).
// Then ẑ_l = Φ_l w_l (Alg. 2 line 10; sign Σ ẑ > 0), floored as plan_kronecker does
// (floor_desirability, z_floor relative to max ẑ); the Bellman completion of the floored entries
// is the caller's (kronecker_completion.hpp on the same chain, with λ̂_l).
// Measured (dwplan quadrotor --basis localized, 50 runs, default axis trees: 200 200 151 67 14 6
// 3 3 3 functions per axis at levels 0–8): level 4 has 14² = 196 bases (the orthonormal axis
// trees 37² = 1,369) and λ̂_4 is 40 % below λ (0.197 vs 0.328; orthonormal 12 %); level 3 (67² =
// 4,489) is 3 % below. No level reports numerical_issue. With the floor-only completion
// (--refine-below 0, 27–40 % of the states re-solved) level 4 reaches 3 / 12 of 50 (tasks 1 / 2),
// level 3 37 / 26; the coarse span does not carry v far from the goal.
// Where level 4 goes wrong (issue 15; scratch probes against the level-0 z, max z = 1): the SPAN,
// not λ̂ or the pencil. The best approximation of z in span Φ_4 (orthogonal projection, per-axis
// SVD) errs by 0.92 / 0.94 of max z (tasks 1 / 2) with the default 14 functions per axis, 0.80 /
// 0.74 with 36 (ε 1e-5), 0.69 / 0.64 with 53 (ε 1e-6), and 0.53 at level 3 (67 per axis); the
// Galerkin ẑ_4 is as far off (0.94 at the goal's peak, mean relative error 80 % where z > 0.1).
// Cause: z, as a 200 × 200 matrix over the two axes, is nearly Kronecker rank 1 (singular values
// 13.8, 1.0, 0.86, …), and span Φ̄_4 misses its axis factor u_0 by 0.73 (unit vector; level 3:
// 0.40; the orthonormal tree's 37 functions at level 4: 0.51). u_0 varies ~10× across the
// velocities near the goal and has a cliff there (at x = 1.58 m from 0.32 to 2e-9 between
// neighbouring velocities, where the one-step mean leaves the arena), structure that functions
// diffused over 2^4 steps (velocity std 0.456 m/s per step, 2 grid spacings) lack; lowering
// the leaving and obstacle costs from 30 to 3 leaves the error at 0.95. So no λ fixes it: the
// completion with the EXACT λ and the floor-only region (28 / 27 % re-solved) reaches 5 / 13 of
// 50 (λ̂_4: 3 / 12); with a region of the level-0 runs' positions (40 / 19 % of the states, plus
// the floored ones) 12 / 9. The exact λ only helps the large regions: --refine-below 0.03
// (93 / 87 %) 47 / 44 (λ̂_4: 12 / 48), 0.1 (99 / 97 %) 50 / 50 (λ̂_4: 49 / 47). The goal's
// Dirichlet balls (planning/goal_eigenvalue.hpp) do not give that λ here: seeded at the least v̂_4
// they fail on the first ball (256 states) on both tasks, seeded at the exact least v they get one
// ball, 33 % below λ, and fail at 512: z is broad near the goal (2,210 states ≥ 0.1 max z), and
// about half of a breadth-first ball's states cannot return to the seeds inside it (reducible
// Q_F P_FF: the Collatz–Wielandt bracket does not close). Even the orthonormal level 4 (37²
// bases) with the floor-only completion reaches only 44 / 20 while re-solving 42 / 41 %: ≥ 45 /
// 50 at ≤ 25 % re-solved is out of reach of these level-4 spans.
// Determinism: the contraction and the Kronecker mat-vecs are thread-count independent
// (kronecker_planner.hpp, kronecker.hpp); the whitening is serial. 1 and 2 threads give the same
// bits.
#include <Eigen/Core>

#include <cstdint>
#include <vector>

#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/planning/multiscale_planner.hpp"
#include "dwplan/planning/task.hpp"
#include "dwplan/quadrotor/kronecker.hpp"
#include "dwplan/tree/localized_tree.hpp"

namespace dwplan {

/// One subspace of a Kronecker chain with a localized tree built from its chain. Holds pointers:
/// both must outlive the call that uses it.
struct LocalizedKroneckerSubspace {
  LocalizedKroneckerSubspace(const TransitionMatrix& chain, const LocalizedTree& localized_tree)
      : P(&chain), tree(&localized_tree) {}
  const TransitionMatrix* P;
  const LocalizedTree* tree;
};

/// The factors of Φ_j = ⊗_f Φ^(f)_j (unpacked localized scaling functions; identities at level
/// 0) for kronecker_apply: ẑ = Φ_j w. Throws InputError unless there are 2 or 3 subspaces with
/// trees of their chains' sizes and 0 ≤ j ≤ the trees' common number of levels.
std::vector<KroneckerFactor> kronecker_localized_basis(
    const std::vector<LocalizedKroneckerSubspace>& subspaces, int j);

/// The level-j pencil as dense matrices (|X_j| ≤ 20,000, as kronecker_compressed_matrix):
/// M = Φ_jᵀ diag(weights) (⊗ P_f) Φ_j by the contraction, G = ⊗_f G^(f)_j. For tests and small
/// levels. Same input checks as kronecker_localized_basis plus the weights' (Π n_f entries,
/// finite, ≥ 0).
struct KroneckerGalerkinPencil {
  Eigen::MatrixXd M, G;
};
KroneckerGalerkinPencil kronecker_galerkin_pencil(
    const std::vector<LocalizedKroneckerSubspace>& subspaces, const Eigen::VectorXd& weights, int j,
    int threads = 0);

/// Options of plan_kronecker_galerkin; the fields shared with KroneckerPlannerOptions mean the
/// same.
struct KroneckerGalerkinOptions {
  int level = 0;      ///< l: the output level, 0 ≤ l ≤ coarsest
  int coarsest = -1;  ///< J; −1 = the trees' common number of levels (min over subspaces)
  LevelSolver solver = LevelSolver::arnoldi;  ///< the whitened levels' solver
  /// Levels with |X_j| ≤ this are solved by solve_pencil_dense (0 … 3000; 0 = never dense).
  std::int64_t dense_max_size = 400;
  /// Levels (with Φ_j ≠ I) with |X_j| ≤ this have M_j formed explicitly; larger ones are
  /// matrix-free. In [0, 20000].
  std::int64_t explicit_max_size = 6000;
  /// Per-subspace Gram eigenvalues below this share of the largest are dropped by the whitening
  /// (see the top of this header), in [0, 1); 0 keeps every positive direction.
  double gram_cutoff = 1e-8;
  double tolerance = 1e-10;     ///< residual of every level's solve (> 0)
  int max_iterations = 100000;  ///< per whitened level, ≥ 1
  int krylov_dimension = 0;     ///< Arnoldi ncv; 0 = min(|X_j|, 20)
  double z_floor = 1e-12;       ///< floor of ẑ relative to max ẑ, in (0, 1)
  int threads = 0;              ///< 0 = all cores; results do not depend on it
  /// Throws InputError naming the field, its value and the bound (levels = the trees' common
  /// number of levels).
  void validate(int levels) const;
};

/// Algorithm 2 on ⊗_f P_f with the localized product bases (see the top of this header). The
/// task has Π n_f costs (kronecker.hpp order). PlanResult as plan_kronecker's: per level the
/// method, λ̂_j, the residual, iterations, mat-vecs, w_j (|X_j| = Π k_f coefficients in Φ_j);
/// nnz = |S_j|² for explicit levels, 0 for matrix-free ones. Throws InputError for fewer than 2 or
/// more than 3 subspaces, trees of other sizes, bad options or tasks; numerical failures (a complex
/// top eigenvalue, an unconverged Arnoldi) are reported in the statuses.
PlanResult plan_kronecker_galerkin(const std::vector<LocalizedKroneckerSubspace>& subspaces,
                                   const Task& task, const KroneckerGalerkinOptions& options);

}  // namespace dwplan
