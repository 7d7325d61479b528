// Multiscale planning on the localized tree against every full-resolution solver, side by side in
// one run (issue 15, "Speed against full resolution"). Fractal worlds (σ = 1, h = 0.01, Section
// VI-A) at depths DWPLAN_BENCH_DEPTHS (default "3"), ten tasks each (bench/scale_tasks.hpp: the
// fractal goal task and 9 seeded goal disks), DWPLAN_BENCH_THREADS threads (default 2).
//
// BM_Reference/<d>: balanced_solve(shift_invert, residual 1e-13) per task, certified when the
//   log-form Bellman certificate is ≤ 1e-10 (issue 14): the reference of every error below.
// BM_Baseline/<d>/<solver>: power, arnoldi_spectra, arnoldi_arpack, lanczos, shift_invert on Q P
//   to residual 1e-10 from the start 1, timed; power is capped at DWPLAN_BENCH_POWER_ITERATIONS
//   steps (default 10000) and runs on the first DWPLAN_BENCH_POWER_TASKS tasks (default 2): at
//   depth ≥ 3 it needs far more steps than that (the top eigenvalues cluster), so it is reported
//   as not converged instead of waiting for minutes.
// BM_TreeBuild/<d>: LocalizedTree::build (default options) + GalerkinOperators of both planner
//   levels, once per world.
// BM_Planner/<d>/room, /fine (and /room_balanced, /fine_balanced: the same levels with the
//   planner balancing its pencils, GalerkinPlannerOptions::balanced; /room_goal_ball: balanced,
//   every row completed from the goal's Dirichlet ball, goal_ball_always): plan_galerkin at (a) the
//   room level (first level with n_j ≤ 2 × rooms) and (b) the level nearest 4 bases per room (|n_j
//   − 4 rooms| minimal, the finer on a tie); time per task = the whole plan_galerkin call (M_l …
//   M_J, solves, unpacking ẑ, the goal eigenvalue, completion): everything that depends on q.
// BM_Summary/<d>: the fastest baseline converged on every task it ran (the baseline), speed ratios
//   (baseline mean time / planner mean time), and tree build + all tasks vs all baseline solves
//   (tree_plus_tasks_<tag>_s vs baseline_all_tasks_s; _ratio = baseline / tree + planner).
// Time per benchmark = mean seconds per task. Accuracy counters (means over tasks unless "max"):
//   rms_frac, route_rms_frac: RMS v error over all states / over the route rooms' states, as a
//   share of the reference's v range; start_err: max |error of v at the start|; lambda_err:
//   max |λ̂ − λ| / λ; converged: tasks converged; completed: mean completed entries (planner).
// DWPLAN_BENCH_TASKS (default 10) runs only the first tasks of the rule (for a quicker depth 5).
// Per-task rows go to stderr and, with DWPLAN_BENCH_TABLE=<path>, to a JSON file (or CSV when the
// path ends in ".csv") for the closing note.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "dwplan/chain/dynamics.hpp"
#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/planning/balanced_solve.hpp"
#include "dwplan/planning/bellman_certificate.hpp"
#include "dwplan/planning/goal_ball_solve.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "dwplan/planning/planning_metrics.hpp"
#include "dwplan/planning/task.hpp"
#include "dwplan/world/fractal_world.hpp"
#include "result_table.hpp"
#include "scale_tasks.hpp"

#ifndef DWPLAN_SCALE_PLANNER
#if __has_include("dwplan/planning/galerkin_planner.hpp")
#define DWPLAN_SCALE_PLANNER 1
#else
#define DWPLAN_SCALE_PLANNER 0
#endif
#endif
#if DWPLAN_SCALE_PLANNER
#include "dwplan/planning/galerkin_planner.hpp"
#include "dwplan/tree/localized_tree.hpp"
#endif
#if __has_include("blas_context.hpp")
#include "blas_context.hpp"
#endif

