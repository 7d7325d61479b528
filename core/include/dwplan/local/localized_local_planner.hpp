#pragma once
// Phase (iv), issue 15: local planning (paper Section IV-C, Algorithm 3, eqs. opt_tran1 and
// opt_tran2) on the localized tree (dwplan/tree/localized_tree.hpp), whose bases are not
// orthonormal, refining a global plan of plan_galerkin (dwplan/planning/galerkin_planner.hpp):
//   P*  = diag(P ẑ)⁻¹ P diag(ẑ)                               (Alg. 3 line 1)
//   p₁  ∝ p(·|x_cur) ẑ                                         (eq. opt_tran1)
//   d   = (1/k_LP) Σ_{k=1}^{k_LP} Pr(x[k] | x_cur, π*)          (eq. opt_tran2, Alg. 3 lines 3–10)
//   s   = d |Ψ_{0:l−1}|, Ψ_j = tree.wavelet_functions(j)        (Alg. 3 line 11)
//   Ψ_LP ⊂ Ψ_{0:l−1} by score (top-K or a threshold)           (Alg. 3 line 12)
//   z ∈ span B,  B = [Φ_l, Ψ_LP]: the top eigenpair of (Bᵀ Q P B, Bᵀ B) from [w_l; 0]
//     (AugmentedSolve::eigenpencil, Alg. 3 line 13 as a pencil), or the known-λ solve below
//     (AugmentedSolve::known_lambda, the default)
//   ẑ   = B w, with the planner's nonpositive policy             (Alg. 3 line 14)
// With V_j = V_{j+1} ⊕ W_j on this tree, [Φ_l, Ψ_{l−1}, …, Ψ_0] spans V_0: adding every wavelet
// gives the full-resolution solution (eigenpencil), adding none gives the global plan.
//
// Known λ (AugmentedSolve::known_lambda; a deviation from Alg. 3 line 13, which finds λ̂ with z).
// Why: the net per-step cost outside the goal is h q + log λ ≈ 1.8e-3 on the fractal chains, so
// an error of 5e-4 in λ̂ tilts v by a third; the augmented pencil's λ̂ is fixed by the goal's 0-cost
// disk, which V_l does not resolve and which the occupancy over k_LP steps from the robot does not
// reach, so it stays the global plan's (depth 2: 0.991393 against the exact 0.991932), and every
// wavelet added near the robot then fits local detail to the wrong slope (B w goes negative).
// What instead, with λ from the goal's Dirichlet problems (planning/goal_eigenvalue.hpp: the
// plan's PlanResult::lambda when plan_galerkin replaced λ̂_l by it, else computed here with
// LocalizedLocalOptions::goal_eigenvalue_options; or LocalizedLocalOptions::lambda):
//   stage 1 (Φ_l): u₀ = φ_g/‖φ_g‖, φ_g the Φ_l function anchored at the least v̂ (the goal's),
//     U₁ an orthonormal basis of span Φ_l ⊖ u₀, and U₁ᵀ (λ I − Q P)(u₀ + U₁ y) = 0: the Galerkin
//     equations of the linear Bellman equation (λ I − Q P) z = 0 on V_l, all but the goal's
//     (which absorbs what V_l cannot represent there), the goal's coefficient as the boundary.
//     At full resolution this is the Dirichlet problem the exact z solves; at λ = λ̂_l it returns
//     the global plan. Solved in Φ_l's coordinates, z₀ = Φ_l w: (λ G_l − M_l) w ∥ G_l e_g and
//     (G_l w)_g = 1, one dense bordered system of n_l + 1 unknowns on the plan's M_l and
//     G_l = Φ_lᵀΦ_l (no |X| × n_l QR); robot-independent: once per planner.
//   stage 2 (Ψ_LP): U₂ a well-conditioned basis of span Ψ_LP on the rows R of the selected
//     supports (Ψ_R L⁻ᵀ, Ψᵀ Ψ = L Lᵀ; a pivoted QR when Ψ is numerically rank deficient) and
//     U₂ᵀ (λ I − Q P)(z₀ + U₂ c) = 0 with stage 1's z₀ fixed: only (Q P)_RR enters.
//   ẑ = z₀ + U₂ c ∈ span [Φ_l, Ψ_LP]; the scores and the selection are Alg. 3's. The
//   completion of nonpositive entries uses the same λ (honest: no second λ̂). Both solves are
//   dense and unbalanced ((n_l + 1)² and |R| × |Ψ_LP|): fine while v̂ spans ≲ 30 (the dense_qr
//   path's limit; the depth-3 plan spans 27.6, its far side floored); no balanced or sparse
//   path yet.
// Tried and measured worse (depth-2 test below): the wavelets
// solved together with Φ_l at known λ (all coefficients but the goal's free) — B w negative on
// 36–756 states from K = 25 on; Φ_l fixed at the global plan's w_l (−29 % / −31 % at best); the
// pencil or the least-squares residual in the balanced variables s = z / ẑ (weights e^{v̂}
// blow up the coarse functions' tails: a spurious λ̂ = 1.016); the basis diag(ẑ) B.
//
// Where it differs from the orthonormal LocalPlanner (dwplan/local/local_planner.hpp), and why:
//  - The Galerkin pencil with G = BᵀB on the right, not the Euclidean projection BᵀQPB alone:
//    Φ_l and the wavelets are neither orthonormal nor orthogonal to each other.
//  - P* and p₁ are built from the plan's v̂ (log domain): P*_nm = P_nm e^{−(v̂_m − c_n)} / Σ_m'
//    P_nm' e^{−(v̂_m' − c_n)} with c_n = min over row n's support, so ẑ below 1e-308 (depth ≥ 4)
//    never divides 0 by 0.
//  - The occupancy is computed at full resolution by k_LP sparse steps p ← p P*, each over the
//    support of p only, entries below LocalizedLocalOptions::occupancy_drop (1e-12) of the mass
//    dropped (occupancy_on_support; the dropped mass in the result). Its cost follows the
//    support, not |X|: depth 3 (12,500 states) 3,611 states at most, 34 ms (every state:
//    0.20 s); depth 4 (62,500) 3,055 states, 34 ms CPU (every state: 1.3 s); ‖d − d_exact‖₁ =
//    1e-8 at both (bench BM_Occupancy). The compressed route of Alg. 3 lines 3–10 would need
//    G_l⁻¹ on every step (Φ_l is not orthonormal) and lose the density's positivity, which is
//    what the scores are made of.
//  - The pencil is balanced (LocalizedLocalOptions::balanced): with d_k = v̂ at the anchor of
//    function k and D = diag(e^{−d}), the pencil (D⁻¹ M D) s = λ (D⁻¹ G D) s, w = D s, has the same
//    eigenvalues and a solution of small range, and ẑ is unpacked in the log domain
//    (v̂_n = −log Σ_k B_nk s_k e^{−d_k}, a signed log-sum-exp). This is the iterative
//    (shift-invert) path. The dense path ("dense_qr") orthonormalizes B by a pivoted QR instead
//    (B is numerically rank deficient) and forms ẑ = U y unbalanced (fine while v̂ spans ≲ 30).
//  - M = Bᵀ Q P B is formed blockwise with sparse products: the Φ_l block is the global plan's
//    M_l = GalerkinOperators::galerkin_matrix (the task's region rows only), Ψᵀ Q K_l uses K_l =
//    P Φ_l by rows, and the rest touches only the selected wavelets' supports.
//
// Typical use:
//   const GalerkinOperators ops = GalerkinOperators::build(tree, P, l);      // once per tree
//   const PlanResult global = plan_galerkin(tree, ops, P, task, {});         // level l
//   LocalizedLocalPlanner local(tree, ops, P, task, global, {});  // P*, M_l, Ψ_{0:l−1}: once
//   LocalizedLocalResult r = local.plan(p_passive);   // per re-plan; r.v is the local v̂
//
// Measured (tests/localized_local_planner_test.cpp, DepthTwoFractalTarget: depth-2 fractal,
// 2,500 states, room level l = 8, 25 bases, robot at the start room centre; errors = mean
// |v − v̂| after the weighted-median offset, weights = the occupancy over 4 · 2^l steps / the rooms
// on the way; the Bellman region (bellman_region_refiner.hpp) on the same plan; time = setup +
// one re-plan, 2 threads, Release, beside other jobs):
//   method                         added  occupancy-weighted on the way        time
//   eigenpencil, 4·2^l, K 10 % (old) 250 fn 0.250→0.629 +151 % 0.382→0.602 +58 % 0.23 s
//   eigenpencil, 16·2^l, K 1 %     25 fn  0.250→0.150 −40 %  0.382→0.125 −67 % 0.17 s
//   known_lambda (defaults)        25 fn  0.250→0.089 −65 %  0.382→0.140 −63 % 0.12 s
//   known_lambda, K 10 %           250 fn 0.250→0.436 +74 %  0.382→0.236 −38 % 0.16 s
//   Bellman region 6 %, plan λ     150 st 0.250→0.182 −27 %  0.382→0.389 +2 %  1 ms
//   Bellman region 10 %, plan λ    250 st 0.250→0.159 −37 %  0.382→0.367 −4 %  1 ms
//   Bellman region 6 %, goal λ     150 st 0.250→0.110 −56 %  0.382→0.366 −4 %  1 ms
//   Bellman region 10 %, goal λ    250 st 0.250→0.087 −65 %  0.382→0.325 −15 % 1 ms
// (fn = wavelets added to the 25 Φ_l functions, st = states re-solved; plan λ = λ̂_l here:
// the plan's own goal problem, also with the estimated-gap stop, reaches its max_share 0.25 at
// depth 2 before the gap estimate is below 1e-9, so the plan keeps λ̂_l; the known_lambda setup
// solves it with max_share 1: λ = 0.991931763, exact 0.991931763, in 0.09 s of the 0.12 s.
// Same table with the occupancy on its support, the bordered stage 1 and the Cholesky basis of
// stage 2 as with every-state steps and QR bases, to the digits shown.)
// known_lambda in K (k_LP = 4 · 2^l), occupancy / route:
//   K = 1: −37 / −60 %, 10: −57 / −63, 15: −61 / −63, 25: −65 / −63, 35: −65 / −63,
//   50: −56 / −64, 75: −40 / −62, 100: −46 / −64, 150: −13 / −60, 250: +74 / −38;
// k_LP = 8 · 2^l: K = 10 … 50 between −52 and −69 % / −61 … −66 %; 16 · 2^l: erratic (the
// occupancy then sits at the goal). Many wavelets still go wrong: the Euclidean Galerkin weights
// the residual by z itself, and near the robot z is e^{−v} small, so its absolute error there
// exceeds z (the relative best approximation in span B would give −89 % / −76 % at K = 10 %).
// Cost (bench/localized_local_benchmark.cpp, one run each, 2 threads, beside other jobs):
//   depth 3 (12,500 states, 125 bases, K 125): setup 10 ms (M_l and G_l 7 ms, P* 4 ms, stage 1
//     0.4 ms; λ from the plan) + re-plan 82–90 ms (occupancy 37–40 ms on ≤ 3,611 states, scores
//     6 ms, stage 2 20 ms, completion 19–23 ms) = 92–100 ms against the room-level global plan
//     107–116 ms in the same runs: 0.85–0.88×. Before (every-state occupancy, the |X| × n_l QR
//     of stage 1, the copied dictionary, a QR basis in stage 2): setup 0.17 s + re-plan 0.25 s
//     = 0.43 s against 0.10 s.
//   depth 4 (62,500 states, 628 bases): defaults (K = 1 % = 625) 1.01 s = setup 0.06 s +
//     re-plan 0.94 s (stage 2 0.65 s: the dense |R| × 625 basis and products; completion
//     0.23 s: 1,934 nonpositive entries and the floored far side, v̂ spanning more than the
//     unbalanced path holds) against the global plan 0.41 s: 2.4×; with top_k = 125 0.36 s
//     (stage 2 0.02 s, completion 0.23 s) against 0.41 s. The occupancy (33 ms, 3,055 states)
//     no longer grows with |X|; the completion and a dense stage 2 at K ∝ |X| do.
//   The eigenpencil at k_LP 16 · 2^l (depth 3): 0.96 s (occupancy 0.36 s on ≤ 7,812 states,
//     the pencil 0.54 s; was 1.7 s).
//
// Every parallel loop writes disjoint outputs in a fixed order: 1 and 2 threads give the same bits.
#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/local/augmented_wavelets.hpp"
#include "dwplan/local/local_plan_options.hpp"
#include "dwplan/planning/desirability_policy.hpp"
#include "dwplan/planning/galerkin_planner.hpp"
#include "dwplan/planning/goal_eigenvalue.hpp"
#include "dwplan/planning/multiscale_planner.hpp"
#include "dwplan/planning/task.hpp"
#include "dwplan/tree/localized_tree.hpp"

