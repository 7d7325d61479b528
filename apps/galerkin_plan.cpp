#include "galerkin_plan.hpp"

#include <algorithm>
#include <chrono>
#include <iomanip>
#include <iostream>
#include <optional>
#include <utility>

#include "chain_source.hpp"
#include "dwplan/error.hpp"
#include "dwplan/io/atomic_output.hpp"
#include "dwplan/planning/bellman_certificate.hpp"
#include "dwplan/planning/galerkin_planner.hpp"
#include "dwplan/planning/planning_metrics.hpp"
#include "dwplan/tree/tree_io.hpp"
#include "memory_estimate.hpp"
#include "value_output.hpp"

namespace dwplan::cli {
namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// The level of the header's rule; `rule` says which branch chose it.
int choose_level(const GalerkinPlanRequest& r, const LocalizedTree& tree, const ChainSource& source,
                 std::string& rule) {
  const int J = tree.levels();
  if (r.level >= 0) {
    DWPLAN_REQUIRE(r.level <= J, "--level " << r.level << " is out of range: the tree "
                                            << r.tree_file << " has levels 0 … " << J);
    rule = "level given";
    return r.level;
  }
  const bool labelled = !source.room.empty();
  const std::int64_t max_dim =
      labelled ? 2 * static_cast<std::int64_t>(label_count(source.room)) : tree.dim(0) / 50;
  for (int j = 0; j <= J; ++j)
    if (tree.dim(j) <= max_dim) {
      rule = labelled ? "room level (first level with n_j <= 2 x rooms)"
                      : "first level with n_j <= |X| / 50";
      return j;
    }
  rule = labelled ? "coarsest level (no level has n_j <= 2 x rooms)"
                  : "coarsest level (no level has n_j <= |X| / 50)";
  return J;
}

// The states of the rooms on the door path from the start room to the goal room (paper Fig. 5),
// for the fractal world's own goal task; empty otherwise (another task's goal has another route).
std::vector<char> route_states(const std::string& task_file, const ChainSource& source) {
  if (!source.world.fractal || !task_file.empty() || source.room.empty()) return {};
  const std::vector<int> route = source.world.fractal->rooms_on_the_way();
  std::vector<char> on_route(source.room.size(), 0);
  for (std::size_t n = 0; n < on_route.size(); ++n)
    on_route[n] = std::find(route.begin(), route.end(), source.room[n]) != route.end() ? 1 : 0;
  return on_route;
}

nlohmann::json times_json(const GalerkinPlanTimes& t) {
  return {{"form_seconds", t.form_seconds},
          {"recursion_seconds", t.recursion_seconds},
          {"solve_seconds", t.solve_seconds},
          {"unpack_seconds", t.unpack_seconds},
          {"completion_seconds", t.completion_seconds},
          {"goal_eigenvalue_seconds", t.goal_eigenvalue_seconds},
          {"goal_eigenvalue_states", t.goal_eigenvalue_states},
          {"region_rows", t.region_rows}};
}

nlohmann::json levels_json(const PlanResult& plan) {
  nlohmann::json levels = nlohmann::json::array();
  for (const PlannerLevel& l : plan.levels)
    levels.push_back({{"level", l.level},
                      {"dim", l.dim},
                      {"nnz", l.nnz},
                      {"method", l.method},
                      {"status", to_string(l.status)},
                      {"lambda_hat", l.lambda},
                      {"residual", l.residual},
                      {"iterations", l.iterations},
                      {"seconds", l.seconds}});
  return levels;
}

// What every task of one run shares: the loaded tree, its level and the level's products.
struct PlanContext {
  const GalerkinPlanRequest& request;
  const ChainSource& source;
  const LocalizedTree& tree;
  const GalerkinOperators& ops;
  int level = 0;
  std::string level_rule;
  double load_seconds = 0, operators_seconds = 0;
  const MemoryGuard& guard;
};

// One task of the run: its q, and the file it came from (empty: the fractal world's goal task).
struct PlanTask {
  Task task;
  std::string file;
};

// Plans one task on the shared level, writes its files and DIR/summary.json (the header's layout)
// into `dir` and returns the summary's "plan" entry.
nlohmann::json plan_task(const PlanContext& c, const PlanTask& t, const std::string& dir) {
  const GalerkinPlanRequest& r = c.request;
  const TransitionMatrix& P = c.source.chain.P;
  const Task& task = t.task;
  const int level = c.level;
  std::optional<FullSolution> reference;
  if (r.reference) reference = certified_reference(r.balance, P, task, r.common.threads, "plan");

  GalerkinPlannerOptions go;
  go.coarsest = r.coarsest;
  go.tolerance = r.tolerance;
  go.dense_max_size = r.dense_max_size;
  go.nonpositive_policy = r.nonpositive_policy;
  go.threads = r.common.threads;
  go.balanced = r.goal_ball || r.balance == BalanceMode::on ||
                (r.balance == BalanceMode::automatic && (!reference || reference->balanced));
  go.goal_ball_always = r.goal_ball;  // a completion of the balanced plan (checked by the caller)
  go.validate(c.tree, level);

  const auto t0 = std::chrono::steady_clock::now();
  GalerkinPlanTimes times;
  const PlanResult plan = plan_galerkin(c.tree, c.ops, P, task, go, &times);
  const double plan_seconds = seconds_since(t0);
  const std::string v_hat_name = "v_hat_" + std::to_string(level) + ".csv";
  require_finite_values(plan.v, v_hat_name);
  const BellmanCertificate certificate = bellman_certificate(P, task, plan.v, r.common.threads);

  nlohmann::json plan_json = {{"task", t.file.empty() ? "the fractal goal" : t.file},
                              {"level", level},
                              {"level_rule", c.level_rule},
                              {"dim", c.tree.dim(level)},
                              {"coarsest", plan.coarsest},
                              {"status", to_string(plan.status)},
                              {"message", plan.message},
                              {"lambda", plan.lambda},
                              {"average_cost", average_cost(plan.lambda, task.h)},
                              {"balanced", go.balanced},
                              {"goal_ball", go.goal_ball_always},
                              {"nonpositive_policy", to_string(go.nonpositive_policy)},
                              {"nonpositive", plan.nonpositive},
                              {"floored", plan.floored},
                              {"completed", plan.completed},
                              {"v_range", plan.v.maxCoeff() - plan.v.minCoeff()},
                              {"certificate", to_json(certificate)},
                              {"seconds", plan_seconds},
                              {"times", times_json(times)},
                              {"operators_seconds", c.operators_seconds},
                              {"tree_load_seconds", c.load_seconds}};
  nlohmann::json exact = nullptr;
  std::optional<ValueErrors> errors, route_errors;
  double v_range = 0;
  if (reference) {
    const FullSolution& s = *reference;
    errors = value_errors(s.v, plan.v);
    v_range = s.v.maxCoeff() - s.v.minCoeff();
    plan_json["lambda_error"] = eigenvalue_relative_error(s.lambda, plan.lambda);
    plan_json["rms_v_error"] = errors->rms;
    plan_json["max_v_error"] = errors->max;
    plan_json["rms_v_error_share"] = v_range > 0 ? errors->rms / v_range : 0.0;
    const std::vector<char> on_route = route_states(t.file, c.source);
    if (!on_route.empty()) {
      route_errors = value_errors(s.v, plan.v, on_route);
      plan_json["route_states"] = route_errors->states;
      plan_json["route_rms_v_error"] = route_errors->rms;
      plan_json["route_rms_v_error_share"] = v_range > 0 ? route_errors->rms / v_range : 0.0;
    }
    exact = {{"solver", to_string(s.plain_solver)},
             {"status", to_string(s.status)},
             {"lambda", s.lambda},
             {"average_cost", average_cost(s.lambda, task.h)},
             {"seconds", s.seconds},
             {"v_range", v_range},
             {"balanced", s.balanced},
             {"balancing", balancing_json(r.balance, s)},
             {"certificate", to_json(s.certificate)}};
  }

  const OutputDirectory out(dir);
  if (reference)
    exact["files"] =
        write_value_files(out, reference->v, reference->balanced ? nullptr : &reference->plain.z);
  write_column(out, "q.csv", "q", task.q);
  write_column(out, v_hat_name, "v_hat", plan.v);
  const nlohmann::json summary = {{"command", "plan"},
                                  {"tree_basis", "localized"},
                                  {"h", task.h},
                                  {"states", P.rows()},
                                  {"exact", exact},
                                  {"plan", plan_json},
                                  {"tree_levels", c.tree.levels()},
                                  {"levels", levels_json(plan)},
                                  {"memory", c.guard.json()},
                                  {"wall_seconds", elapsed_seconds()}};
  out.write_text("summary.json", summary.dump(2) + "\n");

  if (r.common.quiet) return plan_json;
  std::cout << "plan (localized tree): " << P.rows() << " states, level " << level << " ("
            << c.tree.dim(level) << " bases, " << c.level_rule << ")"
            << (go.balanced ? ", balanced" : "") << "\n"
            << "  lambda " << std::setprecision(12) << plan.lambda << std::setprecision(3) << ", "
            << plan.completed << " entries completed, " << plan.floored
            << " floored, certificate max |r| " << certificate.max_abs << "; plan " << plan_seconds
            << " s (operators " << c.operators_seconds << " s, tree load " << c.load_seconds
            << " s)\n";
  if (errors)
    std::cout << "  against the reference (" << to_string(reference->plain_solver)
              << (reference->balanced ? ", balanced" : "") << ", " << reference->seconds
              << " s): RMS v error " << errors->rms << " (" << 100 * errors->rms / v_range
              << " % of the v range " << v_range << "), max " << errors->max << ", lambda error "
              << eigenvalue_relative_error(reference->lambda, plan.lambda) << "\n";
  if (route_errors)
    std::cout << "  on the route (the rooms from the start to the goal, " << route_errors->states
              << " states): RMS v error " << route_errors->rms << " ("
              << 100 * route_errors->rms / v_range << " % of the v range)\n";
  std::cout << "  wrote " << dir << "/{" << (reference ? "v.csv, log_z.csv, " : "") << "q.csv, "
            << v_hat_name << ", summary.json}\n";
  return plan_json;
}

// The tasks of the request, each read and checked before the tree is loaded (a bad task fails
// fast): --tasks FILE... in order, else the one task of --task or the fractal goal.
std::vector<PlanTask> read_tasks(const GalerkinPlanRequest& r, const ChainSource& source) {
  std::vector<PlanTask> tasks;
  if (r.task_files.empty()) {
    tasks.push_back({make_task(r.problem, source), r.problem.task_file});
    return tasks;
  }
  DWPLAN_REQUIRE(r.problem.task_file.empty(),
                 "--task " << r.problem.task_file
                           << " and --tasks: give one task with --task or several with --tasks");
  for (const std::string& file : r.task_files) {
    ProblemOptions one = r.problem;
    one.task_file = file;
    tasks.push_back({make_task(one, source), file});
  }
  return tasks;
}

}  // namespace

