// `dwplan fractal`: the fractal example of the paper (Section VI-A) end to end, the README's main
// command. Stages (each a function below, timed, shown by the progress line):
//   world      the fractal rooms world and its samples                   (phase i)
//   chain      the Markov chain P of the single integrator (h, σ)        (phase i)
//   tree       the diffusion wavelet tree of Pᵀ (ε), room/group levels   (phase ii, Algorithm 1)
//   reference  the exact full-resolution solution (shift-invert)         (phase iii baseline)
//   plan       global planning (Algorithm 2) swept from J down to level 0, so that the per-level
//              table and Fig. 4 cover every level; the global plan is level l of that sweep
//              (identical to a sweep stopped at l, since each level is solved from the coarser
//              one only)                                                  (phase iii)
//   local      local planning (Algorithm 3) with the robot at the centre of the start room
//              (the furthest-left, uppermost room): |v − v̂| before/after, weighted by the
//              occupancy d^{π*} and on the rooms on the way to the goal  (phase iv, Fig. 5)
//   control    closed loop on the SDE with receding-horizon control (Proposition 1) from the
//              start room to the goal, `runs` seeded runs per policy: full resolution, global
//              level l, global + local (stationary refinement once, then the Bellman region
//              re-planned every k_LP steps)                              (phase v)
//   figures    PNG/SVG/PDF figures (fractal_figures.hpp)
//   summary    DIR/values.csv, then DIR/summary.json last (its presence marks a finished run)
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iomanip>
#include <iostream>
#include <memory>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <tuple>
#include <utility>

#include "cli_common.hpp"
#include "dwplan/chain/dynamics.hpp"
#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/control/closed_loop.hpp"
#include "dwplan/control/passive_transition.hpp"
#include "dwplan/error.hpp"
#include "dwplan/io/atomic_output.hpp"
#include "dwplan/local/local_planner.hpp"
#include "dwplan/planning/linear_operator.hpp"
#include "dwplan/planning/multiscale_planner.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "dwplan/planning/planning_metrics.hpp"
#include "dwplan/planning/task.hpp"
#include "dwplan/tree/diffusion_wavelet_tree.hpp"
#include "dwplan/tree/localization.hpp"
#include "dwplan/tree/tree_io.hpp"
#include "dwplan/world/fractal_world.hpp"
#include "fractal_config.hpp"
#include "fractal_figures.hpp"
#include "plot_canvas.hpp"
#include "progress.hpp"

namespace dwplan::cli {
namespace {

using Clock = std::chrono::steady_clock;

// Reusing the diffusion wavelet tree across runs (the depth-2 tree takes 70–110 s): --tree FILE
// loads a tree saved by --save-tree (or by `dwplan tree`) instead of building it; load_tree checks
// the chain's fingerprint, and the tree's ε and QR engine must equal the run's.
struct TreeFiles {
  std::string load;  // --tree
  std::string save;  // --save-tree
};

// Everything the stages produce, in stage order.
struct FractalRun {
  FractalConfig config;
  CommonOptions common;
  TreeFiles tree_files;
  std::unique_ptr<OutputDirectory> out;
  nlohmann::json timings = nlohmann::json::object();

  std::optional<FractalWorld> fractal;  // set by the world stage
  const FractalWorld& world() const { return *fractal; }
  MarkovChain chain;
  DiffusionWaveletTree tree;
  Eigen::VectorXd stationary;
  int room_level = -1, group_level = -1;
  nlohmann::json localization = nlohmann::json::object();
  Task task;
  PerronSolver exact_solver = PerronSolver::shift_invert;
  EigenResult exact;
  Eigen::VectorXd v;  // exact value −log z
  PlannerOptions planner;
  PlanResult plan;  // levels 0 … J
  std::vector<LevelAccuracy> table;
  FlooredDesirability global;  // ẑ_l, v̂_l of the global plan at level l
  std::vector<std::string> figures;