namespace dwplan {

/// How Alg. 3 line 13 finds w on span B, B = [Φ_l, Ψ_LP] (see "Known λ" in the header).
enum class AugmentedSolve {
  /// The paper's eigenproblem: the top pair of (BᵀQPB, BᵀB), λ̂ from the pencil itself.
  eigenpencil,
  /// The linear Bellman equation (λ I − Q P) z = 0 at a known λ (the goal's), z ∈ span B: stage
  /// 1 on Φ_l with the goal's equation dropped (once per planner), stage 2 on Ψ_LP with stage
  /// 1's z₀ fixed (per re-plan). Two dense linear solves; see "Known λ" at the top.
  known_lambda
};
const char* to_string(AugmentedSolve solve);  ///< "eigenpencil" or "known_lambda"

struct LocalizedLocalOptions {
  /// Alg. 3 line 13 (see AugmentedSolve). known_lambda is the measured best (header table).
  AugmentedSolve solve = AugmentedSolve::known_lambda;
  /// λ for known_lambda (and its Bellman completion), in (0, 1]; 0 = PlanResult::lambda when
  /// plan_galerkin replaced λ̂_l by the goal's λ (it differs from plan.levels[0].lambda), else
  /// goal_region_eigenvalue computed in the constructor (seeds: least_value_states(plan.v)).
  double lambda = 0;
  /// known_lambda, when neither `lambda` nor the plan gives λ: goal_region_eigenvalue's balls.
  /// max_share 1 (not the planner's 0.25): at depth 2 the balls need more than a quarter of
  /// |X| to settle to 1e-9.
  GoalEigenvalueOptions goal_eigenvalue_options = [] {
    GoalEigenvalueOptions g;
    g.max_share = 1.0;
    return g;
  }();
  /// k_LP in fine steps (≥ 1). 0 = the default 4 · 2^l (level l's functions diffuse over 2^l
  /// steps; four of them are about the time the robot needs to leave its room).
  int k_lp = 0;
  WaveletSelection selection = WaveletSelection::top_k;  ///< Alg. 3 line 12
  /// K for top_k (≥ 0). 0 = ⌊max_share · |X|⌋. Capped at the candidates and at max_share · |X|.
  std::int64_t top_k = 0;
  double score_threshold = 0.05;  ///< threshold: s ≥ this · max s (and s > 0), in (0, 1]
  /// At most ⌊max_share · |X|⌋ wavelets are added, whatever the selection, in (0, 1]. Default
  /// 1 %: the measured best of known_lambda (the header's table; the issue allows up to 10 %).
  double max_share = 0.01;
  bool balanced = true;          ///< the balanced pencil and log-domain unpacking (see the header)
  double tolerance = 1e-10;      ///< pencil residual ‖M w − λ G w‖ / ‖G w‖, > 0
  int max_iterations = 300;      ///< inverse-iteration steps (≥ 1)
  int max_refactorizations = 6;  ///< LU refactorizations with a closer shift (≥ 0)
  /// Pencils with |X_l| + |Ψ_LP| ≤ this are solved densely (dense_qr, O(|X| dim²)); larger ones by
  /// shift-invert from [w_l; 0] on the (balanced) pencil. In [0, 3000].
  std::int64_t dense_max_size = 800;
  /// Dense problems ("dense_qr"): B = [Φ_l, Ψ_LP] is orthonormalized by a column-pivoted QR
  /// (it is numerically rank deficient: see solve_reduced_dense in core/local/
  /// localized_local_planner.cpp); pivots R_kk ≤ rank_tolerance · R_00 are dropped. In [0, 1e-3].
  double rank_tolerance = 1e-13;
  double z_floor = 1e-12;  ///< floor of ẑ relative to max ẑ, in (0, 1)
  /// The occupancy is propagated on its support (occupancy_on_support): entries of p_k at or
  /// below this · Σ p_k are dropped, the dropped mass reported in the result. In [0, 1e-6];
  /// 0 = exact (only zeros dropped).
  double occupancy_drop = 1e-12;
  NonpositivePolicy nonpositive_policy = NonpositivePolicy::bellman_completion;
  int threads = 0;  ///< ≥ 0; 0 = all cores; results do not depend on it
  /// Throws InputError naming the field, its value and the bound.
  void validate() const;
};

/// The wavelets of levels 0 … l−1 of a localized tree side by side (Ψ_j = Φ_j[:, wavelet_indices
/// (j)], unpacked, unit-norm columns; levels with C_j = I contribute none).
struct LocalizedWaveletDictionary {
  int level = 0;  ///< l
  /// |X| × Σ_j dim W_j, column-major; |X| × 0 when built without functions (the planner's: it
  /// reads the columns from the tree's Φ_j).
  SparseMatrixD psi;
  std::vector<WaveletId> ids;              ///< per column: level j, column of Φ_j
  std::vector<std::int64_t> anchors;       ///< per column: the state the function is anchored at
  std::vector<std::int64_t> level_offset;  ///< first column of level j (size l + 1)
  std::int64_t size() const { return static_cast<std::int64_t>(ids.size()); }  ///< columns
};
/// 0 ≤ level ≤ tree.levels() (InputError otherwise). functions = false: ids, anchors and offsets
/// only (depth 3: copying the 3.5 M entries of Ψ_{0:7} is 13 ms of the planner's setup).
LocalizedWaveletDictionary localized_wavelet_dictionary(const LocalizedTree& tree, int level,
                                                        bool functions = true);

/// P* in the log domain from v̂ (|X| finite values; P square, row-stochastic; InputError
/// otherwise): returns (P*)ᵀ row-major, so the forward step p ← p P* is a row-parallel product.
TransitionMatrix optimal_transition_transposed(const TransitionMatrix& P,
                                               const Eigen::VectorXd& v_hat);
/// p₁ ∝ p(·|x_cur) e^{−v̂} (eq. opt_tran1), summing to 1. p_passive: ≥ 0, finite, positive sum.
Eigen::VectorXd optimal_first_step_from_values(const Eigen::SparseVector<double>& p_passive,
                                               const Eigen::VectorXd& v_hat);
/// d = (1/k_LP) Σ_{k=1}^{k_LP} p_k, p_{k+1} = p_k P* (eq. opt_tran2): k_LP − 1 sparse steps over
/// every state (cost k_LP · nnz P*). The exact reference of occupancy_on_support.
Eigen::VectorXd occupancy_from_transposed(const TransitionMatrix& P_star_t,
                                          const Eigen::VectorXd& p1, int k_lp, int threads = 0);

/// The occupancy d of eq. opt_tran2 propagated on its support only (what the planner uses).
struct SparseOccupancy {
  Eigen::VectorXd d;        ///< (1/k_LP) Σ_k p_k, ≥ 0, Σ d = 1 − (what was dropped, averaged)
  double dropped_mass = 0;  ///< Σ over steps of the dropped entries: ‖d − d_exact‖₁ ≤ this
  std::int64_t max_support = 0;  ///< the largest number of states carrying mass in one step
};
/// d as occupancy_from_transposed, on the support only: p_{k+1}[t] = Σ_m (P*)ᵀ_tm p_k[m] is
/// gathered for the states t reachable from where p_k > 0 (successors from P: P*'s pattern is
/// P's, P*_nm = 0 only where P_nm = 0 or e^{−v̂} underflows), and entries of p_{k+1} at or below
/// drop_tolerance · Σ p_{k+1} are dropped (in [0, 1); 0 drops only exact zeros: d to round-off).
/// Cost Σ_k (nnz of the gathered rows); the rows gathered only grow. Serial, deterministic.
SparseOccupancy occupancy_on_support(const TransitionMatrix& P_star_t, const TransitionMatrix& P,
                                     const Eigen::VectorXd& p1, int k_lp, double drop_tolerance);

/// One augmented pencil (Alg. 3 line 13) and its solution.
struct LocalizedLocalResult {
  int level = 0, k_lp = 0;
  Eigen::VectorXd first_step, occupancy;  ///< p₁ and d (full resolution, ≥ 0, Σ ≈ 1)
  double occupancy_dropped = 0;           ///< SparseOccupancy::dropped_mass
  std::int64_t occupancy_support = 0;     ///< SparseOccupancy::max_support
  Eigen::VectorXd scores;                 ///< s over the dictionary
  std::vector<std::int64_t> selected;     ///< dictionary columns of Ψ_LP, best first
  std::vector<WaveletId> selected_ids;
  std::int64_t candidate_wavelets = 0;  ///< dictionary size
  EigenStatus status = EigenStatus::not_converged;
  std::string message;
  std::string method;         ///< "dense_qr" or "shift_invert"
  double lambda = 0;          ///< λ̂ of the augmented pencil
  double residual = 0;        ///< of the (balanced) pencil, ‖M' s − λ G' s‖ / ‖G' s‖
  std::int64_t dim = 0;       ///< |X_l| + |Ψ_LP|
  std::int64_t wavelets = 0;  ///< |Ψ_LP|
  std::int64_t nnz = 0;       ///< nnz M
  std::int64_t rank = 0;      ///< dense_qr: numerical rank of B (rank_tolerance); else dim
  std::int64_t iterations = 0;
  Eigen::VectorXd z, v;  ///< ẑ = B w after the nonpositive policy (max 1), v̂ = −log ẑ
  std::int64_t nonpositive = 0, floored = 0, completed = 0;
  double occupancy_seconds = 0, score_seconds = 0, form_seconds = 0, solve_seconds = 0,
         unpack_seconds = 0, seconds = 0;
};

/// The augmented pencil for a chosen Ψ_LP, unbalanced: M = Bᵀ Q P B, G = Bᵀ B, B = [Φ_l, Ψ_LP].
struct AugmentedPencil {
  SparseMatrixD M, G, B;
  Eigen::VectorXd d;  ///< balancing exponents per column (v̂ at its anchor − min; 0 if unbalanced)
};

class LocalizedLocalPlanner {
 public:
  /// ops: built from this tree and P at the plan's level; plan: plan_galerkin's result on them
  /// (finite v). Keeps references to tree, ops, P and task (they must outlive the planner).
  /// InputError for bad options, mismatched sizes or levels.
  LocalizedLocalPlanner(const LocalizedTree& tree, const GalerkinOperators& ops,
                        const TransitionMatrix& P, const Task& task, const PlanResult& plan,
                        const LocalizedLocalOptions& options);

