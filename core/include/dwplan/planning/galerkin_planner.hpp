#pragma once
// Phase (iii), issue 15: global planning (paper Section IV-B, Algorithm 2) on the localized tree
// (dwplan/tree/localized_tree.hpp), whose bases are not orthonormal. Each level is the Galerkin
// pencil of eq. lin_Bellman3 with the Gram matrix on the right:
//   M_j w_j = λ̂_j G_j w_j,   M_j = Φ_jᵀ Q P Φ_j,   G_j = Φ_jᵀ Φ_j   (tree.gram(j), SPD)
// (with Φ orthonormal G_j = I and this is plan_multiscale's problem).
//
// Quick reference:
//   GalerkinOperators ops = GalerkinOperators::build(tree, chain.P, l, threads);  // once per tree
//   PlanResult plan = plan_galerkin(tree, ops, chain.P, task, GalerkinPlannerOptions{});
//   plan.z, plan.v, plan.lambda, plan.levels[j − l] (PlannerLevel; method "dense",
//   "dense_shift_invert", "shift_invert", or "identity" for a level with C_j = I, which reuses
//   level j+1's pencil and solution)
//
// Forming M_l without anything dense of size |X| × n_l (Alg. 2 line 1). M_l(Q) = Φ_lᵀ diag(Q) K_l
// with K_l = P Φ_l is linear in the diagonal Q. GalerkinOperators keeps K_l and
// A_l = Φ_lᵀ K_l once per tree and output level; for a task with the background weight c (the most
// frequent entry of Q) and R = {n : Q_n ≠ c},
//   M_l = c A_l + Φ_l[R, :]ᵀ diag(Q_R − c) K_l[R, :],
// so a goal-disk task costs only the rows of its disk. At l = 0 (Φ_0 = I) M_0 = Q P itself.
//
// Coarse to fine (Alg. 2 lines 2–9): M_{j+1} = C_jᵀ M_j C_j (exact for this tree, since
// Φ_{j+1} = Φ_j C_j), then for j = J … l:
//   - n_j ≤ dense_max_size: "dense" (solve_pencil_dense): Cholesky G_j = L Lᵀ, the eigenvalues of
//     L⁻¹ M_j L⁻ᵀ (Eigen::EigenSolver), the one of largest real part μ, the vector by inverse
//     iteration on (M_j, G_j) at σ next to μ. A complex top eigenvalue (|Im μ| > 1e-8 |μ|) or a
//     failed Cholesky is reported as numerical_issue. Coarse levels are solved this way even with
//     a warm start: there it is too rough for a shift next to it to single out the top.
//   - larger levels: shift-invert inverse iteration on the pencil, x ← (M_j − σ G_j)⁻¹ G_j x,
//     from the warm start w̃_j = C_j w_{j+1} (Alg. 2 lines 6–9); σ starts just above the warm
//     start's Rayleigh quotient ρ = w̃ᵀ M w̃ / w̃ᵀ G w̃ (= λ̂_{j+1}, since M_{j+1} = C_jᵀ M_j C_j)
//     by twice the warm residual, and is moved to the current quotient (refactorizing) while the
//     iteration stalls. One sparse LU (UMFPACK, "shift_invert") per shift, or a dense LU
//     ("dense_shift_invert") when M_j has more than dense_fill · n_j² nonzeros.
//   The residual reported at every level is ‖M_j w − λ̂ G_j w‖ / ‖G_j w‖ with λ̂ = wᵀ M w / wᵀ G w,
//   recomputed by dwplan from the returned pair.
// Then ẑ_l = Φ_l w_l (Alg. 2 line 10), the sign fix Σ ẑ > 0, λ from the Dirichlet problems around
// the goal (planning/goal_eigenvalue.hpp; GalerkinPlannerOptions::goal_eigenvalue), the
// nonpositive policy of dwplan/planning/desirability_policy.hpp (Bellman completion by default,
// with that λ) and v̂ = −log ẑ, never NaN or Inf. Why the goal's λ: the completion re-solves far
// rows with a fixed λ and an error δ in log λ adds δ per step there; measured on the depth-4
// fractal task at the room level (balanced): λ relative error 5.0e-4 → 4e-15, route RMS v error
// 3.96 % → 2.74 % of the v range, v at the start −12.4 → −7.3. Balanced, the completion also
// re-solves every row beyond trusted_range of the goal (the room-level v̂ is ~8 % too flat along
// the route, and the completion with the goal's λ is exact given its boundary): route error
// 2.74 % → 0.66 %, mean over the ten depth-4 scale tasks 2.5 % (see trusted_range).
//
// Balancing (issue 14, GalerkinPlannerOptions::balanced): far from the goal z = e^{−v} is far
// below what an eigensolver resolves relative to max z (v ranges over ≈ 95 at depth 4), so w_j's
// small coordinates are noise. With d_k the guess of v at the anchor of function k and
// D = diag(e^{−d}), the balanced pencil M'_ab = M_ab e^{d_a − d_b}, G'_ab = G_ab e^{d_a − d_b}
// (the pencil D⁻¹ M D s = λ D⁻¹ G D s, w = D s) has the same eigenvalues and a solution s of small
// range when d ≈ v; the entries only couple overlapping functions, so the factors stay moderate,
// and M_l is still formed by the background/region split. d at level j is level j+1's v̂ at
// level j's anchors, −log Σ_m Φ_{j+1}[a_k, m] s_m e^{−d_m} (a signed log-sum-exp over the rows of
// the unpacked Φ_{j+1} at the anchors; the sign of level j+1's solution is chosen so that most of
// these sums are positive, and anchors with a nonpositive sum get the largest d of level j+1);
// the warm start is D⁻¹ C_j w_{j+1}, formed the same way. Then up to balance_rounds rounds per
// level: d ← d − log(|s| / max |s|) on resolved coordinates (|s| ≥ resolve_threshold · max |s|;
// coefficients in a non-orthogonal basis may be negative), d ← d − log(resolve_threshold) on the
// others, until every coordinate is resolved and max − min log |s| ≤ balance_range. The result is
// unpacked in the log domain, v̂_n = −log Σ_k Φ_nk s_k e^{−d_k} (a signed log-sum-exp per row),
// so no number below ~1e-250 is formed; rows with a nonpositive sum are completed on the
// balanced chain B = D_v⁻¹ Q P D_v (balanced_solve.hpp: balanced_matrix) for D_v = diag(e^{−v̂}),
// where the good rows have z̃ = 1. PlanResult::v is then finite at any depth; PlanResult::z =
// e^{−v} may underflow to 0 (write v). Level records hold the balanced pencil's residual and
// w = s e^{−(d − min d)}.
// Each level's eigenvalue comes from the unbalanced pencil (its G is symmetric, so the dense
// reduction and the warm shift stay reliable); every round's balanced vector is then one inverse
// iteration at σ just above it.
// What it cannot do: the pencil's Galerkin solution is the same with or without balancing (only
// its floating-point resolution changes), so where the coarse subspace does not carry the range
// the coarse levels' v̂ do not either (the 300-state corridor of the tests: level 5's v̂ spans ~18
// of 468), and the full-resolution levels then need ~range / 20 rounds (24 on that corridor).
//
// Determinism: every product is split into column blocks of a fixed size (never derived from the
// thread count) and each column is computed by one task, so 1 and 2 threads give the same bits.
#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <cstdint>
#include <limits>
#include <string>

