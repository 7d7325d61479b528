// `dwplan quadrotor`: the quadrotor example of the paper (Section VI-B, Fig. 7) end to end.
// Stages (each timed, shown by the progress line):
//   axes      the reduced model's two axes: 20 × 10 grids, chains P̄, P̃ and wavelet trees
//             (reduced_quadrotor.hpp)
//   plan      per task (quadrotor_tasks.hpp) and level: level 0 = full resolution (the
//             Kronecker operator Q (P̄ ⊗ P̃), Arnoldi, tolerance 1e-10, through plan_kronecker
//             with J = 0), level 4 = Algorithm 2 on the Kronecker bases Φ̄_4 ⊗ Φ̃_4, then (with
//             the default --nonpositive-policy bellman_completion) the matrix-free Bellman
//             completion of ẑ_4 = Φ_4 w_4 (kronecker_completion.hpp) on F = {ẑ_4 < r · max ẑ_4},
//             r = --refine-below (default 0.1; 0 = only the entries below the floor 1e-12).
//             Why r = 0.1: the level-4 projection's absolute error is ~0.1 max ẑ (measured on
//             task 1: ẑ_4 = 0.12 where the full-resolution z = 5e-5, v errors of ±7 where
//             v < 10), so only its high-desirability core near the goal is trustworthy; that
//             core (8–11 % of the 40,000 states) is kept as boundary values, and the rest
//             (89–92 %) is re-solved at full resolution with λ̂_4 (BiCGSTAB, 9–17 iterations,
//             0.01–0.05 s). Measured closed-loop successes of 50 runs, task 1 / task 2, seeds
//             1 and 2: r = 0 (floor only) 44, 37 / 20, 20; r = 0.03 47, 47 / 41, 41;
//             r = 0.05 47, 49 / 48, 45; r = 0.1 50, 50 / 50, 48; r = 0.2 and 0.3 50, 50 /
//             50, 50 (mean times at r = 0.1: 9.3 / 7.0 s, at r = 0.3: 6.9 / 5.5 s; level 0:
//             6.2 / 4.8 s). Re-solving only the obstacle, leaving and nonpositive states
//             (59–61 %) gave 50 / 25; adding the goal region to F makes λ̂_4 (10–12 % below λ)
//             smaller than the Perron root of Q_F P_FF, after which the completion is no
//             longer positive and the runs fail (0 / 0).
//             --basis localized: levels l > 0 on localized axis trees (LocalizedTree of each
//             axis chain, default options, the axis states as coordinates) with the Galerkin
//             pencil (plan_kronecker_galerkin, kronecker_galerkin_planner.hpp); level 0 is the
//             same full-resolution solve for both bases.
//   control   per task and level, --runs seeded closed-loop runs of the 12-D quadrotor under
//             the receding-horizon outer loop (quadrotor_outer_loop.hpp)
//   figures   DIR/task<T>_level<L>.png (Fig. 7; quadrotor_figures.hpp)
//   summary   DIR/summary.json last (its presence marks a finished run)
#include <algorithm>
#include <cmath>
#include <iomanip>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "cli_common.hpp"
#include "dwplan/error.hpp"
#include "dwplan/io/atomic_output.hpp"
#include "dwplan/planning/desirability_policy.hpp"
#include "dwplan/planning/task.hpp"
#include "dwplan/quadrotor/kronecker_completion.hpp"
#include "dwplan/quadrotor/kronecker_galerkin_planner.hpp"
#include "dwplan/quadrotor/kronecker_planner.hpp"
#include "dwplan/quadrotor/quadrotor_outer_loop.hpp"
#include "dwplan/quadrotor/quadrotor_tasks.hpp"
#include "dwplan/quadrotor/reduced_quadrotor.hpp"
#include "dwplan/tree/localized_tree.hpp"
#include "memory_estimate.hpp"
#include "plot/plot.hpp"
#include "progress.hpp"
#include "quadrotor_figures.hpp"

