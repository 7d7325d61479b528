// LocalPlanner: the one-off setup of a global plan (P*, P̄*, the optional stationary refinement,
// the wavelet dictionary) and Algorithm 3 per re-plan (Section IV-C): occupancy, then either the
// augmented eigenproblem (lines 11–14) or the Bellman region (bellman_region.cpp).
#include "dwplan/local/local_planner.hpp"

#include <algorithm>
#include <chrono>
#include <numeric>
#include <vector>

#include "dwplan/error.hpp"
#include "dwplan/planning/plan_assembly.hpp"

namespace dwplan {
namespace {

using detail::seconds_since;

}  // namespace

LocalPlanner::LocalPlanner(const DiffusionWaveletTree& tree, const TransitionMatrix& P,
                           const Task& task, const PlanResult& plan,
                           const LocalPlanOptions& options)
    : tree_(tree), P_(P), task_(task), options_(options) {
  const auto t0 = std::chrono::steady_clock::now();
  options_.validate();
  DWPLAN_REQUIRE(P.rows() == P.cols() && tree.states() == P.rows(),
                 "LocalPlanner: P is " << P.rows() << " x " << P.cols() << ", the tree has "
                                       << tree.states() << " states");
  task.validate(P.rows());
  DWPLAN_REQUIRE(plan.z.size() == P.rows(), "LocalPlanner: the plan's z has "
                                                << plan.z.size() << " values for " << P.rows()
                                                << " states");
  level_ = plan.level;
  DWPLAN_REQUIRE(level_ >= 0 && level_ <= tree.levels(),
                 "LocalPlanner: the plan's level " << level_ << " is not a level of the tree (0 … "
                                                   << tree.levels() << ")");
  k_lp_ = options_.resolved_k_lp(level_);
  w_l_ = plan.at(level_).w;
  z_global_ = plan.z;
  lambda_global_ = plan.lambda > 0 ? plan.lambda : 1.0;
  opt_ = optimal_transition(P, z_global_);
  chain_ = compress_optimal_chain(tree, opt_, level_, options_.threads);
  if (options_.stationary_share > 0) {
    // Where the optimal chain settles: largest stationary mass first (ties: lower index).
    const Eigen::VectorXd mu = compressed_stationary_law(tree, chain_);
    std::vector<Eigen::Index> order(static_cast<std::size_t>(mu.size()));
    std::iota(order.begin(), order.end(), Eigen::Index{0});
    std::stable_sort(order.begin(), order.end(),
                     [&](Eigen::Index a, Eigen::Index b) { return mu[a] > mu[b]; });
    const auto cap = std::max<std::size_t>(
        1, static_cast<std::size_t>(options_.stationary_share * static_cast<double>(mu.size())));
    for (const Eigen::Index n : order) {
      if (stationary_states_.size() >= cap || !(mu[n] > 0)) break;
      stationary_states_.push_back(n);
    }
    refinement_ = solve_region_galerkin(tree, P, task, level_, stationary_states_, options_);
    if (refinement_.status == EigenStatus::converged) {
      z_global_ = refinement_.z;
      lambda_global_ = refinement_.lambda;
      opt_ = optimal_transition(P, z_global_);
      chain_ = compress_optimal_chain(tree, opt_, level_, options_.threads);
    }
  }
  dictionary_ = wavelet_dictionary(tree, level_);
  setup_seconds_ = seconds_since(t0);
}

LocalPlanResult LocalPlanner::plan(const Eigen::SparseVector<double>& p_passive,
                                   bool full_reference) const {
  const auto t0 = std::chrono::steady_clock::now();
  LocalPlanResult r;
  r.level = level_;
  r.k_lp = k_lp_;
  r.first_step = optimal_first_step(p_passive, z_global_);
  r.occupancy = occupancy_compressed(tree_, chain_, r.first_step, k_lp_, options_.threads);
  r.occupancy_sum = r.occupancy.sum();
  r.occupancy_negative_mass = (-r.occupancy).cwiseMax(0.0).sum();
  if (full_reference) {
    r.occupancy_reference = occupancy_full(opt_, r.first_step, k_lp_, options_.threads);
    r.occupancy_l1_difference = (r.occupancy - r.occupancy_reference).lpNorm<1>();
  }
  r.occupancy_seconds = seconds_since(t0);
  r.candidate_wavelets = dictionary_.psi.cols();
  if (options_.method == LocalMethod::augmented_wavelets) {
    const auto t_score = std::chrono::steady_clock::now();
    r.scores = wavelet_scores(dictionary_, r.occupancy.cwiseMax(0.0), options_.threads);
    r.selected = select_wavelets(r.scores, options_);
    for (const std::int64_t c : r.selected)
      r.selected_ids.push_back(dictionary_.ids[static_cast<std::size_t>(c)]);
    r.score_seconds = seconds_since(t_score);
    r.solution = solve_augmented(tree_, P_, task_, dictionary_, r.selected, w_l_, options_);
  } else {
    r.solution = solve_region(r.occupancy.cwiseMax(0.0), r.region_states);
  }
  r.seconds = seconds_since(t0);
  return r;
}

}  // namespace dwplan
