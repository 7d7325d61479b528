// `dwplan fractal`, phase (iv): local planning (Algorithm 3) at the start room (paper Fig. 5) —
// the augmented wavelets, the Bellman region and the stationary-refined region compared by
// |v − v̂| weighted by the occupancy and on the rooms on the way. Declared in fractal_run.hpp.
#include <algorithm>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "dwplan/planning/linear_operator.hpp"
#include "fractal_run.hpp"

namespace dwplan::cli::fractal {
namespace {

// |v − v̂ − c| with c the mean offset over all states (v is defined up to a constant).
Eigen::VectorXd offset_error(const Eigen::VectorXd& v, const Eigen::VectorXd& v_hat) {
  const Eigen::VectorXd d = v - v_hat;
  return (d.array() - d.mean()).abs();
}

// 1 for the states of the rooms on the way (run.path_rooms), else 0.
Eigen::VectorXd on_the_way_weights(const FractalRun& run) {
  const FractalWorld& w = run.world();
  Eigen::VectorXd on = Eigen::VectorXd::Zero(run.chain.states.rows());
  for (Eigen::Index n = 0; n < on.size(); ++n)
    if (std::find(run.path_rooms.begin(), run.path_rooms.end(), w.room[n]) != run.path_rooms.end())
      on[n] = 1;
  return on;
}

// The localized tree: LocalPlanner's Algorithm 3 needs the orthonormal tree (its wavelets and
// compressed occupancy), so the local planner here is the balanced Bellman region on the Galerkin
// plan's v̂ (bellman_region_refiner.hpp), config.region_share of the states around the robot.
void plan_local_on_value(FractalRun& run) {
  BellmanRegionOptions ro;
  ro.max_region_share = run.config.region_share;
  ro.z_floor = run.planner.z_floor;
  ro.threads = run.common.threads;
  run.region_refiner = std::make_unique<BellmanRegionRefiner>(run.chain.P, run.task, run.global_v,
                                                              run.plan.lambda, ro);
  const Eigen::VectorXd x_cur = run.world().start;
  const RegionRefinement r = run.region_refiner->refine((*run.passive)(x_cur));
  const Eigen::VectorXd on_the_way = on_the_way_weights(run);
  const WeightedValueError b = weighted_value_error(run.v, run.global_v, on_the_way);
  const WeightedValueError e = weighted_value_error(run.v, r.v, on_the_way);
  run.error_before = offset_error(run.v, run.global_v);
  run.error_after = offset_error(run.v, r.v);
  run.local_report = {
      {"x_cur", {x_cur.x(), x_cur.y()}},
      {"method", "bellman_region_on_value"},
      {"note",
       "the localized tree: the balanced Bellman region on the Galerkin plan's v (the "
       "orthonormal tree's Algorithm 3 needs its wavelets)"},
      {"level", run.plan.level},
      {"region_states", r.region_states},
      {"region_share",
       static_cast<double>(r.region_states) / static_cast<double>(run.chain.states.rows())},
      {"floored", r.floored},
      {"lambda", run.plan.lambda},
      {"lambda_exact", run.lambda},
      {"on_the_way_error",
       {{"before", b.mean_abs_offset},
        {"after", e.mean_abs_offset},
        {"reduction", b.mean_abs_offset > 0 ? 1 - e.mean_abs_offset / b.mean_abs_offset : 0.0}}},
      {"rms_v_error_before", value_errors(run.v, run.global_v).rms},
      {"rms_v_error_after", value_errors(run.v, r.v).rms},
      {"seconds", r.seconds}};
}

}  // namespace

// Phase (iv): Algorithm 3 with the robot at the centre of the start room (paper Fig. 5).
void plan_local(FractalRun& run) {
  const FractalWorld& w = run.world();
  run.passive = std::make_unique<PassiveTransitionModel>(run.chain, *run.dynamics, &w.world,
                                                         run.chain_options);
  run.path_rooms = w.rooms_on_the_way();
  if (!run.planned()) {
    run.local_report = {{"skipped", "no global plan to refine: " + run.global_skipped}};
    return;
  }
  if (run.basis != TreeBasis::orthonormal) {
    plan_local_on_value(run);
    return;
  }
  PlannerOptions o = run.planner;
  o.level = run.config.level;
  o.cold_start_reference = false;
  std::string skipped;
  run.plan_l = *plan_on_tree(run, o, skipped);  // planned(): the sweep above succeeded
  LocalPlanOptions lo;
  lo.k_lp = run.config.k_lp;
  lo.tolerance = run.config.tolerance;
  lo.z_floor = run.planner.z_floor;
  lo.threads = run.common.threads;
  const Eigen::VectorXd x_cur = w.start;
  const Eigen::SparseVector<double> p_passive = (*run.passive)(x_cur);
  const Eigen::VectorXd& v_before = run.plan_l.v;
  const Eigen::VectorXd on_the_way = on_the_way_weights(run);

  // The path rooms the robot reaches within k_LP: those holding >= 1 % of the occupancy of the
  // unrefined global plan (the paper's Fig. 5 highlights such a room).
  Eigen::VectorXd next_on_the_way = Eigen::VectorXd::Zero(on_the_way.size());

  // Three local plans from the same state: the paper's Algorithm 3 (augmented wavelets), the
  // Bellman region on the global plan, and the Bellman region after the stationary refinement
  // (LocalPlanOptions::stationary_share); the last drives the "global + local" closed loop.
  const auto report = [&](const LocalPlanner& planner, const LocalPlanResult& r) {
    const Eigen::VectorXd v_after = value_from_desirability(r.solution.z);
    const Eigen::VectorXd occupancy = r.occupancy.cwiseMax(0.0);
    const auto errors = [&](const Eigen::VectorXd& weights) {
      const WeightedValueError b = weighted_value_error(run.v, v_before, weights);
      const WeightedValueError e = weighted_value_error(run.v, v_after, weights);
      return nlohmann::json{
          {"before", b.mean_abs_offset},
          {"after", e.mean_abs_offset},
          {"reduction", b.mean_abs_offset > 0 ? 1 - e.mean_abs_offset / b.mean_abs_offset : 0.0}};
    };
    return nlohmann::json{
        {"method", r.solution.method},
        {"status", to_string(r.solution.status)},
        {"wavelets_added", r.solution.wavelets},
        {"wavelet_share", r.candidate_wavelets > 0 ? static_cast<double>(r.solution.wavelets) /
                                                         static_cast<double>(r.candidate_wavelets)
                                                   : 0.0},
        {"region_states", r.region_states},
        {"region_share",
         static_cast<double>(r.region_states) / static_cast<double>(run.chain.states.rows())},
        {"nonpositive", r.solution.nonpositive},
        {"lambda", r.solution.lambda},
        {"occupancy_weighted_error", errors(occupancy)},
        {"on_the_way_error", errors(on_the_way)},
        {"next_on_the_way_error", errors(next_on_the_way)},
        {"stationary_states", static_cast<std::int64_t>(planner.stationary_states().size())},
        {"added_share",
         static_cast<double>(r.region_states +
                             static_cast<std::int64_t>(planner.stationary_states().size())) /
             static_cast<double>(run.chain.states.rows())},
        {"global_lambda", planner.global_lambda()},
        {"rms_v_error_before", value_errors(run.v, v_before).rms},
        {"rms_v_error_after", value_errors(run.v, v_after).rms},
        {"seconds", r.seconds},
        {"setup_seconds", planner.setup_seconds()}};
  };
  const LocalPlanner augmented(run.tree, run.chain.P, run.task, run.plan_l, lo);
  const LocalPlanResult ra = augmented.plan(p_passive, /*full_reference=*/true);
  {
    std::vector<double> room_mass(static_cast<std::size_t>(w.room_count()), 0.0);
    const Eigen::VectorXd d = ra.occupancy.cwiseMax(0.0);
    for (Eigen::Index n = 0; n < d.size(); ++n)
      room_mass[static_cast<std::size_t>(w.room[n])] += d[n];
    for (Eigen::Index n = 0; n < d.size(); ++n)
      if (on_the_way[n] > 0 && room_mass[static_cast<std::size_t>(w.room[n])] >= 0.01 * d.sum())
        next_on_the_way[n] = 1;
  }
  lo.method = LocalMethod::bellman_region;
  lo.max_region_share = run.config.region_share;
  const LocalPlanner region(run.tree, run.chain.P, run.task, run.plan_l, lo);
  const LocalPlanResult rr = region.plan(p_passive);
  lo.stationary_share = run.config.stationary_share;
  run.local = std::make_unique<LocalPlanner>(run.tree, run.chain.P, run.task, run.plan_l, lo);
  run.local_start = run.local->plan(p_passive, /*full_reference=*/true);
  run.error_before = offset_error(run.v, v_before);
  run.error_after = offset_error(run.v, value_from_desirability(run.local_start.solution.z));

  const LocalPlanResult& r = run.local_start;
  run.local_report = {{"x_cur", {x_cur.x(), x_cur.y()}},
                      {"level", r.level},
                      {"k_lp", r.k_lp},
                      {"bases", run.tree.dim(r.level)},
                      {"candidate_wavelets", r.candidate_wavelets},
                      {"occupancy_l1_difference", r.occupancy_l1_difference},
                      {"rooms_on_the_way", run.path_rooms},
                      {"next_rooms_on_the_way_rule", "rooms on the way holding >= 1 % of d"},
                      {"augmented_wavelets", report(augmented, ra)},
                      {"bellman_region", report(region, rr)},
                      {"stationary_refined_region", report(*run.local, r)}};
  const AugmentedSolution& ref = run.local->refinement();
  run.local_report["stationary_refinement"] = {
      {"share", run.config.stationary_share},
      {"states", static_cast<std::int64_t>(run.local->stationary_states().size())},
      {"status", to_string(ref.status)},
      {"dim", ref.dim},
      {"lambda", ref.lambda},
      {"lambda_global", run.plan_l.lambda},
      {"lambda_exact", run.lambda},
      {"rms_v_error", run.config.stationary_share > 0 ? value_errors(run.v, ref.v).rms : -1.0},
      {"seconds", ref.form_seconds + ref.solve_seconds}};
}

}  // namespace dwplan::cli::fractal