#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/planning/desirability_policy.hpp"
#include "dwplan/planning/goal_eigenvalue.hpp"
#include "dwplan/planning/multiscale_planner.hpp"
#include "dwplan/planning/task.hpp"
#include "dwplan/tree/localized_tree.hpp"

namespace dwplan {

/// The task-independent products of one output level l of a localized tree (built once per tree
/// and level, reused by every task on that world).
class GalerkinOperators {
 public:
  GalerkinOperators() = default;

  /// K_l = P Φ_l and A_l = Φ_lᵀ K_l. P: the chain the tree was built from (same size and
  /// fingerprint, else InputError); 0 ≤ level ≤ tree.levels(); threads ≥ 0 (0 = all cores; the
  /// bits do not depend on it).
  static GalerkinOperators build(const LocalizedTree& tree, const TransitionMatrix& P, int level,
                                 int threads = 0);

  int level() const { return level_; }                              ///< l
  std::int64_t states() const { return states_; }                   ///< |X|
  std::int64_t dim() const { return dim_; }                         ///< n_l
  std::uint64_t chain_fingerprint() const { return fingerprint_; }  ///< of P (tree_io.hpp)
  const SparseMatrixD& propagated() const { return propagated_; }   ///< K_l = P Φ_l (|X| × n_l)
  const SparseMatrixD& background() const { return background_; }   ///< A_l = Φ_lᵀ P Φ_l
  /// log r of P's detailed-balance measure (detect_reversibility), empty when P is not reversible:
  /// with it the completion's sparse solves are Cholesky factorizations (mmatrix_solver.hpp).
  const Eigen::VectorXd& log_reversibility() const { return log_r_; }
  double build_seconds() const { return seconds_; }
  /// Φ_l stored by rows (for unpacking ẑ_l = Φ_l w_l row by row).
  const Eigen::SparseMatrix<double, Eigen::RowMajor>& scaling_rows() const { return phi_rows_; }

