// `dwplan fractal`, phase (iii): global planning (Algorithm 2) on the planner that the run's tree
// kind selects (plan_on_tree): on the orthonormal tree the sweep from J down to level 0, on the
// localized tree the Galerkin pencil planner at level l. Declared in fractal_run.hpp.
#include <algorithm>
#include <chrono>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "dwplan/error.hpp"
#include "fractal_run.hpp"

namespace dwplan::cli::fractal {

// The one switch from the tree kind to the global planner. Every stage that plans (the sweep
// here, the sweep stopped at l that feeds the local planner) calls this.
std::optional<PlanResult> plan_on_tree(const FractalRun& run, const PlannerOptions& o,
                                       std::string& skipped, GalerkinReport* galerkin) {
  skipped.clear();
  if (run.basis == TreeBasis::orthonormal)
    return plan_multiscale(run.tree, run.chain.P, run.task, o);
  // Galerkin pencil M_j w = λ̂ G_j w per level (galerkin_planner.hpp, Alg. 2 on a non-orthonormal
  // basis). Balanced exactly when the reference needed it: then v spans more than z = e^{−v}
  // resolves, and the planner's unbalanced ẑ would be noise far from the goal. initial_value
  // stays empty: the coarsest level starts from d = 0 and each finer level's d is the coarser
  // level's v̂ (the header's "Balancing").
  GalerkinPlannerOptions go;
  go.tolerance = o.tolerance;
  go.dense_max_size = o.dense_max_size;
  go.z_floor = o.z_floor;
  go.nonpositive_policy = o.nonpositive_policy;
  go.threads = o.threads;
  go.balanced = run.balanced_used;
  const auto t0 = std::chrono::steady_clock::now();
  const GalerkinOperators ops =
      GalerkinOperators::build(*run.localized, run.chain.P, o.level, o.threads);
  const auto t1 = std::chrono::steady_clock::now();
  GalerkinPlanTimes times;
  PlanResult plan = plan_galerkin(*run.localized, ops, run.chain.P, run.task, go, &times);
  const auto t2 = std::chrono::steady_clock::now();
  if (galerkin) {
    galerkin->options = go;
    galerkin->times = times;
    galerkin->build_seconds = std::chrono::duration<double>(t1 - t0).count();
    galerkin->plan_seconds = std::chrono::duration<double>(t2 - t1).count();
  }
  return plan;
}

// ẑ_j = Φ_j w_j of the sweep with the planner's nonpositive policy (desirability_policy.hpp).
FlooredDesirability desirability_at(const FractalRun& run, int j) {
  DWPLAN_DEMAND(run.basis == TreeBasis::orthonormal,
                "desirability_at: the localized tree's plan has v̂ at level l only");
  const Eigen::VectorXd weights = run.task.weights();
  const Eigen::VectorXd z_hat = unpack_to_states(run.tree, j, run.plan.at(j).w);
  return apply_nonpositive_policy(run.planner.nonpositive_policy, run.chain.P, weights,
                                  run.plan.at(j).lambda, z_hat, run.planner.z_floor);
}

Eigen::VectorXd v_hat_at(const FractalRun& run, int j) {
  if (run.basis == TreeBasis::orthonormal) return desirability_at(run, j).v;
  // Coarser levels' w_j are balanced coordinates (w = s e^{−(d − min d)} may underflow), so only
  // the planner's own log-domain v̂_l is a value function.
  DWPLAN_REQUIRE(j == run.plan.level, "level " << j << ": the Galerkin plan on the localized tree "
                                               << "has v_hat at level " << run.plan.level
                                               << " only");
  return run.plan.v;
}

std::vector<int> value_levels(const FractalRun& run) {
  std::vector<int> levels;
  if (!run.planned()) return levels;
  levels.push_back(run.config.level);
  if (run.basis != TreeBasis::orthonormal) return levels;
  for (int j : run.config.figure_levels)
    if (std::find(levels.begin(), levels.end(), j) == levels.end()) levels.push_back(j);
  return levels;
}

void plan_global(FractalRun& run) {
  PlannerOptions& o = run.planner;
  o.solver = run.config.solver == "arnoldi" ? LevelSolver::arnoldi : LevelSolver::power;
  o.tolerance = run.config.tolerance;
  o.dense_max_size = run.config.dense_max_size;
  o.threads = run.common.threads;
  if (run.basis != TreeBasis::orthonormal) {
    // The room level (paper Fig. 2: one function per room and door) unless the user chose one;
    // on this tree the levels above ~ the room level are far coarser than the orthonormal
    // tree's, so the default 8 would not mean the same thing.
    const int J = tree_levels(run);
    if (run.config.level_given) {
      DWPLAN_REQUIRE(run.config.level <= J, "level = " << run.config.level
                                                       << " is out of range: the tree has levels "
                                                          "0 … "
                                                       << J);
      run.galerkin.level_rule = "level given";
    } else {
      run.config.level = run.room_level >= 0 ? run.room_level : J;
      run.galerkin.level_rule = run.room_level >= 0
                                    ? "room level (first level with n_j <= 2 x rooms)"
                                    : "coarsest level (no level has n_j <= 2 x rooms)";
    }
    o.level = run.config.level;
    std::optional<PlanResult> plan = plan_on_tree(run, o, run.global_skipped, &run.galerkin);
    run.plan = std::move(*plan);
    run.global_v = run.plan.v;
    DWPLAN_DEMAND(run.global_v.size() == run.chain.states.rows() && run.global_v.allFinite(),
                  "plan_galerkin returned a non-finite v_hat");
    return;
  }
  o.level = 0;  // sweep every level (see the header comment); the global plan is level l
  o.cold_start_reference = true;
  std::optional<PlanResult> plan = plan_on_tree(run, o, run.global_skipped);
  if (!plan) return;
  run.plan = std::move(*plan);
  // Accuracy against the certified reference (the plain solve when it needed no balancing).
  run.table =
      plan_accuracy(run.tree, run.chain.P, run.task, run.plan, run.lambda, run.z_reference, o);
  run.global = desirability_at(run, run.config.level);
  run.global_v = run.global.v;
}

}  // namespace dwplan::cli::fractal
