// LocalMethod::bellman_region (beyond the paper, in place of Alg. 3 lines 11–14): the states
// carrying region_mass of the occupancy d (eq. opt_tran2) are re-solved at full resolution from
// the linear Bellman equation, λ̂ z_n = (Q P ẑ)_n, with the global ẑ as boundary values elsewhere
// (complete_desirability_on, dwplan/planning/desirability_policy.hpp).
#include "dwplan/local/local_planner.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <utility>
#include <vector>

#include "dwplan/planning/desirability_policy.hpp"
#include "dwplan/planning/plan_assembly.hpp"

namespace dwplan {
namespace {

using detail::seconds_since;

}  // namespace

AugmentedSolution LocalPlanner::solve_region(const Eigen::VectorXd& occupancy,
                                             std::int64_t& region_states) const {
  const auto t0 = std::chrono::steady_clock::now();
  const Eigen::Index N = occupancy.size();
  // The most visited states (ties: lower index) until region_mass of the occupancy is covered.
  std::vector<Eigen::Index> order(static_cast<std::size_t>(N));
  for (Eigen::Index n = 0; n < N; ++n) order[static_cast<std::size_t>(n)] = n;
  std::stable_sort(order.begin(), order.end(),
                   [&](Eigen::Index a, Eigen::Index b) { return occupancy[a] > occupancy[b]; });
  const double total = occupancy.sum();
  const auto cap =
      static_cast<std::int64_t>(std::floor(options_.max_region_share * static_cast<double>(N)));
  std::vector<char> region(static_cast<std::size_t>(N), 0);
  double covered = 0;
  region_states = 0;
  for (const Eigen::Index n : order) {
    if (region_states >= cap || occupancy[n] <= 0 || covered >= options_.region_mass * total) break;
    region[static_cast<std::size_t>(n)] = 1;
    covered += occupancy[n];
    ++region_states;
  }
  AugmentedSolution out;
  out.method = "bellman_region";
  out.dim = region_states;
  out.lambda = lambda_global_;
  const Eigen::VectorXd q_weights = task_.weights();
  FlooredDesirability fd =
      complete_desirability_on(P_, q_weights, lambda_global_, z_global_, region, options_.z_floor);
  out.status = EigenStatus::converged;
  out.z = std::move(fd.z);
  out.v = std::move(fd.v);
  out.nonpositive = fd.nonpositive;
  out.floored = fd.floored;
  out.completed = fd.completed;
  out.solve_seconds = seconds_since(t0);
  return out;
}

}  // namespace dwplan
