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
// The pieces, one header each (all included here):
//   local_plan_options.hpp     LocalPlanOptions, WaveletSelection, LocalMethod
//   occupancy.hpp              P*, p₁, P̄*, d (Alg. 3 lines 1–10)
//   augmented_wavelets.hpp     scores, Ψ_LP, the augmented eigenproblem (Alg. 3 lines 11–14)
//                              and its known limitation
//   stationary_refinement.hpp  the Galerkin refinement on [Φ_l, e_R] (beyond the paper)
//   weighted_value_error.hpp   the d-weighted |v − v̂| the measurements use
// and LocalMethod::bellman_region (core/local/bellman_region.cpp) re-solves the robot's region
// from the linear Bellman equation instead of adding wavelets.
//
// Nothing of size |X| × |X| is formed densely, and (P*)^{2^l} is never formed: P̄* is obtained
// by applying P* 2^l times to the (sparse) columns of Φ_l. Every parallel loop writes disjoint
// outputs with a fixed operation order, so results are bit-identical for any thread count.
#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <cstdint>
#include <vector>

#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/local/augmented_wavelets.hpp"
#include "dwplan/local/local_plan_options.hpp"
#include "dwplan/local/occupancy.hpp"
#include "dwplan/local/stationary_refinement.hpp"
#include "dwplan/local/weighted_value_error.hpp"
#include "dwplan/planning/multiscale_planner.hpp"
#include "dwplan/planning/task.hpp"
#include "dwplan/tree/diffusion_wavelet_tree.hpp"

namespace dwplan {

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

}  // namespace dwplan
