// `dwplan fractal`, phase (v): the closed loop on the SDE with receding-horizon control
// (Proposition 1) from the start room to the goal, per policy (full resolution on the certified
// v, full resolution on the plain solve when it needed balancing, global level l, global +
// local), and its summary entry. Declared in fractal_run.hpp.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "fractal_run.hpp"

namespace dwplan::cli::fractal {
namespace {

const std::string kFullResolution = "full resolution";
const std::string kPlain = "full resolution (plain solve)";
const std::string kGlobalLocal = "global + local";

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
  const auto find = [&](const std::string& name) -> const ClosedLoopStats* {
    for (const FractalRun::PolicyRuns& p : runs)
      if (p.name == name) return &p.result.stats;
    return nullptr;
  };
  const ClosedLoopStats* full = find(kFullResolution);
  const ClosedLoopStats* local = find(kGlobalLocal);
  if (full && local && full->successes > 0 && local->successes > 0 && full->mean_cost > 0)
    out["cost_ratio_local_vs_full"] = local->mean_cost / full->mean_cost;
  return out;
}

}  // namespace

Eigen::VectorXd controller_desirability(const Eigen::VectorXd& v, std::int64_t* floored) {
  const double v_min = v.minCoeff();
  Eigen::VectorXd z(v.size());
  std::int64_t count = 0;
  for (Eigen::Index n = 0; n < v.size(); ++n) {
    z[n] = std::exp(-(v[n] - v_min));
    if (!(z[n] >= std::numeric_limits<double>::min())) {
      z[n] = std::numeric_limits<double>::min();
      ++count;
    }
  }
  if (floored) *floored = count;
  return z;
}

double closed_loop_time_limit(const FractalRun& run) {
  if (run.config.time_limit > 0) return run.config.time_limit;
  const double hops = static_cast<double>(run.world().rooms_on_the_way().size()) - 1;
  return std::max(120.0, 8.0 * hops);
}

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
  o.time_limit = closed_loop_time_limit(run);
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
  std::vector<std::pair<std::string, PolicyFactory>> policies = {
      {kFullResolution, fixed_policy(run.z_reference)}};  // the certified v
  // The plain solve's z beside it when it needed balancing (issue 14: far from the goal it is
  // noise, so the robot there is expected to wander). Its entries ≤ 0, if any, are floored at
  // the smallest positive one (the controller needs z > 0).
  if (run.balanced_used) {
    Eigen::VectorXd z = run.exact.z;
    double smallest = 1;
    for (Eigen::Index n = 0; n < z.size(); ++n)
      if (z[n] > 0) smallest = std::min(smallest, z[n]);
    for (Eigen::Index n = 0; n < z.size(); ++n)
      if (!(z[n] > 0)) z[n] = smallest;
    policies.emplace_back(kPlain, fixed_policy(std::move(z)));
  }
  // Global + local re-plans every k_LP chain steps: that many of the controller's re-plans.
  const double replans_per_k_lp = run.config.k_lp * run.config.h / simulator.replan_interval();
  const int every = std::max(1, static_cast<int>(std::lround(replans_per_k_lp)));
  if (run.local) {
    // Global + local: Algorithm 3 from the current state every k_LP chain steps.
    const LocalPlanner& local = *run.local;
    const PassiveTransitionModel& passive = *run.passive;
    const auto replan = [&local, &passive](const Eigen::VectorXd& x) {
      return local.plan(passive(x)).solution.z;
    };
    policies.emplace_back("global level " + std::to_string(run.config.level),
                          fixed_policy(run.plan_l.z));
    policies.emplace_back(kGlobalLocal, periodic_policy(replan, every));  // refined + region
  }
  if (run.planned() && !run.local) {
    // The global plan alone (the localized tree: no local planner on it). The controller
    // (Proposition 1) takes a desirability and uses it only through P_nm z_m / (P z)_n
    // (receding_horizon.hpp), so z is needed up to a factor: e^{−(v̂ − min v̂)} from the planner's
    // finite v̂, never the planner's own z (balanced, it may underflow). Entries that would still
    // underflow (a v̂ range beyond ~708; depth 4 spans ~95) are floored at the smallest normal
    // double, counted in summary.json's global_plan.controller_floored.
    policies.emplace_back("global level " + std::to_string(run.config.level),
                          fixed_policy(controller_desirability(run.global_v)));
  }
  if (run.region_refiner) {
    // Global + local on the localized tree: the balanced Bellman region around the robot on v̂
    // (fractal_local_stage.cpp), re-solved every k_LP chain steps like Algorithm 3 above.
    const BellmanRegionRefiner& refiner = *run.region_refiner;
    const PassiveTransitionModel& passive = *run.passive;
    const auto replan = [&refiner, &passive](const Eigen::VectorXd& x) {
      return controller_desirability(refiner.refine(passive(x)).v);
    };
    policies.emplace_back(kGlobalLocal, periodic_policy(replan, every));
  }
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
  out["time_limit"] = closed_loop_time_limit(run);
  if (!run.planned()) {
    out["global"] = {{"skipped", run.global_skipped}};
  } else if (!run.has_local()) {
    out[kGlobalLocal] = {{"skipped", run.local_report.value("skipped", std::string())}};
  }
  if (!run.strict_closed_loop.empty()) {
    nlohmann::json strict = policy_runs_json(run.strict_closed_loop);
    strict["collision_policy"] = "fail: a substep crossing a wall ends the run (a failure)";
    strict["noise_scale"] = run.config.strict_noise_scale;
    out["collision_ends_the_run"] = strict;
  }
  return out;
}

}  // namespace dwplan::cli::fractal
