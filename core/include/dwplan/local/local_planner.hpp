#pragma once
// Phase (iv): local (supplementary, detailed) planning around the robot (paper Section IV-C,
// Algorithm 3, eqs. opt_tran1 and opt_tran2).
//
// The global plan at level l (Algorithm 2, multiscale_planner.hpp) approximates z on the
// scaling functions Φ_l only. Local planning adds the wavelets Ψ_{0:l−1} that overlap the region
// the robot is likely to visit in the next k_LP steps (V_0 = V_l ⊕ W_{l−1} ⊕ … ⊕ W_0), and
// re-solves the eigenproblem on the augmented basis:
//   P*  = diag(P ẑ)⁻¹ P diag(ẑ)                              (Alg. 3 line 1)
//   p₁  = Pr(x[1] | x_cur, π*) ∝ p(·|x_cur) ẑ                 (eq. opt_tran1)
//   d   = (1/k_LP) Σ_{k=1}^{k_LP} Pr(x[k] | x_cur, π*)         (occupancy, eq. opt_tran2)
//         computed in the compressed domain (Alg. 3 lines 3–10):
//         p̄ = p₁ Φ_l, P̄* = Φ_lᵀ (P*)^{2^l} Φ_l, k_LP / 2^l compressed steps, d = d̄ Φ_lᵀ
//   s   = d |Ψ_{0:l−1}|                                       (Alg. 3 line 11)
//   Ψ_LP ⊂ Ψ_{0:l−1} by score (top-K or a threshold)          (Alg. 3 line 12)
//   w   = top eigenvector of Bᵀ Q P B, B = [Φ_l Ψ_LP], from [w_l; 0]  (Alg. 3 line 13)
//   ẑ   = B w, with the planner's floor policy (floor_desirability)   (Alg. 3 line 14)
//
// Typical use (re-planning every k_LP steps with the same global ẑ):
//   const PlanResult global = plan_multiscale(tree, P, task, planner_options);   // level l
//   LocalPlanner local(tree, P, task, global, LocalPlanOptions{});   // P*, P̄*, Ψ_{0:l−1}: once
//   LocalPlanResult r = local.plan(p_passive);   // each re-plan: occupancy, scores, eigenproblem
// where p_passive = p(·|x_cur) is the passive transition row from the robot's continuous state
// (eq. approx_Gaussian; a row of P when x_cur is a sample).
//
// Known limitation (measured, bench/local_planning_benchmark): line 13 is a Euclidean Galerkin
// projection of the non-symmetric Q P. On the paper's fractal task (level 8, v range 11, z down
// to 1.6e-5 away from the goal, spectral gap λ₁ − λ₂ = 0.0019) adding the best-scored 2.5–10 %
// of the wavelets leaves λ̂ unchanged (4.8e-4 relative error) but makes 360–580 entries of ẑ
// nonpositive (floored), so the d-weighted mean |v − v̂| grows from 0.69 to 6.7–7.7. Adding
// wavelets is not monotone even on mild tasks (tests/local_planner_test.cpp); only with all of
// them (V_0) is the solution exact. Callers should compare `solution.nonpositive` with the
// global plan's before trusting the local ẑ.
//
// Stationary refinement (beyond the paper, LocalPlanOptions::stationary_share; measured on the
// fractal, 2,500 states, l = 8): the level-l plan's error is mostly a compressed value scale
// (v̂_l ≈ 0.89 v + c: λ̂_l is 4.8e-4 too low, so the per-step cost −log λ̂ / h is 6 % too high
// and the urgency q − c̄ 25 % too low), caused by the goal, a 0-cost disk V_l cannot resolve.
// Refining ẑ at full resolution where the optimal chain settles — the states of largest
// stationary mass of P̄* (the goal room: 100 states, 4 % of |X|, 94 % of the mass) — in one
// augmented eigenproblem on [Φ_l, e_R] (solve_region_galerkin) gives λ to 1e-9 and cuts the RMS
// v error 0.40 → 0.18 everywhere (rooms on the way 0.34 → 0.12). The robot's region (below) is
// then re-solved with these boundary values; without the refinement it inherits the scale error
// and the closed loop does not improve on the global plan (closed-loop cost vs full resolution,
// 100 runs of `dwplan fractal`: 1.25 without, 1.095 with it; std of a run's cost ≈ 30 %).
//
// Nothing of size |X| × |X| is formed densely, and (P*)^{2^l} is never formed: P̄* is obtained
// by applying P* 2^l times to the (sparse) columns of Φ_l. Every parallel loop writes disjoint
// outputs with a fixed operation order, so results are bit-identical for any thread count.
#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <cstdint>
#include <string>
#include <vector>