  // Phases (iv) and (v).
  std::unique_ptr<SingleIntegrator> dynamics;
  ChainOptions chain_options;
  std::unique_ptr<PassiveTransitionModel> passive;
  PlanResult plan_l;  // the global plan as a sweep stopped at level l (the local planner's input)
  std::unique_ptr<LocalPlanner> local;
  LocalPlanResult local_start;  // Algorithm 3 at the start
  std::vector<int> path_rooms;  // rooms from the start room to the goal room
  nlohmann::json local_report = nlohmann::json::object();
  Eigen::VectorXd error_before, error_after;  // |v − v̂ − c| before and after local planning
  struct PolicyRuns {
    std::string name;
    ClosedLoopResult result;
  };
  std::vector<PolicyRuns> closed_loop;         // config.collision, config.noise_scale
  std::vector<PolicyRuns> strict_closed_loop;  // CollisionPolicy::fail, strict_noise_scale
};

// Runs one stage under the progress line and records its wall time.
template <class F>
void stage(FractalRun& run, Progress& progress, const std::string& name, const std::string& detail,
           F&& body) {
  run.timings[name] = run_stage(progress, name, detail, std::forward<F>(body));
}

void build_world(FractalRun& run) {
  FractalOptions o;
  o.depth = run.config.depth;
  o.samples_per_room = run.config.samples_per_room;
  o.seed = run.config.seed;
  run.fractal = make_fractal_world(o);
}

void build_chain(FractalRun& run) {
  ChainOptions& o = run.chain_options;
  o.h = run.config.h;
  o.mahalanobis_radius = run.config.radius;
  o.threads = run.common.threads;
  o.kde.threads = run.common.threads;
  run.dynamics = std::make_unique<SingleIntegrator>(2, run.config.sigma);
  run.chain = build_markov_chain(run.world().states, *run.dynamics, &run.world().world, o);
  // Room labels, figures and values.csv index the chain's states by the world's samples.
  DWPLAN_DEMAND(run.chain.states.rows() == run.world().states.rows(),
                "the chain has " << run.chain.states.rows() << " states for "
                                 << run.world().states.rows() << " samples");
}

void build_tree(FractalRun& run) {
  TreeOptions o;
  o.precision = run.config.eps;
  o.engine = kernels::qr_engine_from_string(run.config.engine);
  o.threads = run.common.threads;
  if (!run.tree_files.load.empty()) {
    const std::string& path = run.tree_files.load;
    run.tree = load_tree_for(path, run.chain.P);  // InputError: missing, corrupt, other chain
    const TreeOptions& t = run.tree.options();
    DWPLAN_REQUIRE(t.precision == o.precision && t.engine == o.engine,
                   "--tree " << path << ": the tree was built with eps " << t.precision
                             << " and engine " << kernels::to_string(t.engine)
                             << ", this run asks for eps " << o.precision << " and engine "
                             << kernels::to_string(o.engine));
  } else {
    const Eigen::MatrixXd coordinates = run.chain.states;
    run.tree = DiffusionWaveletTree::build(run.chain.P, o, &coordinates);
  }
  if (!run.tree_files.save.empty()) save_tree(run.tree, run.tree_files.save);

  const int J = run.tree.levels();
  DWPLAN_REQUIRE(run.config.level <= J, "level = " << run.config.level
                                                   << " is out of range: the tree has levels 0 … "
                                                   << J);
  for (int j : run.config.figure_levels)
    DWPLAN_REQUIRE(
        j <= J, "figure_levels: level " << j << " is out of range: the tree has levels 0 … " << J);

  // Room and group levels (paper Fig. 2): the first level with |X_j| ≤ 2 × rooms (groups).
  run.stationary = stationary_distribution(run.chain.P);
  run.room_level = first_level_at_most(run.tree, 2 * run.world().room_count());
  run.group_level = first_level_at_most(run.tree, 2 * std::max(1, run.world().group_count()));
  const auto report = [&](int j, const std::vector<int>& labels) {
    const LocalizationReport r =
        localization(run.tree.scaling_functions(j), labels, run.stationary);
    return nlohmann::json{{"level", j},
                          {"functions", r.functions},
                          {"in_span", r.in_span},
                          {"median_concentration", r.median_concentration}};
  };
  if (run.room_level >= 0) run.localization["rooms"] = report(run.room_level, run.world().room);
  if (run.group_level >= 0) run.localization["groups"] = report(run.group_level, run.world().group);
}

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

// |v − v̂ − c| with c the mean offset over all states (v is defined up to a constant).
Eigen::VectorXd offset_error(const Eigen::VectorXd& v, const Eigen::VectorXd& v_hat) {
  const Eigen::VectorXd d = v - v_hat;
  return (d.array() - d.mean()).abs();
}

// Phase (iv): Algorithm 3 with the robot at the centre of the start room (paper Fig. 5).
void plan_local(FractalRun& run) {
  const FractalWorld& w = run.world();
  run.passive = std::make_unique<PassiveTransitionModel>(run.chain, *run.dynamics, &w.world,
                                                         run.chain_options);
  PlannerOptions o = run.planner;
  o.level = run.config.level;
  o.cold_start_reference = false;
  run.plan_l = plan_multiscale(run.tree, run.chain.P, run.task, o);
  LocalPlanOptions lo;
  lo.k_lp = run.config.k_lp;
  lo.tolerance = run.config.tolerance;
  lo.z_floor = run.planner.z_floor;
  lo.threads = run.common.threads;
  const Eigen::VectorXd x_cur = w.start;
  const Eigen::SparseVector<double> p_passive = (*run.passive)(x_cur);
  const Eigen::VectorXd& v_before = run.plan_l.v;
  run.path_rooms = w.rooms_on_the_way();
  Eigen::VectorXd on_the_way = Eigen::VectorXd::Zero(run.chain.states.rows());
  for (Eigen::Index n = 0; n < on_the_way.size(); ++n)
    if (std::find(run.path_rooms.begin(), run.path_rooms.end(), w.room[n]) != run.path_rooms.end())
      on_the_way[n] = 1;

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
      {"lambda_exact", run.exact.lambda},
      {"rms_v_error", run.config.stationary_share > 0 ? value_errors(run.v, ref.v).rms : -1.0},
      {"seconds", ref.form_seconds + ref.solve_seconds}};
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

// The column of Φ_j most concentrated on label `target` (Σ_{label n = target} φ(n)² / ‖φ‖²),
// skipping `exclude`; sign fixed so that the largest-magnitude entry is positive.
std::pair<int, double> most_concentrated(const SparseMatrixD& phi, const std::vector<int>& labels,
                                         int target, int exclude) {
  int best = -1;
  double best_share = -1;
  for (Eigen::Index k = 0; k < phi.cols(); ++k) {
    if (k == exclude) continue;
    double inside = 0, total = 0;
    for (SparseMatrixD::InnerIterator it(phi, k); it; ++it) {
      total += it.value() * it.value();
      if (labels[it.row()] == target) inside += it.value() * it.value();
    }
    const double share = total > 0 ? inside / total : 0;
    if (share > best_share) {
      best_share = share;
      best = static_cast<int>(k);
    }
  }
  return {best, best_share};
}

Eigen::VectorXd column(const SparseMatrixD& phi, int k) {
  Eigen::VectorXd c = Eigen::VectorXd(phi.col(k));
  Eigen::Index at = 0;
  c.cwiseAbs().maxCoeff(&at);
  if (c[at] < 0) c = -c;
  return c;
}

std::vector<StateFunction> scaling_function_panels(const FractalRun& run) {
  std::vector<StateFunction> panels;
  const auto add_level = [&](int j, const std::vector<int>& labels, int start_label, int goal_label,
                             const char* what) {
    if (j < 0) return;
    const SparseMatrixD& phi = run.tree.scaling_functions(j);
    const auto a = most_concentrated(phi, labels, start_label, -1);
    const auto b = most_concentrated(phi, labels, goal_label, a.first);
    for (const auto& [k, share, where] :
         {std::tuple{a.first, a.second, "start"}, std::tuple{b.first, b.second, "goal"}}) {
      if (k < 0) continue;
      std::ostringstream title;
      title << "level " << j << " (" << what << " level), phi_" << k << ": " << where << " " << what
            << " (" << std::fixed << std::setprecision(0) << 100 * share << "% of mass)";
      panels.push_back({title.str(), column(phi, k)});
    }
  };
  const int start_room = run.world().start_room, goal_room = run.world().goal_room;
  add_level(run.room_level, run.world().room, start_room, goal_room, "room");
  add_level(run.group_level, run.world().group, start_room / 5, goal_room / 5, "group");
  return panels;
}

void write_figures(FractalRun& run) {
  const plot::ImageFormat format = plot::parse_image_format(run.config.format);
  const auto save = [&](const plot::Figure& f, const std::string& stem) {
    const std::string name = stem + "." + plot::extension(format);
    plot::save_figure(f, *run.out, name);
    run.figures.push_back(name);
  };
  const WorldView view = make_world_view(run.world());
  save(plot_world(view), "world");
  save(plot_state_map(view, run.task.q, "cost q(x)", "q"), "cost");

  std::vector<StateFunction> v_hat;
  for (int j : run.config.figure_levels)
    v_hat.push_back({"v_hat_" + std::to_string(j) + " = -log(Phi_" + std::to_string(j) + " w_" +
                         std::to_string(j) + "), " + std::to_string(run.tree.dim(j)) + " bases",
                     v_hat_at(run, j)});
  save(plot_cost_and_values(view, run.task.q, run.v, v_hat), "values");

  const std::vector<StateFunction> phi = scaling_function_panels(run);
  if (!phi.empty()) save(plot_scaling_functions(view, phi, 2), "scaling_functions");

  std::vector<LevelPoint> points;
  for (const LevelAccuracy& a : run.table)
    points.push_back(
        {a.level, a.dim, a.rms_v, a.method == "dense" ? -1 : a.iterations, a.cold_iterations});
  save(plot_level_accuracy(points), "levels");

  // Fig. 5: |v − v̂_l| before and after local planning, the rooms on the way highlighted.
  std::vector<plot::Rect> highlight;
  for (int r : run.path_rooms) {
    const Box& b = run.world().rooms[r];
    highlight.push_back({b.lo[0], b.lo[1], b.hi[0], b.hi[1]});
  }
  save(plot_error_before_after(view, run.error_before, run.error_after, highlight),
       "local_planning");

  // Closed-loop trajectories: the first three runs of each policy.
  std::vector<TrajectoryPath> paths;
  for (const FractalRun::PolicyRuns& p : run.closed_loop) {
    const int shown = std::min<int>(3, static_cast<int>(p.result.runs.size()));
    for (int i = 0; i < shown; ++i) {
      const ClosedLoopRun& r = p.result.runs[i];
      TrajectoryPath path;
      path.policy = p.name;
      path.reached_goal = r.outcome == ClosedLoopOutcome::goal;
      path.collided = r.outcome == ClosedLoopOutcome::collision;
      for (Eigen::Index k = 0; k < r.trajectory.rows(); ++k)
        path.points.emplace_back(r.trajectory(k, 0), r.trajectory(k, 1));
      if (path.points.empty()) path.points.emplace_back(run.world().start);
      paths.push_back(std::move(path));
    }
  }
  save(plot_trajectories(view, paths, run.world().start, run.world().goal_center,
                         run.world().options.goal_radius),
       "trajectories");
}

void write_values_csv(const FractalRun& run) {
  std::vector<int> levels = {run.config.level};
  for (int j : run.config.figure_levels)
    if (std::find(levels.begin(), levels.end(), j) == levels.end()) levels.push_back(j);
  std::vector<Eigen::VectorXd> columns;
  for (int j : levels) columns.push_back(v_hat_at(run, j));
  run.out->write("values.csv", [&](std::ostream& s) {
    s << "x,y,room,group,q,v";
    for (int j : levels) s << ",v_hat_" << j;
    s << '\n' << std::setprecision(17);
    for (Eigen::Index n = 0; n < run.chain.states.rows(); ++n) {
      s << run.chain.states(n, 0) << ',' << run.chain.states(n, 1) << ',' << run.world().room[n]
        << ',' << run.world().group[n] << ',' << run.task.q[n] << ',' << run.v[n];
      for (const Eigen::VectorXd& c : columns) s << ',' << c[n];
      s << '\n';
    }
  });
}

nlohmann::json summary_json(const FractalRun& run) {
  const nlohmann::json rows = to_json(run.table);
  nlohmann::json dims = nlohmann::json::array();
  for (int j = 0; j <= run.tree.levels(); ++j) dims.push_back(run.tree.dim(j));
  const TreeSummary& ts = run.tree.summary();
  const int l = run.config.level;
  const auto at_it = std::find_if(run.table.begin(), run.table.end(),
                                  [&](const LevelAccuracy& a) { return a.level == l; });
  DWPLAN_DEMAND(at_it != run.table.end(), "level " << l << " missing from the accuracy table");
  const LevelAccuracy& at_l = *at_it;
  return {
      {"command", "fractal"},
      {"parameters", run.config.to_json()},
      {"threads", run.common.threads},
      {"world",
       {{"depth", run.config.depth},
        {"rooms", run.world().room_count()},
        {"states", run.world().states.rows()},
        {"start_room", run.world().start_room},
        {"goal_room", run.world().goal_room},
        {"start", {run.world().start.x(), run.world().start.y()}},
        {"goal", {run.world().goal_center.x(), run.world().goal_center.y()}}}},
      {"chain", to_json(run.chain.summary)},
      {"tree",
       {{"levels", run.tree.levels()},
        {"dims", dims},
        {"engine", ts.engine},
        {"precision", ts.precision},
        {"stop_reason", ts.stop_reason},
        {"max_precision_error", ts.max_precision_error},
        {"max_orthonormality_error", ts.max_orthonormality_error},
        {"total_nnz", ts.total_nnz},
        {"seconds", ts.seconds},
        {"loaded_from", run.tree_files.load.empty() ? nlohmann::json(nullptr)
                                                    : nlohmann::json(run.tree_files.load)},
        {"room_level", run.room_level},
        {"group_level", run.group_level},
        {"localization", run.localization}}},
      {"exact",
       {{"solver", to_string(run.exact_solver)},
        {"status", to_string(run.exact.status)},
        {"lambda", run.exact.lambda},
        {"average_cost", average_cost(run.exact.lambda, run.task.h)},
        {"residual", run.exact.residual},
        {"seconds", run.exact.seconds},
        {"v_range", run.v.maxCoeff() - run.v.minCoeff()}}},
      {"global_plan",
       {{"level", l},
        {"bases", run.tree.dim(l)},
        {"status", to_string(run.plan.status)},
        {"message", run.plan.message},
        {"lambda", run.plan.at(l).lambda},
        {"rms_v_error", at_l.rms_v},
        {"max_v_error", at_l.max_v},
        {"mean_kl", at_l.mean_kl},
        {"nonpositive", run.global.nonpositive},
        {"floored", run.global.floored},
        {"completed", run.global.completed},
        {"nonpositive_policy", to_string(run.planner.nonpositive_policy)},
        {"sweep_seconds", run.plan.seconds},
        {"total_matvecs", run.plan.total_matvecs},
        {"total_cold_matvecs", run.plan.total_cold_matvecs}}},
      {"levels", rows},
      {"local_planning", run.local_report},
      {"closed_loop", closed_loop_json(run)},
      {"figures", run.figures},
      {"seconds", run.timings},
      {"wall_seconds", elapsed_seconds()},
  };
}

void print_report(const FractalRun& run) {
  const int l = run.config.level;
  std::cout << std::setprecision(4);
  std::cout << "fractal: depth " << run.config.depth << ", " << run.world().room_count()
            << " rooms, " << run.world().states.rows() << " states, P nnz " << run.chain.summary.nnz
            << "\n";
  std::cout << "  tree: " << run.tree.levels() << " levels, room level " << run.room_level
            << ", group level " << run.group_level << " (" << run.timings["tree"].get<double>()
            << " s)\n";
  std::cout << "  exact: lambda " << std::setprecision(10) << run.exact.lambda << " ("
            << to_string(run.exact_solver) << ", residual " << std::setprecision(3)
            << run.exact.residual << "), v range " << run.v.maxCoeff() - run.v.minCoeff() << "\n";
  std::cout << " level    dim   rms v err  nonpos  method  warm it  cold it\n";
  for (const LevelAccuracy& a : run.table) {
    std::cout << std::setw(6) << a.level << std::setw(7) << a.dim << std::setw(12) << a.rms_v
              << std::setw(8) << a.nonpositive << std::setw(8) << a.method << std::setw(9)
              << a.iterations << std::setw(9) << a.cold_iterations
              << (a.level == l ? "   <- global plan level l" : "") << "\n";
  }
  for (const char* method : {"augmented_wavelets", "bellman_region", "stationary_refined_region"}) {
    const nlohmann::json& lp = run.local_report[method];
    std::cout << std::setprecision(3) << "  local planning (" << method << "): +"
              << lp["wavelets_added"].get<std::int64_t>() << " wavelets, "
              << lp["region_states"].get<std::int64_t>()
              << " region states; occupancy-weighted |v - v_hat| "
              << lp["occupancy_weighted_error"]["before"].get<double>() << " -> "
              << lp["occupancy_weighted_error"]["after"].get<double>() << ", rooms on the way "
              << lp["on_the_way_error"]["before"].get<double>() << " -> "
              << lp["on_the_way_error"]["after"].get<double>() << " (next rooms "
              << lp["next_on_the_way_error"]["before"].get<double>() << " -> "
              << lp["next_on_the_way_error"]["after"].get<double>() << ")\n";
  }
  const auto print_runs = [](const std::vector<FractalRun::PolicyRuns>& runs,
                             const std::string& rule) {
    for (const FractalRun::PolicyRuns& p : runs) {
      const ClosedLoopStats& st = p.result.stats;
      std::cout << "  closed loop (" << rule << "), " << std::setw(16) << std::left << p.name
                << std::right << ": success " << st.successes << "/" << st.runs << ", collisions "
                << st.collisions << ", mean time " << st.mean_time << " s, mean cost "
                << st.mean_cost << "\n";
    }
  };
  std::ostringstream rule, strict_rule;
  rule << run.config.collision << ", noise x" << run.config.noise_scale;
  strict_rule << "fail, noise x" << run.config.strict_noise_scale;
  print_runs(run.closed_loop, rule.str());
  print_runs(run.strict_closed_loop, strict_rule.str());
  std::cout << "  wrote " << run.common.out << "/{";
  for (const std::string& f : run.figures) std::cout << f << ", ";
  std::cout << "values.csv, summary.json} in " << std::setprecision(4) << elapsed_seconds()
            << " s\n";
}

void run_fractal(const CommonOptions& common, const FractalConfig& config,
                 const TreeFiles& tree_files) {
  FractalRun run;
  run.config = config;
  run.common = common;
  run.tree_files = tree_files;
  run.out = std::make_unique<OutputDirectory>(common.out);  // fail before the long stages

  // Weights: rough shares of the depth-2 run time (tree ≈ 70 s of ≈ 100 s).
  Progress progress({{"world", 0.5},
                     {"chain", 5},
                     {"tree", 65},
                     {"reference", 1},
                     {"plan", 20},
                     {"local", 2},
                     {"control", 30},
                     {"figures", 4},
                     {"summary", 0.5}},
                    common.quiet);
  stage(run, progress, "world", "fractal rooms, depth " + std::to_string(config.depth),
        [&] { build_world(run); });
  stage(run, progress, "chain", std::to_string(run.world().states.rows()) + " states",
        [&] { build_chain(run); });
  std::ostringstream eps;
  eps << "diffusion wavelets, eps " << config.eps;
  if (!tree_files.load.empty()) eps << " (loading " << tree_files.load << ")";
  stage(run, progress, "tree", eps.str(), [&] { build_tree(run); });
  stage(run, progress, "reference", "exact solution", [&] { solve_reference(run); });
  stage(run, progress, "plan", "levels " + std::to_string(run.tree.levels()) + " to 0",
        [&] { plan_global(run); });
  stage(run, progress, "local", "Algorithm 3 at the start room", [&] { plan_local(run); });
  stage(run, progress, "control",
        std::to_string(config.runs) + " closed-loop runs x 3 policies" +
            (config.strict_noise_scale > 0 ? " x 2 wall rules" : ""),
        [&] { run_closed_loop(run); });
  stage(run, progress, "figures", config.format, [&] { write_figures(run); });
  stage(run, progress, "summary", "", [&] {
    write_values_csv(run);
    run.out->write_text("summary.json", summary_json(run).dump(2) + "\n");
  });
  if (!common.quiet) print_report(run);
}

}  // namespace

void add_fractal_command(CLI::App& app) {
  auto common = std::make_shared<CommonOptions>();
  CLI::App* command = app.add_subcommand(
      "fractal",
      "The paper's fractal example end to end (Section VI-A): world, chain, tree, global plan "
      "against the exact solution, figures (Figs. 2-4) and DIR/summary.json");
  add_common_options(*command, *common);
  auto binding = std::make_shared<FractalOptionBinding>(*command);
  auto tree_files = std::make_shared<TreeFiles>();
  command->add_option("--tree", tree_files->load,
                      "Load the diffusion wavelet tree from FILE (written by --save-tree or "
                      "`dwplan tree`) instead of building it; it must belong to this run's chain, "
                      "eps and engine");
  command->add_option("--save-tree", tree_files->save,
                      "Also save the diffusion wavelet tree to FILE (for --tree)");
  command->callback(
      [common, binding, tree_files] { run_fractal(*common, binding->resolve(), *tree_files); });
}

}  // namespace dwplan::cli