  /// M_l = Φ_lᵀ diag(q_weights) P Φ_l by the background/region split of the header
  /// (q_weights: |X| finite entries, e.g. Task::weights(); else InputError). If `region_rows` is
  /// given it receives |R|, the number of rows whose weight differs from the background.
  SparseMatrixD galerkin_matrix(const Eigen::VectorXd& q_weights, int threads = 0,
                                std::int64_t* region_rows = nullptr) const;

 private:
  int level_ = -1;
  std::int64_t states_ = 0, dim_ = 0;
  std::uint64_t fingerprint_ = 0;
  double seconds_ = 0;
  SparseMatrixD propagated_, background_;
  Eigen::VectorXd log_r_;
  /// Φ_l and K_l stored by rows, so the rows of a task's region are read without a search.
  Eigen::SparseMatrix<double, Eigen::RowMajor> phi_rows_, propagated_rows_;
};

struct GalerkinPlannerOptions {
  int coarsest = -1;  ///< J: the coarsest level solved; −1 = tree.levels(); l ≤ J ≤ tree.levels()
  /// Levels with n_j ≤ this are solved densely (O(n_j³); 0 … 3000; 0 = never dense).
  std::int64_t dense_max_size = 400;
  /// Levels above dense_max_size whose M_j has more than this share of nonzeros (in (0, 1]) run
  /// the inverse iteration with a dense LU ("dense_shift_invert"): a sparse LU of a pencil this
  /// full fills in (depth 4, 2,510 bases at 9 % fill: UMFPACK 15.6 s against ~1 s dense).
  double dense_fill = 0.05;
  /// Residual ‖M_j w − λ̂ G_j w‖ / ‖G_j w‖ at every level (> 0).
  double tolerance = 1e-10;
  int max_iterations = 300;      ///< inverse-iteration steps per iterative level (≥ 1)
  int max_refactorizations = 6;  ///< LU refactorizations with a closer shift per level (≥ 0)
  /// Floor of ẑ relative to max ẑ, in (0, 1). Balanced with the Bellman completion, the completed
  /// entries are ratios to the coarse guess: they are kept however small, and only the entries the
  /// completion leaves nonpositive take this floor.
  double z_floor = 1e-12;
  /// Balanced with the Bellman completion: the rows whose v̂ exceeds its least by more than this
  /// (≥ 0) are re-solved from the Bellman equation with the goal's λ, the rest are its boundary
  /// values. The plain path does the same beyond −log z_floor = 27.6, where ẑ stops being
  /// resolved; here the limit is the basis, not the arithmetic: the room-level v̂ is accurate near
  /// the goal and ~8 % too flat along the route, and the completion with the goal's λ is exact
  /// given its boundary. Measured, depth-4 fractal tasks (fractal / room332 / room302, route RMS
  /// error as a share of the v range; plan time beside other jobs): ∞ (only nonpositive rows)
  /// 2.74 / 10.5 / 9.2 % in 0.46–0.61 s; 30: 1.45 / 1.39 / 1.06 %; 15: 0.66 / 0.15 / 0.13 % in
  /// 0.63–0.78 s; 8: 0.25 / 0.04 / 0.04 %. Cost: the completion's sparse LU grows from ~45 % to
  /// ~95 % of the states. Where that completion leaves rows unresolved (the guess far below v
  /// over a large region: at depth 5, 22–42 % of the re-solved rows), the nonpositive rows alone
  /// are re-solved as well and the result with fewer unresolved rows is kept (PlanResult::message
  /// says when that is the latter).
  double trusted_range = 15;
  /// Balanced Bellman completion only. Where the completion leaves rows unresolved (the goal's
  /// own rows among them: a goal disk whose rows of ẑ unpack nonpositive; measured, the depth-4
  /// task room469: 3,082 rows floored, RMS v error 10.9 % of the v range → 2e-8 %; the depth-5
  /// fractal task: 2,360 floored, route error 30.1 % → 1.1e-6 %, with the completion's three
  /// sparse LUs 21 s of the plan's 32 s, about the certified full solve's time), every row is
  /// re-solved from the core of the goal's Dirichlet ball (goal_eigenvalue: the goal states and
  /// the ball's rows with Perron value ≥ e^{−1} of its largest) and that result kept if it leaves
  /// fewer rows unresolved (complete_from_goal_ball, goal_ball_solve.hpp). With goal_ball_always
  /// it is tried first, before the usual completion, and kept whenever it leaves no row
  /// unresolved: the plan is then the full-resolution Bellman solution with the goal's λ (its
  /// cost one sparse factorization of ≈ |X| rows: a Cholesky where P is in detailed balance;
  /// depth 5 with it: completion 1.85 s, against 7.5 s for the usual completions), whatever the
  /// level's v̂. A task of constant cost has no goal states and never uses it.
  bool goal_ball_always = false;
  /// What happens to entries of ẑ_l below z_floor (dwplan/planning/desirability_policy.hpp).
  NonpositivePolicy nonpositive_policy = NonpositivePolicy::bellman_completion;
  int threads = 0;  ///< threads for the products (≥ 0; 0 = all cores); results do not depend on it
  /// λ for the completion and PlanResult::lambda from the Dirichlet problems around the goal
  /// (planning/goal_eigenvalue.hpp; seeds: the task's least-cost states, or for a constant cost
  /// the states of least v̂) instead of the
  /// pencil's λ̂ (the level records keep λ̂_j). The completion re-solves far states with a fixed λ,
  /// and an error δ in log λ adds δ per step to v there; the goal λ is accurate to ~1e-9 (the
  /// room-level λ̂ to ~5e-4). Kept λ̂ when the goal problem does not converge (`message` says so).
  bool goal_eigenvalue = true;
  GoalEigenvalueOptions goal_eigenvalue_options;  ///< its ball sizes and tolerance
  /// Balancing (see "Balancing" at the top of this header): every level's pencil is solved as
  /// D⁻¹ M D s = λ D⁻¹ G D s with D = diag(e^{−d}), d = the guess of v at the level's anchors.
  bool balanced = false;
  /// Optional guess v₀ of v per state (|X| finite values; non-empty implies `balanced`): d at the
  /// coarsest level's anchors. Empty = 0 there (the coarsest level's own rounds refine it).
  Eigen::VectorXd initial_value;
  int balance_rounds = 4;           ///< balanced solves per level at most (≥ 1)
  double balance_range = 1.0;       ///< a level's rounds stop once max − min log s ≤ this (> 0)
  double resolve_threshold = 1e-9;  ///< s_k ≥ this · max s is resolved (in (0, 1))
  /// Throws InputError naming the field, its value and the bound (l = the output level).
  void validate(const LocalizedTree& tree, int level) const;
};

/// Where a Galerkin plan spent its time (everything here depends on the task).
struct GalerkinPlanTimes {
  double form_seconds = 0;                  ///< M_l from the operators (the region's rows)
  double recursion_seconds = 0;             ///< M_{j+1} = C_jᵀ M_j C_j, j = l … J−1
  double solve_seconds = 0;                 ///< the pencil solves, all levels
  double unpack_seconds = 0;                ///< ẑ_l = Φ_l w_l
  double completion_seconds = 0;            ///< the nonpositive policy (Bellman completion)
  double goal_eigenvalue_seconds = 0;       ///< GalerkinPlannerOptions::goal_eigenvalue
  std::int64_t goal_eigenvalue_states = 0;  ///< |F| of its last ball (0 = not run)
  std::int64_t region_rows = 0;  ///< |R|: rows of Q that differ from the background weight
};

/// Algorithm 2 on the localized tree (see the top of this header). The result's level records
/// hold the method (see the quick reference), λ̂_j, the pencil residual, the inverse-iteration count
/// (iterations; matvecs = LU solves) and w_j; PlanResult::compress_seconds is forming M_l … M_J,
/// unpack_seconds includes the completion. `ops` must be built from this tree and P; the task has
/// |X| states. InputError for bad options or inputs; numerical failures are reported in the
/// statuses (the result still holds the best available ẑ, made finite).
PlanResult plan_galerkin(const LocalizedTree& tree, const GalerkinOperators& ops,
                         const TransitionMatrix& P, const Task& task,
                         const GalerkinPlannerOptions& options, GalerkinPlanTimes* times = nullptr);

/// The solution of one Galerkin pencil M w = λ G w (the top eigenvalue, largest real part).
struct PencilSolution {
  EigenStatus status = EigenStatus::not_converged;
  std::string message;
  double lambda = 0;    ///< wᵀ M w / wᵀ G w
  Eigen::VectorXd w;    ///< ‖w‖₂ = 1, w·start ≥ 0 (start = all ones when none given)
  double residual = 0;  ///< ‖M w − λ G w‖ / ‖G w‖ (verified)
  std::int64_t iterations = 0, factorizations = 0;
  double seconds = 0;
};

/// Dense pencil solve: Cholesky of G, the eigenvalues of L⁻¹ M L⁻ᵀ (EigenSolver), the one of
/// largest real part μ (complex → numerical_issue), then the vector by inverse iteration on (M, G)
/// at σ next to μ from all ones (accurate even when cond(G) spoils the reduction). Sizes must agree
/// (InputError).
PencilSolution solve_pencil_dense(const Eigen::MatrixXd& M, const Eigen::MatrixXd& G,
                                  double tolerance);

/// The same inverse iteration with a dense LU (Eigen::PartialPivLU), for levels whose M_j is too
/// full for a sparse LU to pay (coarse levels: the functions overlap).
/// `initial_shift` (finite) replaces the first shift (default: just above start's quotient).
PencilSolution solve_pencil_dense_shift_invert(
    const Eigen::MatrixXd& M, const Eigen::MatrixXd& G, const Eigen::VectorXd& start,
    double tolerance, int max_iterations, int max_refactorizations,
    double initial_shift = std::numeric_limits<double>::quiet_NaN());

/// Shift-invert inverse iteration on the sparse pencil from `start` (size n, finite, nonzero;
/// InputError otherwise), UMFPACK LU of M − σ G, σ just above start's Rayleigh quotient.
/// `initial_shift` (finite) replaces the first shift (default: just above start's quotient).
PencilSolution solve_pencil_shift_invert(
    const SparseMatrixD& M, const SparseMatrixD& G, const Eigen::VectorXd& start, double tolerance,
    int max_iterations, int max_refactorizations,
    double initial_shift = std::numeric_limits<double>::quiet_NaN());

}  // namespace dwplan