  /// Algorithm 3 from the passive row p(·|x_cur) (≥ 0, finite, positive sum, size |X|).
  LocalizedLocalResult plan(const Eigen::SparseVector<double>& p_passive) const;
  /// Alg. 3 lines 13–14 only, for a given Ψ_LP (dictionary columns, distinct, in range).
  LocalizedLocalResult solve(const std::vector<std::int64_t>& selected) const;
  /// The pencil `solve` works on (for tests and diagnostics).
  AugmentedPencil pencil(const std::vector<std::int64_t>& selected) const;

  int level() const { return level_; }
  int k_lp() const { return k_lp_; }
  const LocalizedWaveletDictionary& dictionary() const { return dictionary_; }
  const TransitionMatrix& optimal_transposed() const { return P_star_t_; }
  double setup_seconds() const { return setup_seconds_; }
  /// λ of known_lambda and where it came from: "option", "plan" (PlanResult::lambda, the
  /// plan's goal eigenvalue), "goal" (computed here), or "pencil" (eigenpencil: unused).
  double known_lambda() const { return lambda_known_; }
  const std::string& lambda_source() const { return lambda_source_; }
  double goal_eigenvalue_seconds() const { return goal_eigenvalue_seconds_; }  ///< in setup

 private:
  const LocalizedTree& tree_;
  const GalerkinOperators& ops_;
  const TransitionMatrix& P_;
  const Task& task_;
  LocalizedLocalOptions options_;
  int level_ = 0, k_lp_ = 1;
  Eigen::VectorXd weights_, v_global_, w_l_;
  double lambda_global_ = 0;
  TransitionMatrix P_star_t_;
  LocalizedWaveletDictionary dictionary_;
  // M_l, Φ_lᵀΦ_l; Φ_lᵀ, K_lᵀ (= rows of P Φ_l) for the eigenpencil only (else empty: pencil()
  // forms them when called).
  SparseMatrixD M_l_, G_l_, phi_t_, k_t_;
  double setup_seconds_ = 0;
  double lambda_known_ = 0;  // λ of AugmentedSolve::known_lambda
  std::string lambda_source_ = "pencil";
  double goal_eigenvalue_seconds_ = 0;
  Eigen::Index goal_function_ = 0;  // the Φ_l column anchored at the least v̂
  Eigen::VectorXd z_coarse_;        // known_lambda's stage 1 (|X|, unbalanced)
  double coarse_residual_ = 0;
  std::int64_t coarse_rank_ = 0;
  void solve_known_lambda_coarse(const Eigen::MatrixXd& G_l);  // G_l = Φ_lᵀΦ_l, dense
  void check_selection(const std::vector<std::int64_t>& selected) const;
  SparseMatrixD wavelet_columns(const std::vector<std::int64_t>& selected) const;  // Ψ_LP
  LocalizedLocalResult solve_known(const std::vector<std::int64_t>& selected,
                                   std::chrono::steady_clock::time_point t0,
                                   LocalizedLocalResult& r) const;
};

}  // namespace dwplan
