// `dwplan fractal`, phase (v): the closed loop on the SDE with receding-horizon control
// (Proposition 1) from the start room to the goal, per policy (full resolution, global level l,
// global + local), and its summary entry. Declared in fractal_run.hpp.
#include <algorithm>
#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include "fractal_run.hpp"

namespace dwplan::cli::fractal {
namespace {

nlohmann::json policy_runs_json(const std::vector<FractalRun::PolicyRuns>& runs) {
  nlohmann::json out = nlohmann::json::object();
  for (const FractalRun::PolicyRuns& p : runs) {
    const ClosedLoopStats& s = p.result.stats;
    out[p.name] = {{"runs", s.runs},
                   {"success_rate", s.success_rate},
                   {"successes", s.successes},
                   {"collisions", s.collisions},
                   {"timeouts", s.timeouts},
                   {"planning_failures", s.planning_failures},
                   {"mean_time", s.mean_time},
                   {"std_time", s.std_time},
                   {"mean_cost", s.mean_cost},
                   {"std_cost", s.std_cost},
                   {"mean_control_cost", s.mean_control_cost},
                   {"mean_wall_contacts", s.mean_contacts},
                   {"seconds", p.result.seconds}};
  }
  // Mean costs are over successful runs: a ratio needs successes on both sides.
  if (runs.size() == 3 && runs[0].result.stats.successes > 0 &&
      runs[2].result.stats.successes > 0 && runs[0].result.stats.mean_cost > 0)
    out["cost_ratio_local_vs_full"] =
        runs[2].result.stats.mean_cost / runs[0].result.stats.mean_cost;
  return out;
}

}  // namespace

// Phase (v): the closed loop from the start to the goal disk, per policy: once under the
// configured wall rule and noise (collision, noise_scale), and once more with every wall contact
// ending the run at strict_noise_scale · σ (skipped at 0).
void run_closed_loop(FractalRun& run) {
  const FractalWorld& w = run.world();
  ClosedLoopOptions o;
  o.rhc.k_rhc = run.config.k_rhc;
  o.replan_interval = run.config.tau_r;
  o.threads = run.common.threads;
  // Default "stay": a substep that would cross a wall is discarded and counted as a contact (the
  // chain's own wall model: its transitions across walls are removed). Ending a run at the first
  // contact makes every run fail with σ = 1 (a step has std 0.1 in rooms 0.9 wide; measured
  // 0/100 for every policy), hence the separate strict experiment at a lower noise.
  o.collision = run.config.collision == "fail" ? CollisionPolicy::fail : CollisionPolicy::stay;
  o.noise_scale = run.config.noise_scale;
  const ClosedLoopSimulator simulator(*run.passive, o);
  ClosedLoopTask task;
  task.goal = goal_ball(w.goal_center, w.options.goal_radius);
  const Eigen::Vector2d goal = w.goal_center;
  const double goal_radius = w.options.goal_radius, goal_cost = w.options.goal_cost,
               free_cost = w.options.free_cost;
  task.q = [goal, goal_radius, goal_cost, free_cost](const Eigen::VectorXd& x) {
    return (Eigen::Vector2d(x[0], x[1]) - goal).norm() <= goal_radius ? goal_cost : free_cost;
  };
  const Eigen::VectorXd x0 = w.start;
  // Global + local: Algorithm 3 from the current state every k_LP chain steps.
  const double replans_per_k_lp = run.config.k_lp * run.config.h / simulator.replan_interval();
  const int every = std::max(1, static_cast<int>(std::lround(replans_per_k_lp)));
  const LocalPlanner& local = *run.local;
  const PassiveTransitionModel& passive = *run.passive;
  const auto replan = [&local, &passive](const Eigen::VectorXd& x) {
    return local.plan(passive(x)).solution.z;
  };
  const std::vector<std::pair<std::string, PolicyFactory>> policies = {
      {"full resolution", fixed_policy(run.exact.z)},
      {"global level " + std::to_string(run.config.level), fixed_policy(run.plan_l.z)},
      {"global + local", periodic_policy(replan, every)}};  // refined plan + Bellman region
  for (const auto& [name, factory] : policies)
    run.closed_loop.push_back(
        {name, simulator.run_many(x0, factory, task, run.config.runs, run.config.run_seed)});
  if (run.config.strict_noise_scale <= 0) return;
  ClosedLoopOptions strict = o;
  strict.collision = CollisionPolicy::fail;
  strict.noise_scale = run.config.strict_noise_scale;
  strict.record_trajectory = false;
  const ClosedLoopSimulator strict_simulator(*run.passive, strict);
  for (const auto& [name, factory] : policies)
    run.strict_closed_loop.push_back(
        {name, strict_simulator.run_many(x0, factory, task, run.config.runs, run.config.run_seed)});
}

// "collisions" counts runs that ended in a collision (CollisionPolicy::fail); under "stay" the
// discarded substeps are "mean_wall_contacts" and no run ends at a wall.
nlohmann::json closed_loop_json(const FractalRun& run) {
  nlohmann::json out = policy_runs_json(run.closed_loop);
  out["collision_policy"] = run.config.collision == "fail"
                                ? "fail: a substep crossing a wall ends the run (a failure)"
                                : "stay: a substep crossing a wall is discarded and counted";
  out["noise_scale"] = run.config.noise_scale;
  if (!run.strict_closed_loop.empty()) {
    nlohmann::json strict = policy_runs_json(run.strict_closed_loop);
    strict["collision_policy"] = "fail: a substep crossing a wall ends the run (a failure)";
    strict["noise_scale"] = run.config.strict_noise_scale;
    out["collision_ends_the_run"] = strict;
  }
  return out;
}

}  // namespace dwplan::cli::fractal