namespace {

using namespace dwplan;
using bench::ScaleAccuracy;
using bench::ScaleTask;
using json = nlohmann::json;

constexpr double kReferenceTolerance = 1e-13;  // each balanced round's eigensolve
constexpr double kBaselineTolerance = 1e-10;

int env_int(const char* name, int fallback) {
  const char* s = std::getenv(name);
  return s && *s ? std::stoi(s) : fallback;
}

int threads() { return env_int("DWPLAN_BENCH_THREADS", 2); }

double since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

/// One solve of one task (a baseline or a planner level).
struct Outcome {
  std::string task;
  double seconds = 0;
  bool converged = false;
  double residual = 0, lambda_err = 0;
  std::int64_t iterations = 0, completed = 0, nonpositive = 0;
  bool has_accuracy = false;
  ScaleAccuracy accuracy;
  std::string message;
};

struct Reference {
  BalancedResult result;
  double v_start = 0;
};

struct Fixture {
  explicit Fixture(FractalWorld w) : world(std::move(w)) {}
  int depth = 0;
  FractalWorld world;
  MarkovChain chain;
  std::vector<ScaleTask> tasks;
  std::vector<Task> lmdp;
  std::vector<Eigen::VectorXd> weights;
  Eigen::Index start = 0;
  double chain_seconds = 0;
  std::vector<Reference> references;                    // lazily, one per task
  std::map<std::string, std::vector<Outcome>> results;  // "baseline/<solver>", "planner/<tag>"
#if DWPLAN_SCALE_PLANNER
  LocalizedTree tree;
  bool tree_built = false;
  double tree_seconds = 0;
  std::map<std::string, int> level;  // "room", "fine"
  std::map<std::string, GalerkinOperators> ops;
  std::map<std::string, double> ops_seconds;
#endif
};

std::map<int, std::unique_ptr<Fixture>>& fixtures() {
  static std::map<int, std::unique_ptr<Fixture>> f;
  return f;
}

json& table() {
  static json rows = json::array();
  return rows;
}

std::unique_ptr<Fixture> make_fixture(int depth) {
  FractalOptions fo;
  fo.depth = depth;
  auto f = std::make_unique<Fixture>(make_fractal_world(fo));
  f->depth = depth;
  ChainOptions co;
  co.h = 0.01;
  co.threads = threads();
  const SingleIntegrator dynamics(2, 1.0);  // σ = 1 (Section VI-A)
  const auto t0 = std::chrono::steady_clock::now();
  f->chain = build_markov_chain(f->world.states, dynamics, &f->world.world, co);
  f->chain_seconds = since(t0);
  f->tasks = bench::scale_tasks(f->world, env_int("DWPLAN_BENCH_TASKS", 10) - 1);
  for (const ScaleTask& t : f->tasks) {
    Task task;
    task.h = co.h;
    task.q = t.q;
    f->weights.push_back(task.weights());
    f->lmdp.push_back(std::move(task));
  }
  f->start = bench::start_state(f->world);
  return f;
}

const std::vector<Reference>& references(Fixture& f) {
  if (!f.references.empty()) return f.references;
  BalancedOptions bo;
  bo.eigen.tolerance = kReferenceTolerance;
  bo.threads = threads();
  for (std::size_t k = 0; k < f.tasks.size(); ++k) {
    Reference ref;
    ref.result = balanced_solve(PerronSolver::shift_invert, f.chain.P, f.lmdp[k], bo);
    ref.v_start = ref.result.v[f.start] - ref.result.v.minCoeff();
    std::fprintf(stderr,
                 "depth %d %-8s reference: goal room %d, %zu route rooms, v range %.3f, v start "
                 "%.3f, certificate %.2e, %zu rounds, %.2f s (%s)\n",
                 f.depth, f.tasks[k].name.c_str(), f.tasks[k].goal_room, f.tasks[k].route.size(),
                 ref.result.v.maxCoeff() - ref.result.v.minCoeff(), ref.v_start,
                 ref.result.certificate.max_abs, ref.result.rounds.size(), ref.result.seconds,
                 ref.result.message.c_str());
    table().push_back({{"depth", f.depth},
                       {"kind", "reference"},
                       {"method", "balanced_shift_invert"},
                       {"task", f.tasks[k].name},
                       {"goal_room", f.tasks[k].goal_room},
                       {"route_rooms", f.tasks[k].route.size()},
                       {"seconds", ref.result.seconds},
                       {"converged", ref.result.converged},
                       {"v_range", ref.result.v.maxCoeff() - ref.result.v.minCoeff()},
                       {"v_start", ref.v_start},
                       {"certificate_max", ref.result.certificate.max_abs},
                       {"certificate_rms", ref.result.certificate.rms},
                       {"rounds", ref.result.rounds.size()},
                       {"lambda", ref.result.lambda}});
    f.references.push_back(std::move(ref));
  }
  return f.references;
}

/// Accuracy of (λ̂, v̂) of task k against its reference.
void score(Fixture& f, std::size_t k, double lambda, const Eigen::VectorXd& v_hat, Outcome& o) {
  const Reference& ref = references(f)[k];
  if (v_hat.size() != ref.result.v.size() || !v_hat.allFinite()) return;
  o.accuracy = bench::scale_accuracy(ref.result.v, v_hat, f.tasks[k].route_states, f.start);
  o.lambda_err = eigenvalue_relative_error(ref.result.lambda, lambda);
  o.has_accuracy = true;
}

void record(const Fixture& f, const std::string& kind, const std::string& method, const Outcome& o,
            const json& extra = json::object()) {
  json row = {{"depth", f.depth},       {"kind", kind},
              {"method", method},       {"task", o.task},
              {"seconds", o.seconds},   {"converged", o.converged},
              {"residual", o.residual}, {"iterations", o.iterations}};
  if (o.has_accuracy) {
    row["rms_frac"] = o.accuracy.rms_frac;
    row["route_rms_frac"] = o.accuracy.route_rms_frac;
    row["max_frac"] = o.accuracy.max_frac;
    row["start_error"] = o.accuracy.start_error;
    row["lambda_err"] = o.lambda_err;
  }
  if (!o.message.empty()) row["message"] = o.message;
  for (auto it = extra.begin(); it != extra.end(); ++it) row[it.key()] = it.value();
  table().push_back(row);
  std::fprintf(stderr,
               "depth %d %-8s %-24s %9.3f s %s res %.1e rms %.4f route %.4f start %+.3f "
               "lambda %.1e%s%s\n",
               f.depth, o.task.c_str(), (kind + "/" + method).c_str(), o.seconds,
               o.converged ? "ok " : "NOT", o.residual, o.has_accuracy ? o.accuracy.rms_frac : -1,
               o.has_accuracy ? o.accuracy.route_rms_frac : -1,
               o.has_accuracy ? o.accuracy.start_error : 0.0, o.lambda_err,
               o.message.empty() ? "" : " — ", o.message.c_str());
}

/// Means (and maxima) over a benchmark's tasks as counters; returns the mean seconds per task.
double set_counters(benchmark::State& state, const std::vector<Outcome>& outs) {
  double seconds = 0, rms = 0, route = 0, start = 0, lambda = 0, completed = 0;
  int converged = 0, scored = 0;
  for (const Outcome& o : outs) {
    seconds += o.seconds;
    converged += o.converged ? 1 : 0;
    completed += static_cast<double>(o.completed);
    if (!o.has_accuracy) continue;
    ++scored;
    rms += o.accuracy.rms_frac;
    route += o.accuracy.route_rms_frac;
    start = std::max(start, std::abs(o.accuracy.start_error));
    lambda = std::max(lambda, o.lambda_err);
  }
  const double n = static_cast<double>(std::max<std::size_t>(outs.size(), 1));
  state.counters["tasks"] = static_cast<double>(outs.size());
  state.counters["converged"] = converged;
  if (scored > 0) {
    state.counters["rms_frac"] = rms / scored;
    state.counters["route_rms_frac"] = route / scored;
    state.counters["start_err_max"] = start;
    state.counters["lambda_err_max"] = lambda;
  }
  state.counters["completed"] = completed / n;
  return seconds / n;
}

void BM_Reference(benchmark::State& state, int depth) {
  Fixture& f = *fixtures().at(depth);
  for (auto _ : state) {
    const std::vector<Reference>& refs = references(f);
    double seconds = 0, cert = 0, range_lo = 1e300, range_hi = 0, start = 0;
    int certified = 0;
    for (const Reference& r : refs) {
      seconds += r.result.seconds;
      cert = std::max(cert, r.result.certificate.max_abs);
      const double range = r.result.v.maxCoeff() - r.result.v.minCoeff();
      range_lo = std::min(range_lo, range);
      range_hi = std::max(range_hi, range);
      start = std::max(start, r.v_start);
      certified += r.result.converged ? 1 : 0;
    }
    state.SetIterationTime(seconds / static_cast<double>(refs.size()));
    state.counters["states"] = static_cast<double>(f.chain.P.rows());
    state.counters["certified"] = certified;
    state.counters["cert_max"] = cert;
    state.counters["v_range_min"] = range_lo;
    state.counters["v_range_max"] = range_hi;
    state.counters["v_start_max"] = start;
    state.counters["v_start_fractal"] = refs[0].v_start;
    state.counters["chain_s"] = f.chain_seconds;
  }
}

void BM_Baseline(benchmark::State& state, int depth, PerronSolver solver) {
  Fixture& f = *fixtures().at(depth);
  references(f);  // computed (untimed) before the first baseline
  EigenOptions eo;
  eo.tolerance = kBaselineTolerance;
  std::size_t task_count = f.tasks.size();
  if (solver == PerronSolver::power) {
    eo.max_iterations = env_int("DWPLAN_BENCH_POWER_ITERATIONS", 10000);
    task_count = std::min<std::size_t>(task_count, env_int("DWPLAN_BENCH_POWER_TASKS", 2));
  }
  Eigen::VectorXd r;
  double reversibility_seconds = 0;
  if (solver == PerronSolver::lanczos) {
    const auto t0 = std::chrono::steady_clock::now();
    const ReversibilityCheck check = detect_reversibility(f.chain.P);
    reversibility_seconds = since(t0);
    if (!check.reversible) {
      state.SkipWithError(("chain not reversible: " + check.message).c_str());
      return;
    }
    r = check.r;
  }
  std::vector<Outcome> outs;
  for (auto _ : state) {
    for (std::size_t k = 0; k < task_count; ++k) {
      const QPOperator A(f.chain.P, f.weights[k], threads());
      const auto t0 = std::chrono::steady_clock::now();
      const EigenResult res = solver == PerronSolver::lanczos ? lanczos_reversible(A, r, eo)
                                                              : solve_perron(solver, A, eo);
      Outcome o;
      o.seconds = since(t0);
      o.task = f.tasks[k].name;
      o.converged = res.ok();
      o.residual = res.residual;
      o.iterations = res.iterations;
      o.nonpositive = res.nonpositive;
      if (!res.ok()) o.message = std::string(to_string(res.status)) + ": " + res.message;
      if (res.z.size() > 0 && res.z.allFinite() && res.z.minCoeff() > 0)
        score(f, k, res.lambda, value_from_desirability(res.z), o);
      record(f, "baseline", to_string(solver), o,
             {{"matvecs", res.matvecs}, {"nonpositive", res.nonpositive}});
      outs.push_back(std::move(o));
    }
    state.SetIterationTime(set_counters(state, outs));
  }
  if (solver == PerronSolver::lanczos) state.counters["reversibility_s"] = reversibility_seconds;
  f.results["baseline/" + std::string(to_string(solver))] = outs;
}

/// The full-resolution solve from the goal's Dirichlet ball (planning/goal_ball_solve.hpp): no
/// eigensolver over |X| and no tree; certified by the log-form Bellman residual. Not one of the
/// issue's eigensolver baselines (it needs a goal), reported beside them: the detailed-balance
/// measure once per chain (reversibility_s), then per task the balls and one Cholesky.
void BM_GoalBall(benchmark::State& state, int depth) {
  Fixture& f = *fixtures().at(depth);
  references(f);
  const auto t0 = std::chrono::steady_clock::now();
  const ReversibilityCheck check = detect_reversibility(f.chain.P);
  const double reversibility_seconds = since(t0);
  const Eigen::VectorXd log_r =
      check.reversible ? Eigen::VectorXd(check.r.array().log()) : Eigen::VectorXd();
  std::vector<Outcome> outs;
  double certificate_max = 0, eigenvalue_s = 0, completion_s = 0;
  for (auto _ : state) {
    for (std::size_t k = 0; k < f.tasks.size(); ++k) {
      GoalBallOptions go;
      go.threads = threads();
      const GoalBallResult g = goal_ball_solve(f.chain.P, f.lmdp[k], go, log_r);
      Outcome o;
      o.seconds = g.seconds;
      o.task = f.tasks[k].name;
      o.converged = g.converged;
      o.completed = f.chain.P.rows() - g.core_rows;
      if (!g.converged) o.message = g.message;
      const BellmanCertificate c = bellman_certificate(f.chain.P, f.lmdp[k], g.v, threads());
      certificate_max = std::max(certificate_max, c.max_abs);
      eigenvalue_s += g.eigenvalue_seconds;
      completion_s += g.completion_seconds;
      score(f, k, g.lambda, g.v, o);
      record(f, "goal_ball", g.method, o,
             {{"certificate_max", c.max_abs},
              {"balls", g.balls},
              {"ball_states", g.ball_states},
              {"core_rows", g.core_rows},
              {"rounds", g.rounds}});
      outs.push_back(std::move(o));
    }
    state.SetIterationTime(set_counters(state, outs));
  }
  const double n = static_cast<double>(std::max<std::size_t>(f.tasks.size(), 1));
  state.counters["reversibility_s"] = reversibility_seconds;
  state.counters["cert_max"] = certificate_max;
  state.counters["goal_lambda_s"] = eigenvalue_s / n;
  state.counters["completion_s"] = completion_s / n;
  f.results["goal_ball"] = outs;
}

#if DWPLAN_SCALE_PLANNER
/// (a) the first level with n_j ≤ 2 × rooms; (b) the level with n_j nearest 4 × rooms.
void choose_levels(Fixture& f) {
  const std::int64_t rooms = f.world.room_count();
  int room = f.tree.levels(), fine = 0;
  for (int j = f.tree.levels(); j >= 0; --j)
    if (f.tree.dim(j) <= 2 * rooms) room = j;
  for (int j = 0; j <= f.tree.levels(); ++j)
    if (std::abs(f.tree.dim(j) - 4 * rooms) < std::abs(f.tree.dim(fine) - 4 * rooms)) fine = j;
  f.level["room"] = room;
  f.level["fine"] = fine;
}

void ensure_tree(Fixture& f) {
  if (f.tree_built) return;
  LocalizedTreeOptions to;
  to.threads = threads();
  const Eigen::MatrixXd coords = f.world.states;
  auto t0 = std::chrono::steady_clock::now();
  f.tree = LocalizedTree::build(f.chain.P, to, &coords);
  f.tree_seconds = since(t0);
  choose_levels(f);
  for (const auto& [tag, level] : f.level) {
    t0 = std::chrono::steady_clock::now();
    f.ops[tag] = GalerkinOperators::build(f.tree, f.chain.P, level, threads());
    f.ops_seconds[tag] = since(t0);
  }
  f.tree_built = true;
  std::fprintf(stderr,
               "depth %d tree: %d levels, %.2f s; room level %d (%lld bases, %.2f s "
               "operators), fine level %d (%lld bases, %.2f s operators)\n",
               f.depth, f.tree.levels(), f.tree_seconds, f.level["room"],
               static_cast<long long>(f.tree.dim(f.level["room"])), f.ops_seconds["room"],
               f.level["fine"], static_cast<long long>(f.tree.dim(f.level["fine"])),
               f.ops_seconds["fine"]);
}

void BM_TreeBuild(benchmark::State& state, int depth) {
  Fixture& f = *fixtures().at(depth);
  for (auto _ : state) {
    ensure_tree(f);
    state.SetIterationTime(f.tree_seconds + f.ops_seconds["room"] + f.ops_seconds["fine"]);
  }
  state.counters["tree_s"] = f.tree_seconds;
  state.counters["ops_room_s"] = f.ops_seconds["room"];
  state.counters["ops_fine_s"] = f.ops_seconds["fine"];
  state.counters["levels"] = f.tree.levels();
  state.counters["room_level"] = f.level["room"];
  state.counters["fine_level"] = f.level["fine"];
  state.counters["room_bases"] = static_cast<double>(f.tree.dim(f.level["room"]));
  state.counters["fine_bases"] = static_cast<double>(f.tree.dim(f.level["fine"]));
  state.counters["cond_G_max"] = f.tree.summary().max_gram_condition;
  table().push_back({{"depth", f.depth},
                     {"kind", "tree"},
                     {"tree_seconds", f.tree_seconds},
                     {"levels", f.tree.levels()},
                     {"room_level", f.level["room"]},
                     {"room_bases", f.tree.dim(f.level["room"])},
                     {"room_operators_seconds", f.ops_seconds["room"]},
                     {"fine_level", f.level["fine"]},
                     {"fine_bases", f.tree.dim(f.level["fine"])},
                     {"fine_operators_seconds", f.ops_seconds["fine"]}});
}

const std::vector<std::string>& planner_rows() {
  static const std::vector<std::string> rows = {"room", "fine", "room_balanced", "fine_balanced",
                                                "room_goal_ball"};
  return rows;
}

// `row` is "room", "fine", "room_balanced", "fine_balanced" or "room_goal_ball": the level, and
// whether the planner balances its pencils coarse to fine (GalerkinPlannerOptions::balanced,
// issue 14); _goal_ball: balanced, and every row completed from the goal's Dirichlet ball
// (GalerkinPlannerOptions::goal_ball_always).
void BM_Planner(benchmark::State& state, int depth, const std::string& row) {
  Fixture& f = *fixtures().at(depth);
  references(f);
  ensure_tree(f);
  const auto ends_with = [&row](const std::string& suffix) {
    return row.size() > suffix.size() &&
           row.compare(row.size() - suffix.size(), suffix.size(), suffix) == 0;
  };
  const bool goal_ball = ends_with("_goal_ball");
  const bool balanced = goal_ball || ends_with("_balanced");
  const std::string tag = row.substr(0, row.find('_'));
  const int level = f.level.at(tag);
  const GalerkinOperators& ops = f.ops.at(tag);
  GalerkinPlannerOptions po;
  po.threads = threads();
  po.balanced = balanced;
  po.goal_ball_always = goal_ball;
  std::vector<Outcome> outs;
  GalerkinPlanTimes sum;
  for (auto _ : state) {
    for (std::size_t k = 0; k < f.tasks.size(); ++k) {
      GalerkinPlanTimes times;
      const auto t0 = std::chrono::steady_clock::now();
      const PlanResult plan = plan_galerkin(f.tree, ops, f.chain.P, f.lmdp[k], po, &times);
      Outcome o;
      o.seconds = since(t0);
      o.task = f.tasks[k].name;
      o.converged = plan.status == EigenStatus::converged;
      o.residual = plan.levels.empty() ? 0 : plan.levels.front().residual;
      for (const PlannerLevel& lv : plan.levels) o.iterations += lv.iterations;
      o.completed = plan.completed;
      o.nonpositive = plan.nonpositive;
      o.message = plan.message;
      score(f, k, plan.lambda, plan.v, o);
      record(f, "planner", row, o,
             {{"level", level},
              {"bases", f.tree.dim(level)},
              {"completed", plan.completed},
              {"nonpositive", plan.nonpositive},
              {"form_seconds", times.form_seconds},
              {"recursion_seconds", times.recursion_seconds},
              {"solve_seconds", times.solve_seconds},
              {"unpack_seconds", times.unpack_seconds},
              {"completion_seconds", times.completion_seconds},
              {"goal_eigenvalue_seconds", times.goal_eigenvalue_seconds},
              {"goal_eigenvalue_states", times.goal_eigenvalue_states},
              {"region_rows", times.region_rows}});
      sum.form_seconds += times.form_seconds;
      sum.recursion_seconds += times.recursion_seconds;
      sum.solve_seconds += times.solve_seconds;
      sum.unpack_seconds += times.unpack_seconds;
      sum.completion_seconds += times.completion_seconds;
      sum.goal_eigenvalue_seconds += times.goal_eigenvalue_seconds;
      outs.push_back(std::move(o));
    }
    state.SetIterationTime(set_counters(state, outs));
  }
  const double n = static_cast<double>(f.tasks.size());
  state.counters["level"] = level;
  state.counters["bases"] = static_cast<double>(f.tree.dim(level));
  state.counters["form_s"] = sum.form_seconds / n;
  state.counters["recursion_s"] = sum.recursion_seconds / n;
  state.counters["solve_s"] = sum.solve_seconds / n;
  state.counters["unpack_s"] = sum.unpack_seconds / n;
  state.counters["completion_s"] = sum.completion_seconds / n;
  state.counters["goal_lambda_s"] = sum.goal_eigenvalue_seconds / n;
  f.results["planner/" + row] = outs;
}
#endif

double total_seconds(const std::vector<Outcome>& outs) {
  double s = 0;
  for (const Outcome& o : outs) s += o.seconds;
  return s;
}

void BM_Summary(benchmark::State& state, int depth) {
  Fixture& f = *fixtures().at(depth);
  // The baseline: the fastest solver (mean time per task) that converged on every task it ran.
  std::string fastest;
  double fastest_mean = 0;
  for (const auto& [key, outs] : f.results) {
    if (key.rfind("baseline/", 0) != 0 || outs.empty()) continue;
    const bool all =
        std::all_of(outs.begin(), outs.end(), [](const Outcome& o) { return o.converged; });
    const double mean = total_seconds(outs) / static_cast<double>(outs.size());
    if (all && (fastest.empty() || mean < fastest_mean)) {
      fastest = key.substr(9);
      fastest_mean = mean;
    }
  }
  if (fastest.empty()) {
    state.SkipWithError("no baseline converged on every task (run the BM_Baseline rows first)");
    return;
  }
  for (auto _ : state) state.SetIterationTime(fastest_mean);
  state.SetLabel("baseline " + fastest);
  const double baseline_all = fastest_mean * static_cast<double>(f.tasks.size());
  state.counters["baseline_s"] = fastest_mean;
  state.counters["baseline_all_tasks_s"] = baseline_all;
  json row = {{"depth", f.depth},
              {"kind", "summary"},
              {"baseline", fastest},
              {"baseline_seconds_per_task", fastest_mean},
              {"baseline_all_tasks_seconds", baseline_all}};
  if (const auto gb = f.results.find("goal_ball"); gb != f.results.end() && !gb->second.empty()) {
    const double mean = total_seconds(gb->second) / static_cast<double>(gb->second.size());
    state.counters["speedup_goal_ball"] = fastest_mean / mean;
    row["speedup_goal_ball"] = fastest_mean / mean;
  }
#if DWPLAN_SCALE_PLANNER
  for (const std::string& tag : planner_rows()) {
    const auto it = f.results.find("planner/" + tag);
    if (it == f.results.end() || it->second.empty()) continue;
    const double planner = total_seconds(it->second) / static_cast<double>(it->second.size());
    const std::string level_tag = tag.substr(0, tag.find('_'));
    const double with_tree =
        f.tree_seconds + f.ops_seconds[level_tag] + planner * static_cast<double>(f.tasks.size());
    state.counters["speedup_" + tag] = fastest_mean / planner;
    state.counters["tree_plus_tasks_" + tag + "_s"] = with_tree;
    state.counters["tree_plus_tasks_" + tag + "_ratio"] = baseline_all / with_tree;
    row["speedup_" + tag] = fastest_mean / planner;
    row["planner_seconds_per_task_" + tag] = planner;
    row["tree_plus_tasks_seconds_" + tag] = with_tree;
  }
#endif
  table().push_back(row);
}

std::vector<int> depths() {
  const char* env = std::getenv("DWPLAN_BENCH_DEPTHS");
  std::stringstream in(env && *env ? env : "3");
  std::vector<int> out;
  for (std::string item; std::getline(in, item, ',');) out.push_back(std::stoi(item));
  return out;
}

/// DWPLAN_BENCH_TABLE: the rows as JSON, or CSV for a ".csv" path (bench/result_table.hpp).
void write_table() {
  const char* path = std::getenv("DWPLAN_BENCH_TABLE");
  if (!path || !*path) return;
  bench::write_rows(table(), path);
  std::fprintf(stderr, "table: %zu rows -> %s\n", table().size(), path);
}

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  benchmark::AddCustomContext("dwplan_threads", std::to_string(threads()));
  benchmark::AddCustomContext("dwplan_planner", DWPLAN_SCALE_PLANNER ? "galerkin" : "absent");
  for (int depth : depths()) {
    fixtures()[depth] = make_fixture(depth);
    const Fixture& f = *fixtures().at(depth);
    std::fprintf(stderr, "depth %d: %lld states, %lld nonzeros, %d rooms, chain %.1f s\n", depth,
                 static_cast<long long>(f.chain.P.rows()),
                 static_cast<long long>(f.chain.P.nonZeros()), f.world.room_count(),
                 f.chain_seconds);
    const std::string d = std::to_string(depth);
    auto once = [](benchmark::internal::Benchmark* b) {
      b->UseManualTime()->Iterations(1)->Unit(benchmark::kMillisecond);
    };
    once(benchmark::RegisterBenchmark(("BM_Reference/" + d).c_str(), BM_Reference, depth));
    for (PerronSolver s :
         {PerronSolver::power, PerronSolver::arnoldi_spectra, PerronSolver::arnoldi_arpack,
          PerronSolver::lanczos, PerronSolver::shift_invert})
      once(benchmark::RegisterBenchmark(("BM_Baseline/" + d + "/" + to_string(s)).c_str(),
                                        BM_Baseline, depth, s));
#if DWPLAN_SCALE_PLANNER
    once(benchmark::RegisterBenchmark(("BM_GoalBall/" + d).c_str(), BM_GoalBall, depth));
    once(benchmark::RegisterBenchmark(("BM_TreeBuild/" + d).c_str(), BM_TreeBuild, depth));
    for (const std::string& tag : planner_rows())
      once(benchmark::RegisterBenchmark(("BM_Planner/" + d + "/" + tag).c_str(), BM_Planner, depth,
                                        tag));
#endif
    once(benchmark::RegisterBenchmark(("BM_Summary/" + d).c_str(), BM_Summary, depth));
  }
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  write_table();
  return 0;
}
