// `dwplan fractal`, phase (iii): the exact full-resolution baseline and global planning
// (Algorithm 2) swept from J down to level 0. Declared in fractal_run.hpp.
#include <utility>

#include "fractal_run.hpp"

namespace dwplan::cli::fractal {

// The exact baseline (solve_exact_reference, cli_common.hpp: shift-invert with fallbacks).
void solve_reference(FractalRun& run) {
  run.task.h = run.config.h;
  run.task.q = run.world().cost(run.chain.states);
  run.task.validate(run.chain.states.rows());
  ExactReference reference =
      solve_exact_reference(run.chain.P, run.task, run.common.threads, "fractal");
  run.exact = std::move(reference.result);
  run.exact_solver = reference.solver;
  run.v = value_from_desirability(run.exact.z);
}

// ẑ_j = Φ_j w_j of the sweep with the planner's nonpositive policy (desirability_policy.hpp).
FlooredDesirability desirability_at(const FractalRun& run, int j) {
  const Eigen::VectorXd weights = run.task.weights();
  return apply_nonpositive_policy(
      run.planner.nonpositive_policy, run.chain.P, weights, run.plan.at(j).lambda,
      unpack_to_states(run.tree, j, run.plan.at(j).w), run.planner.z_floor);
}

Eigen::VectorXd v_hat_at(const FractalRun& run, int j) { return desirability_at(run, j).v; }

void plan_global(FractalRun& run) {
  PlannerOptions& o = run.planner;
  o.level = 0;  // sweep every level (see the header comment); the global plan is level l
  o.solver = run.config.solver == "arnoldi" ? LevelSolver::arnoldi : LevelSolver::power;
  o.tolerance = run.config.tolerance;
  o.dense_max_size = run.config.dense_max_size;
  o.cold_start_reference = true;
  o.threads = run.common.threads;
  run.plan = plan_multiscale(run.tree, run.chain.P, run.task, o);
  run.table =
      plan_accuracy(run.tree, run.chain.P, run.task, run.plan, run.exact.lambda, run.exact.z, o);
  run.global = desirability_at(run, run.config.level);
}

}  // namespace dwplan::cli::fractal