void run_galerkin_plan(const GalerkinPlanRequest& r) {
  MemoryGuard guard("dwplan plan", r.common.max_memory);
  ChainSourceOptions source_options = r.problem.source;
  source_options.memory_check = [&](const ChainShape& shape) {
    guard.check(galerkin_plan_memory(shape, r.reference));
  };
  const ChainSource source = load_chain_source(source_options, r.common.threads);
  const TransitionMatrix& P = source.chain.P;
  const std::vector<PlanTask> tasks = read_tasks(r, source);

  auto t0 = std::chrono::steady_clock::now();
  const LocalizedTree tree = load_localized_tree_for(r.tree_file, P);
  const double load_seconds = seconds_since(t0);
  std::string level_rule;
  const int level = choose_level(r, tree, source, level_rule);
  for (int j : r.write_levels)
    DWPLAN_REQUIRE(j == level, "--write-levels " << j
                                                 << ": the plan on a localized tree has v_hat at "
                                                    "its level "
                                                 << level << " only");

  t0 = std::chrono::steady_clock::now();
  const GalerkinOperators ops = GalerkinOperators::build(tree, P, level, r.common.threads);
  const PlanContext context{
      r, source, tree, ops, level, level_rule, load_seconds, seconds_since(t0), guard};
  if (r.task_files.empty()) {
    plan_task(context, tasks.front(), r.common.out);
    return;
  }

  // --tasks: DIR/task_<k>/ per task (k = 1, 2, … in the order given), then DIR/summary.json.
  nlohmann::json entries = nlohmann::json::array();
  double plans_seconds = 0;
  for (std::size_t k = 0; k < tasks.size(); ++k) {
    const std::string dir = r.common.out + "/task_" + std::to_string(k + 1);
    if (!r.common.quiet)
      std::cout << "task " << k + 1 << " of " << tasks.size() << ": " << tasks[k].file << "\n";
    nlohmann::json entry = plan_task(context, tasks[k], dir);
    entry["dir"] = "task_" + std::to_string(k + 1);
    plans_seconds += entry["seconds"].get<double>();
    entries.push_back(std::move(entry));
  }
  const double mean = plans_seconds / static_cast<double>(tasks.size());
  const nlohmann::json summary = {{"command", "plan"},
                                  {"tree_basis", "localized"},
                                  {"states", P.rows()},
                                  {"level", level},
                                  {"level_rule", level_rule},
                                  {"dim", tree.dim(level)},
                                  {"tree_load_seconds", load_seconds},
                                  {"operators_seconds", context.operators_seconds},
                                  {"plan_seconds_total", plans_seconds},
                                  {"plan_seconds_mean", mean},
                                  {"tasks", entries},
                                  {"memory", guard.json()},
                                  {"wall_seconds", elapsed_seconds()}};
  const OutputDirectory out(r.common.out);
  out.write_text("summary.json", summary.dump(2) + "\n");
  if (!r.common.quiet)
    std::cout << tasks.size() << " tasks on one tree: tree load " << std::setprecision(3)
              << load_seconds << " s and operators " << context.operators_seconds
              << " s once, plans " << plans_seconds << " s in all (" << mean
              << " s per task); wrote " << r.common.out << "/{task_1 … task_" << tasks.size()
              << ", summary.json}\n";
}

}  // namespace dwplan::cli