#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/planning/multiscale_planner.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "dwplan/planning/task.hpp"
#include "dwplan/tree/diffusion_wavelet_tree.hpp"

namespace dwplan {

/// How Ψ_LP is chosen from the scored wavelets (Alg. 3 line 12).
enum class WaveletSelection {
  top_k,     ///< the top_k highest scores (ties: lower level, then lower column first)
  threshold  ///< every wavelet with s ≥ score_threshold · max s (and s > 0)
};
const char* to_string(WaveletSelection selection);  ///< "top_k" or "threshold"
/// Parses "top_k" / "threshold"; InputError listing both otherwise.
WaveletSelection parse_wavelet_selection(const std::string& name);

/// How the detailed local plan is computed once the occupancy d^{π*} is known.
enum class LocalMethod {
  /// The paper's Algorithm 3, lines 11–14: wavelets scored by d, the augmented eigenproblem on
  /// [Φ_l, Ψ_LP]. See the known limitation above.
  augmented_wavelets,
  /// Beyond the paper: the states carrying region_mass of the occupancy (at most
  /// max_region_share · |X| of them) are re-solved at full resolution from the linear Bellman
  /// equation with the global ẑ_l (or the stationary refinement's ẑ, λ̂) as boundary values
  /// everywhere else
  /// (complete_desirability_on in dwplan/planning/desirability_policy.hpp; one sparse LU of the
  /// region's
  /// size, an M-matrix, so ẑ stays positive). Same occupancy, no wavelets.
  bellman_region,
};
const char* to_string(LocalMethod method);  ///< "augmented_wavelets" or "bellman_region"
/// Parses the names above; InputError listing them otherwise.
LocalMethod parse_local_method(const std::string& name);

struct LocalPlanOptions {
  LocalMethod method = LocalMethod::augmented_wavelets;
  /// bellman_region: share of the occupancy mass Σ max(d, 0) the region covers, in (0, 1].
  double region_mass = 0.9;
  /// bellman_region: the region holds at most this share of the states, in (0, 1].
  double max_region_share = 0.1;
  /// Stationary refinement (see the top of this header), in [0, 1): 0 = off (the paper's
  /// Algorithm 3 as specified). Otherwise the LocalPlanner first re-solves the global plan with
  /// the ⌊stationary_share · |X|⌋ states of largest stationary mass of P̄* (μ = Φ_l μ̄, μ̄ P̄* = μ̄,
  /// entries ≤ 0 never taken) at full resolution (solve_region_galerkin) and uses the refined
  /// ẑ, λ̂ for everything after: P*, the occupancy, and bellman_region's boundary values and λ̂
  /// (augmented_wavelets still warm-starts from w_l). The added states count towards the local
  /// plan's budget: keep stationary_share + max_region_share ≤ 0.1 for "≤ 10 % of |X|".
  /// If the refinement does not converge, the given plan is kept (LocalPlanner::refinement()
  /// has the status and message).
  double stationary_share = 0;
  /// k_LP, the occupancy horizon in fine steps: a positive multiple of 2^l (l = the plan's
  /// level). 0 = the default 4 · 2^l (4 compressed steps; at the paper's l = 8, h = 0.01 that is
  /// 1024 steps = 10.24 s, about the time the controlled robot needs to leave its room).
  int k_lp = 0;
  WaveletSelection selection = WaveletSelection::top_k;
  /// K for top_k (≥ 1; capped at |X| − |X_l|, the number of wavelets). 0 = the default
  /// ⌈5 % · (|X| − |X_l|)⌉ (120 wavelets of 2,400 on the fractal at l = 8).
  std::int64_t top_k = 0;
  /// For threshold: keep s ≥ score_threshold · max s; in (0, 1].
  double score_threshold = 0.05;
  /// For threshold: at most this many wavelets (≥ 1); 0 = no cap.
  std::int64_t max_wavelets = 0;
  double tolerance = 1e-8;  ///< residual ‖M w − λ̂ w‖/‖w‖ of the augmented eigenproblem, > 0
  int max_iterations = 100000;  ///< power steps, ≥ 1
  /// Augmented problems with |X_l| + |Ψ_LP| ≤ this are solved densely (Eigen::EigenSolver,
  /// like the planner); larger ones by power iteration from [w_l; 0]. In [0, 3000].
  std::int64_t dense_max_size = 400;
  /// Also run the power iteration from the cold start 1 (reported, not used), and, when the
  /// problem is solved densely, also run the warm and cold power iterations for the report.
  bool cold_start_reference = false;
  double z_floor = 1e-12;  ///< floor of ẑ relative to max ẑ, in (0, 1)
  /// Entries of ẑ below z_floor (dwplan/planning/desirability_policy.hpp): by default re-solved
  /// from the Bellman equation with the others fixed, as the global planner does.
  NonpositivePolicy nonpositive_policy = NonpositivePolicy::bellman_completion;
  int threads = 0;  ///< 0 = all cores; results do not depend on it
  /// Throws InputError naming the field, its value and the bound.
  void validate() const;
  /// k_LP for level l (the default 4 · 2^l when k_lp = 0); InputError unless a positive multiple
  /// of 2^l (the message names k_lp and 2^l).
  int resolved_k_lp(int level) const;
  /// K for `wavelets` candidates (the default when top_k = 0), in [1, wavelets].
  std::int64_t resolved_top_k(std::int64_t wavelets) const;
};

/// The optimal transition matrix under a desirability ẑ (Alg. 3 line 1; eq. opt_pi):
///   P*_nm = P_nm ẑ_m / Σ_m' P_nm' ẑ_m'.
/// Row-stochastic (rows sum to 1 within 1e-12), with exactly P's sparsity pattern (no entry is
/// dropped, even one that underflows). Built once per ẑ.
struct OptimalTransition {
  TransitionMatrix P_star;     ///< P*, |X| × |X|, row-major
  TransitionMatrix P_star_t;   ///< (P*)ᵀ, row-major: the forward step p ← p P* is P_star_t · p
  Eigen::VectorXd expected_z;  ///< P ẑ (the normalizers, all > 0)
};

/// P* from P (square, row-stochastic) and ẑ (size |X|, finite, > 0: e.g. PlanResult::z, already
/// floored). InputError otherwise.
OptimalTransition optimal_transition(const TransitionMatrix& P, const Eigen::VectorXd& z);

/// Pr(x[1] = x | x_cur, π*) = p(x|x_cur) ẑ(x) / Σ_x' p(x'|x_cur) ẑ(x')   (eq. opt_tran1).
/// p_passive: the passive row p(·|x_cur) over the |X| samples (finite, ≥ 0, positive sum; it
/// need not be normalized). z: finite, > 0, same size. Returns a dense distribution summing to 1.
Eigen::VectorXd optimal_first_step(const Eigen::SparseVector<double>& p_passive,
                                   const Eigen::VectorXd& z);

/// Reference occupancy at full resolution (eq. opt_tran2):
///   d = (1/k_LP) Σ_{k=1}^{k_LP} p_k,  p_{k+1} = p_k P*,  p_1 = `p1`,
/// by k_LP − 1 sparse mat-vecs. p1: size |X|, finite. k_lp ≥ 1. When p1 is a distribution, d is
/// one (≥ 0, Σ d = 1 within 1e-12).
Eigen::VectorXd occupancy_full(const OptimalTransition& opt, const Eigen::VectorXd& p1, int k_lp,
                               int threads = 0);

/// P̄* = Φ_lᵀ (P*)^{2^l} Φ_l (Alg. 3 line 4), the optimal chain on the abstract states of level l
/// with time step 2^l. Built once per (ẑ, l) and reused by every re-plan with that ẑ.
struct CompressedOptimalChain {
  int level = 0;  ///< l
  int steps = 1;  ///< 2^l, fine steps per compressed step
  /// P̄*, |X_l| × |X_l|, row-major (nearly full when l ≥ 1: |X_l| is small by design; exactly
  /// P* at l = 0). Rows sum to ≈ 1 only as far as V_l carries the mass.
  TransitionMatrix P_bar;
  TransitionMatrix P_bar_t;         ///< (P̄*)ᵀ, row-major: the compressed step p̄ ← p̄ P̄*
  std::int64_t propagated_nnz = 0;  ///< nnz of (P*)^{2^l} Φ_l (|X| × |X_l|, never stored)
  double seconds = 0;
};

/// Builds P̄* by applying P* 2^l times to each column of Φ_l (sparse, 8 columns per task, over
/// the columns; never (P*)^{2^l} nor anything |X| × |X|), then P̄* = Φ_lᵀ [(P*)^{2^l} Φ_l].
/// At l = 0, P̄* = P* (Φ_0 = I). 0 ≤ l ≤ tree.levels(); the tree must have |X| states.
/// Cost: 2^l · Σ_c Σ_{m ∈ supp(col c)} nnz(P*_{:,m}) flops; memory nnz((P*)^{2^l} Φ_l).
/// l ≤ 20 (2^l steps). InputError otherwise.
CompressedOptimalChain compress_optimal_chain(const DiffusionWaveletTree& tree,
                                              const OptimalTransition& opt, int level,
                                              int threads = 0);

/// Occupancy in the compressed domain (Alg. 3 lines 3–10):
///   p̄ = p1 Φ_l;  d̄ = (1/K) Σ_{t=1}^{K} p̄ (P̄*)^{t−1},  K = k_LP / 2^l;  d = d̄ Φ_lᵀ.
/// It averages the compressed steps k = 1, 1 + 2^l, …, 1 + (K−1) 2^l, each projected on V_l,
/// so d can have small negative entries and Σ d = Σ (p1 Φ_l ...)Φ_lᵀ only approximates 1.
/// At l = 0 it equals occupancy_full bit for bit. k_lp must be a positive multiple of 2^l
/// (InputError naming k_lp and 2^l).
Eigen::VectorXd occupancy_compressed(const DiffusionWaveletTree& tree,
                                     const CompressedOptimalChain& chain, const Eigen::VectorXd& p1,
                                     int k_lp, int threads = 0);
/// Same, building the compressed chain first (use the overload above to reuse it).
Eigen::VectorXd occupancy_compressed(const DiffusionWaveletTree& tree, const OptimalTransition& opt,
                                     const Eigen::VectorXd& p1, int level, int k_lp,
                                     int threads = 0);

/// Which wavelet a dictionary column is: column `column` of Ψ_level (0 ≤ level < l).
struct WaveletId {
  int level = 0;
  std::int64_t column = 0;
};

/// All wavelets of levels 0 … l−1, unpacked (Ψ_j = Φ_j [Ψ_j]_{Φ_j}) side by side:
/// |X| × (|X| − |X_l|) sparse, orthonormal columns (⟂ Φ_l). Built once per (tree, l).
struct WaveletDictionary {
  int level = 0;                           ///< l
  SparseMatrixD psi;                       ///< [Ψ_0 … Ψ_{l−1}], column-major
  std::vector<WaveletId> ids;              ///< per column
  std::vector<std::int64_t> level_offset;  ///< first column of level j (size l + 1)
};
/// Requires 0 ≤ l ≤ tree.levels() and a tree built with compute_wavelets (InputError
/// otherwise, unless l = 0, where the dictionary is empty).
WaveletDictionary wavelet_dictionary(const DiffusionWaveletTree& tree, int level);

/// s = d |Ψ_{0:l−1}| (Alg. 3 line 11): s_c = Σ_x d(x) |ψ_c(x)|, one dot product per column
/// (parallel over columns, deterministic). d: size |X|, finite.
Eigen::VectorXd wavelet_scores(const WaveletDictionary& dictionary, const Eigen::VectorXd& d,
                               int threads = 0);

/// Dictionary columns of Ψ_LP, in descending score order (ties: lower column index first).
/// top_k: the K highest (LocalPlanOptions::resolved_top_k); threshold: s ≥ score_threshold ·
/// max s and s > 0 (at most max_wavelets when set). Empty when there are no wavelets.
std::vector<std::int64_t> select_wavelets(const Eigen::VectorXd& scores,
                                          const LocalPlanOptions& options);

/// The augmented eigenproblem (Alg. 3 lines 13–14).
struct AugmentedSolution {
  EigenStatus status = EigenStatus::not_converged;
  std::string message;
  std::string method;         ///< "dense" or "power"
  double lambda = 0;          ///< λ̂ of Bᵀ Q P B
  double residual = 0;        ///< ‖M w − λ̂ w‖/‖w‖
  std::int64_t dim = 0;       ///< |X_l| + |Ψ_LP|
  std::int64_t wavelets = 0;  ///< |Ψ_LP|
  std::int64_t nnz = 0;       ///< nnz M
  /// Power steps from [w_l; 0] and from 1 (−1 when not run: dense without cold_start_reference;
  /// cold without cold_start_reference).
  std::int64_t warm_iterations = -1, cold_iterations = -1;
  Eigen::VectorXd w;  ///< coordinates in B, oriented so that w · [w_l; 0] ≥ 0
  Eigen::VectorXd z;  ///< ẑ = B w after the floor policy (max 1)
  Eigen::VectorXd v;  ///< −log ẑ
  std::int64_t nonpositive = 0, floored = 0, completed = 0;
  double form_seconds = 0, solve_seconds = 0;
};

/// Forms B = [Φ_l, Ψ_LP] (Ψ_LP = dictionary columns `selected`, distinct, in range), M = Bᵀ Q P B
/// by sparse products, and solves λ̂ w = M w (dense when dim ≤ dense_max_size, else power
/// iteration warm-started from [w_l; 0]). w_l: size |X_l| (PlanResult::at(l).w). With every
/// wavelet selected, B spans V_0 and ẑ is the full-resolution Perron vector (up to the solver
/// tolerance and the tree's orthonormality, ~1e-10).
AugmentedSolution solve_augmented(const DiffusionWaveletTree& tree, const TransitionMatrix& P,
                                  const Task& task, const WaveletDictionary& dictionary,
                                  const std::vector<std::int64_t>& selected,
                                  const Eigen::VectorXd& w_l, const LocalPlanOptions& options);

/// Beyond the paper (a variant of Alg. 3 line 13 with unit vectors instead of wavelets): the
/// Galerkin eigenproblem on B = [Φ_l^K, E_R], where E_R holds the unit vectors e_n of the states
/// n ∈ `region` and Φ_l^K is Φ_l with the rows of the region set to 0, orthonormalized
/// (eigenvectors of (Φ_l^K)ᵀ Φ_l^K with eigenvalues ≤ 1e-10 dropped: scaling functions that lie
/// inside the region). span B = V_l + span E_R, and the rows of e_n are the linear Bellman
/// equation λ̂ z_n = (Q P ẑ)_n itself, so the region is solved at full resolution, coupled to the
/// coarse plan elsewhere, with one λ̂. M = Bᵀ Q P B is solved densely (|B| columns ≤ 3000,
/// InputError otherwise); then ẑ = B w with options.nonpositive_policy. region: distinct states
/// in [0, |X|) (InputError otherwise); empty = the level-l problem. method = "region_galerkin",
/// dim = |B|, wavelets = 0. With the whole state set as region, ẑ is the exact Perron vector.
AugmentedSolution solve_region_galerkin(const DiffusionWaveletTree& tree, const TransitionMatrix& P,
                                        const Task& task, int level,
                                        const std::vector<Eigen::Index>& region,
                                        const LocalPlanOptions& options);

/// The stationary law of the compressed optimal chain mapped to the states, μ = Φ_l μ̄ with
/// μ̄ P̄* = μ̄ (power iteration on P̄*ᵀ from Φ_lᵀ 1/|X|, renormalized to Σ μ̄ = 1 each step, until the
/// L1 change is ≤ 1e-12 or 100,000 steps). A projection: μ can have small negative entries.
/// At l = 0 it is the stationary law of P* itself.
Eigen::VectorXd compressed_stationary_law(const DiffusionWaveletTree& tree,
                                          const CompressedOptimalChain& chain);

/// Everything one re-plan produces.
struct LocalPlanResult {
  int level = 0;                       ///< l
  int k_lp = 0;                        ///< resolved k_LP
  Eigen::VectorXd first_step;          ///< Pr(x[1] | x_cur, π*) (eq. opt_tran1)
  Eigen::VectorXd occupancy;           ///< d, compressed (Alg. 3 line 10)
  double occupancy_sum = 0;            ///< Σ d
  double occupancy_negative_mass = 0;  ///< Σ max(−d, 0) (projection artefacts)
  /// Only with LocalPlanner::plan(p, true): the full-resolution d and ‖d − d_full‖₁.
  Eigen::VectorXd occupancy_reference;
  double occupancy_l1_difference = -1;
  /// s over the dictionary (computed from max(d, 0)); empty for bellman_region (not needed).
  Eigen::VectorXd scores;
  std::vector<std::int64_t> selected;  ///< dictionary columns of Ψ_LP, best first
  std::vector<WaveletId> selected_ids;
  std::int64_t region_states = 0;       ///< bellman_region: states re-solved (0 otherwise)
  std::int64_t candidate_wavelets = 0;  ///< |X| − |X_l|
  AugmentedSolution solution;           ///< λ̂, ẑ, iterations, …
  double occupancy_seconds = 0, score_seconds = 0, seconds = 0;
};

/// Local planning for one global plan: builds P* (from plan.z), P̄* and the wavelet dictionary
/// once (the parts that depend only on ẑ and l), then `plan` runs Algorithm 3 for each robot
/// state. Keeps references to tree, P and task (they must outlive the planner).
class LocalPlanner {
 public:
  /// plan: a PlanResult of plan_multiscale on this tree, P and task (its level l is used; its
  /// z must be > 0, as the planner's floor policy guarantees). Throws InputError for bad options
  /// (validate, k_LP vs 2^l), sizes that do not match, or a tree without wavelets (l > 0).
  LocalPlanner(const DiffusionWaveletTree& tree, const TransitionMatrix& P, const Task& task,
               const PlanResult& plan, const LocalPlanOptions& options);

