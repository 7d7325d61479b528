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
//   [local planning and the closed loop (phases iv, v) are wired in by their own stages here]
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

#include "cli_common.hpp"
#include "dwplan/atomic_output.hpp"
#include "dwplan/diffusion_wavelet_tree.hpp"
#include "dwplan/dynamics.hpp"
#include "dwplan/error.hpp"
#include "dwplan/fractal_world.hpp"
#include "dwplan/linear_operator.hpp"
#include "dwplan/localization.hpp"
#include "dwplan/markov_chain.hpp"
#include "dwplan/multiscale_planner.hpp"
#include "dwplan/perron_solvers.hpp"
#include "dwplan/planning_metrics.hpp"
#include "dwplan/task.hpp"
#include "fractal_config.hpp"
#include "fractal_figures.hpp"
#include "plot_canvas.hpp"
#include "progress.hpp"

namespace dwplan::cli {
namespace {

using Clock = std::chrono::steady_clock;

// Everything the stages produce, in stage order.
struct FractalRun {
  FractalConfig config;
  CommonOptions common;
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
};

// Runs one stage under the progress line and records its wall time.
template <class F>
void stage(FractalRun& run, Progress& progress, const std::string& name, const std::string& detail,
           F&& body) {
  progress.begin(name, detail);
  const auto t0 = Clock::now();
  body();
  run.timings[name] = std::chrono::duration<double>(Clock::now() - t0).count();
  progress.end();
}

void build_world(FractalRun& run) {
  FractalOptions o;
  o.depth = run.config.depth;
  o.samples_per_room = run.config.samples_per_room;
  o.seed = run.config.seed;
  run.fractal = make_fractal_world(o);
}

void build_chain(FractalRun& run) {
  ChainOptions o;
  o.h = run.config.h;
  o.mahalanobis_radius = run.config.radius;
  o.threads = run.common.threads;
  o.kde.threads = run.common.threads;
  const SingleIntegrator dynamics(2, run.config.sigma);
  run.chain = build_markov_chain(run.world().states, dynamics, &run.world().world, o);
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
  const Eigen::MatrixXd coordinates = run.chain.states;
  run.tree = DiffusionWaveletTree::build(run.chain.P, o, &coordinates);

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

// The exact baseline: shift-invert with a sparse LU at residual ≤ 1e-12, falling back to the
// dense solver (small chains) and Arnoldi when it does not converge (as `dwplan plan` does).
void solve_reference(FractalRun& run) {
  run.task.h = run.config.h;
  run.task.q = run.world().cost(run.chain.states);
  run.task.validate(run.chain.states.rows());
  const Eigen::VectorXd weights = run.task.weights();  // QPOperator keeps a reference
  const QPOperator qp(run.chain.P, weights, run.common.threads);
  EigenOptions o;
  o.tolerance = 1e-12;
  std::vector<PerronSolver> candidates = {PerronSolver::shift_invert};
  if (run.chain.P.rows() <= 3000) candidates.push_back(PerronSolver::dense);
  candidates.push_back(PerronSolver::arnoldi_spectra);
  for (PerronSolver solver : candidates) {
    run.exact = solve_perron(solver, qp, o);
    run.exact_solver = solver;
    if (run.exact.ok()) break;
    std::cerr << "dwplan fractal: warning: reference solver " << to_string(solver) << ": "
              << to_string(run.exact.status) << ": " << run.exact.message << "\n";
  }
  if (!run.exact.ok())
    throw std::runtime_error("no full-resolution solver converged for the reference solution");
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

  // |v − v̂_l| of the global plan (the "before" panel of Fig. 5), offset removed.
  const Eigen::VectorXd d = run.v - run.global.v;
  const Eigen::VectorXd error = (d.array() - d.mean()).abs();
  save(plot_state_map(view, error,
                      "|v - v_hat_" + std::to_string(run.config.level) +
                          "| of the global plan (offset removed)",
                      "|v - v_hat|"),
       "value_error");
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
  nlohmann::json rows = nlohmann::json::array();
  for (const LevelAccuracy& a : run.table) {
    rows.push_back({{"level", a.level},
                    {"dim", a.dim},
                    {"rms_v_error", a.rms_v},
                    {"max_v_error", a.max_v},
                    {"lambda_error", a.lambda_error},
                    {"mean_kl", a.mean_kl},
                    {"nonpositive", a.nonpositive},
                    {"floored", a.floored},
                    {"completed", a.completed},
                    {"method", a.method},
                    {"iterations", a.iterations},
                    {"cold_iterations", a.cold_iterations},
                    {"seconds", a.seconds},
                    {"cold_seconds", a.cold_seconds}});
  }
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
      {"stages_pending", {"local_planning", "closed_loop"}},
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
  std::cout << "  wrote " << run.common.out << "/{";
  for (const std::string& f : run.figures) std::cout << f << ", ";
  std::cout << "values.csv, summary.json} in " << std::setprecision(4) << elapsed_seconds()
            << " s\n";
}

void run_fractal(const CommonOptions& common, const FractalConfig& config) {
  FractalRun run;
  run.config = config;
  run.common = common;
  run.out = std::make_unique<OutputDirectory>(common.out);  // fail before the long stages

  // Weights: rough shares of the depth-2 run time (tree ≈ 70 s of ≈ 100 s).
  Progress progress({{"world", 0.5},
                     {"chain", 5},
                     {"tree", 65},
                     {"reference", 1},
                     {"plan", 20},
                     {"figures", 4},
                     {"summary", 0.5}},
                    common.quiet);
  stage(run, progress, "world", "fractal rooms, depth " + std::to_string(config.depth),
        [&] { build_world(run); });
  stage(run, progress, "chain", std::to_string(run.world().states.rows()) + " states",
        [&] { build_chain(run); });
  std::ostringstream eps;
  eps << "diffusion wavelets, eps " << config.eps;
  stage(run, progress, "tree", eps.str(), [&] { build_tree(run); });
  stage(run, progress, "reference", "exact solution", [&] { solve_reference(run); });
  stage(run, progress, "plan", "levels " + std::to_string(run.tree.levels()) + " to 0",
        [&] { plan_global(run); });
  // Phases (iv) and (v) go here: local planning from the start room (Fig. 5: its error maps via
  // plot_error_before_after) and the closed loop (plot_trajectories, success_rate per policy).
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
  command->callback([common, binding] { run_fractal(*common, binding->resolve()); });
}

}  // namespace dwplan::cli