namespace dwplan::cli {
namespace {

struct QuadrotorConfig {
  int runs = 50;
  std::uint64_t seed = 1;
  std::vector<int> tasks = {1, 2};
  std::vector<int> levels = {0, 4};
  int shown = 10;  // trajectories per figure
  QuadrotorLoopOptions loop;
  QuadrotorTaskCosts costs;
  std::string format = "png";
  std::string nonpositive = "bellman_completion";
  double refine_below = 0.1;  // level > 0: re-solve ẑ_l < refine_below · max ẑ_l (0 = off)
  std::string basis = "orthonormal";  // levels > 0: "orthonormal" or "localized" axis trees
  double localized_precision = LocalizedTreeOptions().precision;  // --basis localized: ε

  void validate() const {
    DWPLAN_REQUIRE(runs >= 1, "--runs = " << runs << " must be >= 1");
    DWPLAN_REQUIRE(shown >= 0, "--shown = " << shown << " must be >= 0");
    DWPLAN_REQUIRE(!tasks.empty() && !levels.empty(), "--tasks and --levels must not be empty");
    for (int t : tasks) DWPLAN_REQUIRE(t == 1 || t == 2, "--tasks: " << t << " must be 1 or 2");
    for (int l : levels) DWPLAN_REQUIRE(l >= 0, "--levels: " << l << " must be >= 0");
    costs.validate();
    plot::parse_image_format(format);
    parse_nonpositive_policy(nonpositive.c_str());
    DWPLAN_REQUIRE(basis == "orthonormal" || basis == "localized",
                   "--basis = " << basis << " must be orthonormal or localized");
    LocalizedTreeOptions lo;
    lo.precision = localized_precision;
    lo.validate();
    DWPLAN_REQUIRE(std::isfinite(refine_below) && refine_below >= 0 && refine_below < 1,
                   "--refine-below = " << refine_below << " must be in [0, 1)");
    loop.validate(ReducedAxisOptions::default_chain().h);  // before the long stages
  }
};

struct LevelOutcome {
  int level = 0;
  PlanResult plan;
  Eigen::VectorXd z;  // the desirability the closed loop uses (plan.z or its completion)
  std::int64_t nonpositive = 0, floored = 0, completed = 0;
  double completion_seconds = 0;
  KroneckerCompletion completion;  // how the Bellman completion went (level > 0)
  std::int64_t bases = 0;
  QuadrotorLoopResult loop;
  std::string figure;
};

struct TaskOutcome {
  int which = 0;
  QuadrotorTask task;
  std::vector<LevelOutcome> levels;
};

struct QuadrotorRunState {
  QuadrotorConfig config;
  CommonOptions common;
  std::unique_ptr<OutputDirectory> out;
  nlohmann::json timings = nlohmann::json::object();
  ReducedAxisOptions axis_options;
  ReducedAxis x_axis, y_axis;
  LocalizedTree x_localized, y_localized;  // --basis localized only
  std::unique_ptr<QuadrotorOuterLoop> loop;
  std::vector<TaskOutcome> tasks;
  std::vector<std::string> figures;
};

template <class F>
void stage(QuadrotorRunState& run, Progress& progress, const std::string& name,
           const std::string& detail, F&& body) {
  run.timings[name] = run_stage(progress, name, detail, std::forward<F>(body));
}

void build_axes(QuadrotorRunState& run) {
  run.axis_options.chain.threads = run.common.threads;
  run.axis_options.tree.threads = run.common.threads;
  run.x_axis = build_reduced_axis(QuadrotorAxis::x, run.axis_options);
  run.y_axis = build_reduced_axis(QuadrotorAxis::y, run.axis_options);
  int levels = std::min(run.x_axis.tree.levels(), run.y_axis.tree.levels());
  if (run.config.basis == "localized") {
    LocalizedTreeOptions lo;
    lo.precision = run.config.localized_precision;
    lo.threads = run.common.threads;
    const Eigen::MatrixXd cx = run.x_axis.chain.states, cy = run.y_axis.chain.states;
    run.x_localized = LocalizedTree::build(run.x_axis.chain.P, lo, &cx);
    run.y_localized = LocalizedTree::build(run.y_axis.chain.P, lo, &cy);
    levels = std::min(run.x_localized.levels(), run.y_localized.levels());
  }
  for (int l : run.config.levels)
    DWPLAN_REQUIRE(l <= levels,
                   "--levels: " << l << " is out of range: the trees have levels 0 … " << levels);
  QuadrotorLoopOptions o = run.config.loop;
  o.threads = run.common.threads;
  run.loop = std::make_unique<QuadrotorOuterLoop>(run.x_axis, run.y_axis, run.axis_options, o);
}

// Level 0: full resolution (Arnoldi on Q (P̄ ⊗ P̃)); level l ≥ 1: Algorithm 2 from the coarsest
// common level down to l.
std::vector<LocalizedKroneckerSubspace> localized_subspaces(const QuadrotorRunState& run) {
  return {{run.x_axis.chain.P, run.x_localized}, {run.y_axis.chain.P, run.y_localized}};
}

bool localized_level(const QuadrotorRunState& run, int level) {
  return level > 0 && run.config.basis == "localized";
}

std::int64_t level_bases(const QuadrotorRunState& run, int level) {
  if (run.config.basis == "localized")
    return static_cast<std::int64_t>(run.x_localized.dim(level)) * run.y_localized.dim(level);
  return static_cast<std::int64_t>(run.x_axis.tree.dim(level)) * run.y_axis.tree.dim(level);
}

PlanResult plan_level(const QuadrotorRunState& run, const Task& task, int level) {
  if (localized_level(run, level)) {
    KroneckerGalerkinOptions go;
    go.level = level;
    go.threads = run.common.threads;
    return plan_kronecker_galerkin(localized_subspaces(run), task, go);
  }
  KroneckerPlannerOptions po;
  po.level = level;
  po.threads = run.common.threads;
  if (level == 0) {
    po.coarsest = 0;
    po.solver = LevelSolver::arnoldi;
    po.tolerance = 1e-10;
  }
  return plan_kronecker(run.x_axis.chain.P, run.x_axis.tree, run.y_axis.chain.P, run.y_axis.tree,
                        task, po);
}

void plan_tasks(QuadrotorRunState& run) {
  for (int which : run.config.tasks) {
    TaskOutcome t;
    t.which = which;
    t.task = make_quadrotor_task(quadrotor_scenario(which), run.config.costs, run.loop->states(),
                                 run.loop->h(), run.loop->arena_half_width());
    for (int level : run.config.levels) {
      LevelOutcome l;
      l.level = level;
      l.plan = plan_level(run, t.task.task, level);
      l.bases = level_bases(run, level);
      l.z = l.plan.z;
      l.nonpositive = l.plan.nonpositive;
      l.floored = l.plan.floored;
      if (level > 0 && run.config.nonpositive == "bellman_completion" &&
          (l.plan.nonpositive > 0 || run.config.refine_below > 0)) {
        // The project's default nonpositive policy (desirability_policy.hpp), which the
        // Kronecker planner leaves out: entries of ẑ_l = Φ_l w_l below the floor — and, with
        // --refine-below r > 0, every entry below r · max ẑ_l — re-solved from the linear
        // Bellman equation with the others fixed, matrix-free on P̄ ⊗ P̃
        // (kronecker_completion.hpp; the header of this file says why r = 0.1).
        const Eigen::VectorXd raw = kronecker_apply(
            localized_level(run, level) ? kronecker_localized_basis(localized_subspaces(run), level)
                                        : kronecker_basis(run.x_axis.tree, run.y_axis.tree, level),
            l.plan.levels.front().w, run.common.threads);
        KroneckerCompletionOptions co;
        co.z_floor = KroneckerPlannerOptions().z_floor;
        co.threads = run.common.threads;
        co.resolve_below = run.config.refine_below;
        l.completion = complete_desirability_kronecker(
            {KroneckerFactor(run.x_axis.chain.P), KroneckerFactor(run.y_axis.chain.P)},
            t.task.task.weights(), l.plan.lambda, raw, {}, co);
        const FlooredDesirability& f = l.completion.desirability;
        l.z = f.z;
        l.nonpositive = f.nonpositive;
        l.floored = f.floored;
        l.completed = f.completed;
        l.completion_seconds = l.completion.seconds;
        if (l.completion.status != EigenStatus::converged)
          std::cerr << "dwplan quadrotor: warning: task " << which << " level " << level
                    << " Bellman completion is " << to_string(l.completion.status) << ": "
                    << l.completion.message << "\n";
      }
      if (l.plan.status != EigenStatus::converged)
        std::cerr << "dwplan quadrotor: warning: task " << which << " level " << level
                  << " plan is " << to_string(l.plan.status) << ": " << l.plan.message << "\n";
      t.levels.push_back(std::move(l));
    }
    run.tasks.push_back(std::move(t));
  }
}

void run_closed_loops(QuadrotorRunState& run) {
  for (TaskOutcome& t : run.tasks)
    for (LevelOutcome& l : t.levels) {
      const KroneckerOptimalPropagator policy = run.loop->propagator(l.z);
      l.loop = run.loop->run_many(policy, t.task.scenario, run.config.runs, run.config.seed);
    }
}

PlanarOutline outline(const PlanarRegion& r) {
  PlanarOutline o;
  o.disk = r.shape == PlanarRegion::Shape::disk;
  o.lo = r.lo;
  o.hi = r.hi;
  o.center = r.center;
  o.radius = r.radius;
  return o;
}

void write_figures(QuadrotorRunState& run) {
  const plot::ImageFormat format = plot::parse_image_format(run.config.format);
  const int np = run.axis_options.positions;
  const double w = run.axis_options.position_half_width;
  const double cell = 2 * w / (np - 1);
  for (TaskOutcome& t : run.tasks)
    for (LevelOutcome& l : t.levels) {
      QuadrotorFigureData d;
      const QuadrotorLoopStats& s = l.loop.stats;
      std::ostringstream title;
      title << "Task " << t.which << " (" << t.task.scenario.name.substr(8) << "), level "
            << l.level << " (" << l.bases << " bases";
      if (l.completion.solved > 0) title << ", " << l.completion.solved << " states re-solved";
      title << "): " << s.successes << "/" << s.runs << " reached the goal";
      d.title = title.str();
      for (int i = 0; i < np; ++i)
        for (int k = 0; k < np; ++k) {
          const Eigen::Vector2d p(-w + cell * i, -w + cell * k);
          d.grid_x.push_back(p.x());
          d.grid_y.push_back(p.y());
          d.cost.push_back(quadrotor_position_cost(t.task.scenario, t.task.costs, p));
        }
      d.cell = cell;
      d.half_width = w;
      for (const PlanarRegion& o : t.task.scenario.obstacles) d.obstacles.push_back(outline(o));
      d.goal = outline(t.task.scenario.goal);
      d.start = t.task.scenario.start;
      const int shown = std::min<int>(run.config.shown, static_cast<int>(l.loop.runs.size()));
      for (int r = 0; r < shown; ++r) {
        const QuadrotorRun& qr = l.loop.runs[static_cast<std::size_t>(r)];
        PlanarTrajectory pt;
        pt.outcome = to_string(qr.outcome);
        for (Eigen::Index k = 0; k < qr.trajectory.rows(); ++k)
          pt.points.emplace_back(qr.trajectory(k, 1), qr.trajectory(k, 2));
        if (pt.points.empty()) pt.points.push_back(t.task.scenario.start);
        d.trajectories.push_back(std::move(pt));
      }
      l.figure = "task" + std::to_string(t.which) + "_level" + std::to_string(l.level) + "." +
                 plot::extension(format);
      plot::save_figure(plot_quadrotor_trajectories(d), *run.out, l.figure);
      run.figures.push_back(l.figure);
    }
}

nlohmann::json region_json(const PlanarRegion& r) {
  if (r.shape == PlanarRegion::Shape::box)
    return {{"box", {{"lo", {r.lo.x(), r.lo.y()}}, {"hi", {r.hi.x(), r.hi.y()}}}}};
  return {{"disk", {{"center", {r.center.x(), r.center.y()}}, {"radius", r.radius}}}};
}

nlohmann::json summary_json(const QuadrotorRunState& run) {
  const QuadrotorLoopOptions& o = run.loop->options();
  nlohmann::json tasks = nlohmann::json::object();
  for (const TaskOutcome& t : run.tasks) {
    nlohmann::json obstacles = nlohmann::json::array();
    for (const PlanarRegion& r : t.task.scenario.obstacles) obstacles.push_back(region_json(r));
    nlohmann::json levels = nlohmann::json::object();
    for (const LevelOutcome& l : t.levels) {
      const QuadrotorLoopStats& s = l.loop.stats;
      levels["level_" + std::to_string(l.level)] = {
          {"level", l.level},
          {"bases", l.bases},
          {"lambda", l.plan.lambda},
          {"average_cost", average_cost(l.plan.lambda, t.task.task.h)},
          {"plan_status", to_string(l.plan.status)},
          {"plan_method", l.plan.levels.empty() ? "" : l.plan.levels.front().method},
          {"plan_seconds", l.plan.seconds},
          {"nonpositive_policy", l.level > 0 ? run.config.nonpositive : "none"},
          {"nonpositive", l.nonpositive},
          {"floored", l.floored},
          {"completed", l.completed},
          {"completion_seconds", l.completion_seconds},
          {"completion_status", to_string(l.completion.status)},
          {"completion_method", l.completion.method},
          {"completion_iterations", l.completion.iterations},
          {"completion_residual", l.completion.residual},
          {"refined_states", l.completion.solved},
          {"refined_share", static_cast<double>(l.completion.solved) /
                                static_cast<double>(std::max<Eigen::Index>(l.z.size(), 1))},
          {"plan_total_seconds", l.plan.seconds + l.completion_seconds},
          {"runs", s.runs},
          {"success_rate", s.success_rate},
          {"successes", s.successes},
          {"obstacle", s.obstacles},
          {"left_arena", s.left_arena},
          {"timeout", s.timeouts},
          {"planning_failed", s.planning_failures},
          {"mean_time", s.mean_time},
          {"std_time", s.std_time},
          {"mean_path_length", s.mean_path_length},
          {"std_path_length", s.std_path_length},
          {"mean_replans", s.mean_replans},
          {"closed_loop_seconds", l.loop.seconds},
          {"figure", l.figure}};
    }
    const QuadrotorTaskCosts& c = t.task.costs;
    tasks["task" + std::to_string(t.which)] = {
        {"name", t.task.scenario.name},
        {"start", {t.task.scenario.start.x(), t.task.scenario.start.y()}},
        {"goal", region_json(t.task.scenario.goal)},
        {"obstacles", obstacles},
        {"costs",
         {{"free", c.free},
          {"goal", c.goal},
          {"obstacle", c.obstacle},
          {"margin", c.margin},
          {"leaving", c.leaving},
          {"distance", c.distance},
          {"velocity", c.velocity}}},
        {"levels", levels}};
  }
  nlohmann::json dims = nlohmann::json::array();
  const int common = run.config.basis == "localized"
                         ? std::min(run.x_localized.levels(), run.y_localized.levels())
                         : std::min(run.x_axis.tree.levels(), run.y_axis.tree.levels());
  for (int j = 0; j <= common; ++j) dims.push_back(level_bases(run, j));
  const ReducedAxisOptions& a = run.axis_options;
  return {{"command", "quadrotor"},
          {"parameters",
           {{"runs", run.config.runs},
            {"seed", run.config.seed},
            {"k_rhc", o.rhc.k_rhc},
            {"tau", run.loop->tau()},
            {"replan_interval", o.replan_interval},
            {"command_step", o.command_step},
            {"max_tilt", o.max_tilt},
            {"time_limit", o.time_limit},
            {"altitude", o.altitude},
            {"noise_scale", o.noise_scale},
            {"nonpositive_policy", run.config.nonpositive},
            {"refine_below", run.config.refine_below},
            {"basis", run.config.basis},
            {"localized_precision", run.config.localized_precision},
            {"sigma_velocity", run.loop->sigma_velocity()},
            {"sim_dt", o.sim.dt}}},
          {"threads", run.common.threads},
          {"reduced_model",
           {{"positions", a.positions},
            {"velocities", a.velocities},
            {"position_half_width", a.position_half_width},
            {"velocity_half_width", a.velocity_half_width},
            {"sigma", a.sigma},
            {"h", a.chain.h},
            {"states", run.loop->states().rows()},
            {"tree_precision", a.tree.precision},
            {"bases_per_level", dims}}},
          {"tasks", tasks},
          {"figures", run.figures},
          {"seconds", run.timings},
          {"wall_seconds", elapsed_seconds()}};
}

void print_report(const QuadrotorRunState& run) {
  std::cout << "quadrotor: 4-D Kronecker chain of " << run.loop->states().rows()
            << " states, k_RHC " << run.loop->options().rhc.k_rhc << " (tau " << run.loop->tau()
            << " s), tau_r " << run.loop->options().replan_interval << " s, sigma_v "
            << std::setprecision(3) << run.loop->sigma_velocity() << "\n";
  std::cout << " task level  bases  success   mean time  mean path  plan s  compl s  re-solved"
               "  lambda\n";
  for (const TaskOutcome& t : run.tasks)
    for (const LevelOutcome& l : t.levels) {
      const QuadrotorLoopStats& s = l.loop.stats;
      std::cout << std::setw(5) << t.which << std::setw(6) << l.level << std::setw(7) << l.bases
                << std::setw(5) << s.successes << "/" << std::setw(3) << std::left << s.runs
                << std::right << std::fixed << std::setprecision(2) << std::setw(10) << s.mean_time
                << std::setw(11) << s.mean_path_length << std::setw(8) << l.plan.seconds
                << std::setw(9) << l.completion_seconds << std::setw(11) << l.completion.solved
                << std::defaultfloat << std::setprecision(6) << "  " << l.plan.lambda
                << "  (obstacle " << s.obstacles << ", left " << s.left_arena << ", timeout "
                << s.timeouts << ", failed " << s.planning_failures << ")\n";
    }
  std::cout << "  wrote " << run.common.out << "/{";
  for (const std::string& f : run.figures) std::cout << f << ", ";
  std::cout << "summary.json} in " << std::setprecision(4) << elapsed_seconds() << " s\n";
}

void run_quadrotor(const CommonOptions& common, const QuadrotorConfig& config) {
  config.validate();
  MemoryGuard guard("dwplan quadrotor", common.max_memory);  // before anything is created
  guard.check(quadrotor_memory());
  QuadrotorRunState run;
  run.config = config;
  run.common = common;
  run.out = std::make_unique<OutputDirectory>(common.out);
  const std::string n_plans = std::to_string(config.tasks.size() * config.levels.size());
  Progress progress({{"axes", 2}, {"plan", 10}, {"control", 30}, {"figures", 1}, {"summary", 0.1}},
                    common.quiet);
  stage(run, progress, "axes", "2 x 200 states, chains and trees", [&] { build_axes(run); });
  stage(run, progress, "plan", n_plans + " plans", [&] { plan_tasks(run); });
  stage(run, progress, "control", std::to_string(config.runs) + " runs x " + n_plans,
        [&] { run_closed_loops(run); });
  stage(run, progress, "figures", config.format, [&] { write_figures(run); });
  stage(run, progress, "summary", "", [&] {
    nlohmann::json summary = summary_json(run);
    summary["memory"] = guard.json();
    run.out->write_text("summary.json", summary.dump(2) + "\n");
  });
  if (!common.quiet) print_report(run);
}

}  // namespace

void add_quadrotor_command(CLI::App& app) {
  auto common = std::make_shared<CommonOptions>();
  auto config = std::make_shared<QuadrotorConfig>();
  CLI::App* command = app.add_subcommand(
      "quadrotor",
      "The paper's quadrotor example (Section VI-B, Fig. 7): two tasks planned at levels 0 and 4 "
      "on the Kronecker chain, closed loops of the 12-D quadrotor, figures and DIR/summary.json");
  add_common_options(*command, *common);
  QuadrotorConfig& c = *config;
  command->add_option("--runs", c.runs, "Closed-loop runs per task and level")
      ->capture_default_str();
  command->add_option("--seed", c.seed, "Seed of the runs (run i: SplitMix64 of seed, i)")
      ->capture_default_str();
  command->add_option("--tasks", c.tasks, "Tasks to run (1, 2)")->delimiter(',');
  command->add_option("--levels", c.levels, "Planning levels (0 = full resolution)")
      ->delimiter(',');
  command->add_option("--shown", c.shown, "Trajectories drawn per figure")->capture_default_str();
  command->add_option("--k-rhc", c.loop.rhc.k_rhc, "k_RHC chain steps (tau = h k_RHC)")
      ->capture_default_str();
  command->add_option("--replan-interval", c.loop.replan_interval, "tau_r, s")
      ->capture_default_str();
  command->add_option("--command-step", c.loop.command_step, "Command update step, s")
      ->capture_default_str();
  command->add_option("--max-tilt", c.loop.max_tilt, "Clamp of the desired angles, rad")
      ->capture_default_str();
  command->add_option("--time-limit", c.loop.time_limit, "Simulated seconds per run")
      ->capture_default_str();
  command
      ->add_option("--noise-scale", c.loop.noise_scale,
                   "Velocity noise of the 12-D simulation in units of g sigma")
      ->capture_default_str();
  command->add_option("--obstacle-cost", c.costs.obstacle, "Cost inside inflated obstacles")
      ->capture_default_str();
  command->add_option("--margin", c.costs.margin, "Obstacle inflation in the cost, m")
      ->capture_default_str();
  command->add_option("--velocity-cost", c.costs.velocity, "Cost per (m/s)^2")
      ->capture_default_str();
  command->add_option("--free-cost", c.costs.free, "Cost outside the goal")->capture_default_str();
  command->add_option("--distance-cost", c.costs.distance, "Cost per m of distance to the goal")
      ->capture_default_str();
  command
      ->add_option("--leaving-cost", c.costs.leaving,
                   "Cost where the one-step mean leaves the arena")
      ->capture_default_str();
  command->add_option("--format", c.format, "Figure format: png, svg or pdf")
      ->capture_default_str();
  command
      ->add_option("--nonpositive-policy", c.nonpositive,
                   "Entries of the level-l plan below the floor: bellman_completion or "
                   "constant_floor")
      ->capture_default_str();
  command
      ->add_option("--refine-below", c.refine_below,
                   "Level l > 0 with bellman_completion: re-solve at full resolution (matrix-free "
                   "Bellman completion) every state whose z_l is below this share of max z_l, "
                   "the rest kept as boundary values; 0 = only the entries below the floor")
      ->capture_default_str();
  command
      ->add_option("--basis", c.basis,
                   "Bases of the levels l > 0: orthonormal (the axes' diffusion wavelet trees) or "
                   "localized (localized axis trees, Galerkin pencil)")
      ->capture_default_str();
  command
      ->add_option("--localized-precision", c.localized_precision,
                   "--basis localized: precision epsilon of the axis trees' interpolative "
                   "decompositions (LocalizedTreeOptions::precision)")
      ->capture_default_str();
  command->callback([common, config] { run_quadrotor(*common, *config); });
}

}  // namespace dwplan::cli