  /// Algorithm 3 from the passive row p(·|x_cur) (see optimal_first_step). With
  /// `full_reference`, also computes the full-resolution occupancy and its L1 difference.
  LocalPlanResult plan(const Eigen::SparseVector<double>& p_passive,
                       bool full_reference = false) const;

  int level() const { return level_; }
  int k_lp() const { return k_lp_; }
  const OptimalTransition& optimal() const { return opt_; }
  const CompressedOptimalChain& compressed_chain() const { return chain_; }
  const WaveletDictionary& dictionary() const { return dictionary_; }
  const LocalPlanOptions& options() const { return options_; }
  double setup_seconds() const { return setup_seconds_; }
  /// The global plan the local plans start from: the given plan's ẑ and λ̂, or the stationary
  /// refinement's (stationary_share > 0).
  const Eigen::VectorXd& global_z() const { return z_global_; }
  double global_lambda() const { return lambda_global_; }
  /// The stationary refinement (status not_converged and dim 0 when stationary_share = 0) and
  /// the states it re-solved (largest stationary mass first).
  const AugmentedSolution& refinement() const { return refinement_; }
  const std::vector<Eigen::Index>& stationary_states() const { return stationary_states_; }

 private:
  const DiffusionWaveletTree& tree_;
  const TransitionMatrix& P_;
  const Task& task_;
  LocalPlanOptions options_;
  int level_ = 0, k_lp_ = 1;
  Eigen::VectorXd z_global_, w_l_;
  double lambda_global_ = 1;
  OptimalTransition opt_;
  CompressedOptimalChain chain_;
  WaveletDictionary dictionary_;
  AugmentedSolution refinement_;
  std::vector<Eigen::Index> stationary_states_;
  double setup_seconds_ = 0;
  // LocalMethod::bellman_region: the region and its Bellman completion (region_states out).
  AugmentedSolution solve_region(const Eigen::VectorXd& occupancy,
                                 std::int64_t& region_states) const;
};

/// Mean |v − v̂| weighted by `weights` (≥ 0, positive sum; e.g. the occupancy max(d, 0), or an
/// indicator of a region): raw (as given; both v = −log z with max z = 1) and after removing
/// the weighted-median offset (v is defined up to a constant; the median minimizes the weighted
/// L1 error). Sizes must match, values finite (InputError otherwise).
struct WeightedValueError {
  double mean_abs = 0;         ///< Σ w |v − v̂| / Σ w
  double mean_abs_offset = 0;  ///< Σ w |v − v̂ − c| / Σ w, c = weighted median of v − v̂
  double offset = 0;           ///< c
};
WeightedValueError weighted_value_error(const Eigen::VectorXd& v, const Eigen::VectorXd& v_hat,
                                        const Eigen::VectorXd& weights);

}  // namespace dwplan
