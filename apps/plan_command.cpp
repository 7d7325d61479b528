// `dwplan plan`: phase (iii) — global planning on compressed MDPs (Algorithm 2) for a task on a
// chain, against the exact full-resolution solution (shift-invert, residual ≤ 1e-12), balanced
// when its values span more than double resolves (--balanced, balanced_reference.hpp).
// Writes the reference's DIR/v.csv, DIR/log_z.csv and DIR/z.csv (the rule of value_output.hpp),
// DIR/q.csv, DIR/v_hat_<j>.csv per written level, DIR/v_hat_refined.csv with --stationary-share,
// and DIR/summary.json (last), which holds the log-form Bellman certificate of the reference and of
// every written v̂ level. With a localized tree (--tree from `dwplan tree`) the Galerkin pencil
// planner solves one level instead, with the reference optional (galerkin_plan.hpp).
#include <cfloat>
#include <iomanip>
#include <iostream>
#include <memory>
#include <stdexcept>

#include "balanced_reference.hpp"
#include "chain_source.hpp"
#include "cli_common.hpp"
#include "dwplan/error.hpp"
#include "dwplan/io/atomic_output.hpp"
#include "dwplan/local/local_planner.hpp"
#include "dwplan/planning/linear_operator.hpp"
#include "dwplan/planning/multiscale_planner.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "dwplan/planning/planning_metrics.hpp"
#include "dwplan/tree/diffusion_wavelet_tree.hpp"
#include "dwplan/tree/tree_io.hpp"
#include "galerkin_plan.hpp"
#include "problem_options.hpp"
#include "value_output.hpp"

namespace dwplan::cli {
namespace {

struct PlanCommandOptions {
  CommonOptions common;
  ProblemOptions problem;
  TreeOptions tree;
  std::string engine = "gram-schmidt";
  std::string tree_file;
  std::string balanced = "auto";
  PlannerOptions planner;
  std::string level_solver = "power";
  std::string nonpositive_policy = "bellman_completion";
  std::vector<int> write_levels;        ///< empty = every solved level
  double stationary_share = 0;          ///< > 0: also the stationary refinement of the level-l plan
  std::string reference = "exact";      ///< "exact" or "none" (localized tree only)
  std::vector<std::string> task_files;  ///< --tasks (localized tree only)
  bool goal_ball = false;               ///< --goal-ball (localized tree, balanced only)
  CLI::Option* level_option = nullptr;  ///< whether --level was given
  CLI::Option* solver_option = nullptr;
};

// `--tree` with a localized tree: the Galerkin planner (galerkin_plan.hpp).
void run_localized_plan(const PlanCommandOptions& o) {
  DWPLAN_REQUIRE(o.stationary_share == 0, "--stationary-share needs an orthonormal tree (--tree "
                                              << o.tree_file << " holds a localized one)");
  DWPLAN_REQUIRE(o.solver_option->count() == 0,
                 "--solver applies to the orthonormal tree's levels; the localized tree's "
                 "Galerkin pencils pick their solver per level (--tree "
                     << o.tree_file << " holds a localized tree)");
  DWPLAN_REQUIRE(!o.goal_ball || o.balanced != "off",
                 "--goal-ball completes the balanced plan: it cannot run with --balanced off");
  GalerkinPlanRequest r;
  r.common = o.common;
  r.problem = o.problem;
  r.tree_file = o.tree_file;
  r.task_files = o.task_files;
  r.balance = parse_balance_mode(o.balanced);
  r.reference = o.reference == "exact";
  r.level = o.level_option->count() > 0 ? o.planner.level : -1;
  r.coarsest = o.planner.coarsest;
  r.tolerance = o.planner.tolerance;
  r.dense_max_size = o.planner.dense_max_size;
  r.nonpositive_policy = parse_nonpositive_policy(o.nonpositive_policy.c_str());
  r.write_levels = o.write_levels;
  r.goal_ball = o.goal_ball;
  run_galerkin_plan(r);
}

// Beyond the paper (LocalPlanOptions::stationary_share, dwplan/local/local_planner.hpp): the
// level-l plan re-solved at full resolution on the states where its optimal chain settles, in one
// eigenproblem on [Φ_l, e_R]. Writes v_hat_refined.csv; returns its summary entry.
nlohmann::json refine_plan(const PlanCommandOptions& o, const DiffusionWaveletTree& tree,
                           const TransitionMatrix& P, const Task& task, const PlanResult& plan,
                           const Eigen::VectorXd& exact_v, double exact_lambda,
                           const OutputDirectory& out) {
  LocalPlanOptions lo;
  lo.method = LocalMethod::bellman_region;
  lo.stationary_share = o.stationary_share;
  lo.k_lp = 1 << plan.level;  // unused by the refinement; the smallest valid horizon
  lo.tolerance = o.planner.tolerance;
  lo.z_floor = o.planner.z_floor;
  lo.nonpositive_policy = o.planner.nonpositive_policy;
  lo.threads = o.common.threads;
  const LocalPlanner refiner(tree, P, task, plan, lo);
  const AugmentedSolution& r = refiner.refinement();
  DWPLAN_REQUIRE(r.status == EigenStatus::converged,
                 "--stationary-share: the refinement did not converge: " << r.message);
  require_finite_values(r.v, "v_hat_refined.csv");
  write_column(out, "v_hat_refined.csv", "v_hat", r.v);
  const ValueErrors e = value_errors(exact_v, r.v);
  return {{"share", o.stationary_share},
          {"level", plan.level},
          {"states", static_cast<std::int64_t>(refiner.stationary_states().size())},
          {"dim", r.dim},
          {"lambda", r.lambda},
          {"lambda_error", eigenvalue_relative_error(exact_lambda, r.lambda)},
          {"rms_v_error", e.rms},
          {"max_v_error", e.max},
          {"nonpositive", r.nonpositive},
          {"certificate", to_json(bellman_certificate(P, task, r.v, o.common.threads))},
          {"seconds", refiner.setup_seconds()}};
}

// The reference desirability for plan_accuracy: the plain solver's z as it is, or e^{−v} of the
// balanced v (max z = 1), which must then be a normal double everywhere (v range ≤ 708).
Eigen::VectorXd reference_desirability(const FullSolution& s) {
  if (!s.balanced) return s.plain.z;
  const Eigen::VectorXd z = (-(s.v.array() - s.v.minCoeff())).exp().matrix();
  DWPLAN_REQUIRE(z.minCoeff() >= DBL_MIN,
                 "plan: the balanced reference's v range "
                     << s.v.maxCoeff() - s.v.minCoeff()
                     << " exceeds what the accuracy table's z = e^-v represents (708); use "
                        "`dwplan solve` for this chain");
  return z;
}

void run_plan(PlanCommandOptions o) {
  const BalanceMode balance_mode = parse_balance_mode(o.balanced);
  if (!o.tree_file.empty() && tree_file_basis(o.tree_file) == TreeBasis::localized)
    return run_localized_plan(o);
  DWPLAN_REQUIRE(
      !o.goal_ball,
      "--goal-ball needs a localized tree (--tree FILE from `dwplan "
      "tree`): "
          << (o.tree_file.empty() ? std::string("no --tree was given")
                                  : "--tree " + o.tree_file + " holds an orthonormal one"));
  DWPLAN_REQUIRE(
      o.task_files.empty(),
      "--tasks needs a localized tree (--tree FILE from `dwplan tree`): "
          << (o.tree_file.empty() ? std::string("no --tree was given")
                                  : "--tree " + o.tree_file + " holds an orthonormal one")
          << "; plan one task at a time with --task FILE");
  DWPLAN_REQUIRE(o.reference == "exact",
                 "--reference none needs a localized tree (--tree FILE from `dwplan tree`): the "
                 "orthonormal plan reports every level against the exact solution");
  MemoryGuard guard("dwplan plan", o.common.max_memory);
  ChainSourceOptions source_options = o.problem.source;
  source_options.memory_check = [&](const ChainShape& shape) {
    guard.check(plan_memory(shape, !o.tree_file.empty()));
  };
  const ChainSource source = load_chain_source(source_options, o.common.threads);
  const TransitionMatrix& P = source.chain.P;
  const Task task = make_task(o.problem, source);  // before the tree: a bad task fails fast

  DiffusionWaveletTree tree;
  if (!o.tree_file.empty()) tree = load_tree_for(o.tree_file, P);

  // The exact baseline (shift-invert, with fallbacks; see cli_common.hpp), balanced when needed.
  const Eigen::VectorXd q_weights = task.weights();
  const FullSolution solution =
      certified_reference(balance_mode, P, task, o.common.threads, "plan");
  const PerronSolver exact_solver = solution.plain_solver;
  const EigenResult& exact = solution.plain;
  const double exact_lambda = solution.lambda;
  const Eigen::VectorXd exact_z = reference_desirability(solution);
  if (o.tree_file.empty()) {  // built after the checks of the reference, the longer step
    TreeOptions tree_options = o.tree;
    tree_options.engine = kernels::qr_engine_from_string(o.engine);
    tree_options.threads = o.common.threads;
    const Eigen::MatrixXd coordinates = source.chain.states;
    tree = DiffusionWaveletTree::build(P, tree_options, &coordinates);
  }

  o.planner.threads = o.common.threads;
  o.planner.solver = o.level_solver == "arnoldi" ? LevelSolver::arnoldi : LevelSolver::power;
  o.planner.cold_start_reference = true;
  o.planner.nonpositive_policy = parse_nonpositive_policy(o.nonpositive_policy.c_str());
  const PlanResult plan = plan_multiscale(tree, P, task, o.planner);
  const std::vector<LevelAccuracy> table =
      plan_accuracy(tree, P, task, plan, exact_lambda, exact_z, o.planner);

  // Checked before the first file is written, so that a refused run leaves DIR as it was.
  std::vector<int> levels = o.write_levels;
  if (levels.empty())
    for (int j = plan.level; j <= plan.coarsest; ++j) levels.push_back(j);
  for (int j : levels)
    DWPLAN_REQUIRE(j >= plan.level && j <= plan.coarsest,
                   "--write-levels: level " << j << " was not solved (levels " << plan.level
                                            << " … " << plan.coarsest << ")");

  const OutputDirectory out(o.common.out);
  const nlohmann::json files =
      write_value_files(out, solution.v, solution.balanced ? nullptr : &exact.z);
  write_column(out, "q.csv", "q", task.q);
  nlohmann::json rows = to_json(table);
  for (int j : levels) {
    const FlooredDesirability fz =
        apply_nonpositive_policy(o.planner.nonpositive_policy, P, q_weights, plan.at(j).lambda,
                                 unpack_to_states(tree, j, plan.at(j).w), o.planner.z_floor);
    const std::string name = "v_hat_" + std::to_string(j) + ".csv";
    require_finite_values(fz.v, name);
    write_column(out, name, "v_hat", fz.v);
    const nlohmann::json certificate =
        to_json(bellman_certificate(P, task, fz.v, o.common.threads));
    for (nlohmann::json& row : rows)
      if (row["level"].get<int>() == j) row["certificate"] = certificate;
  }

  const nlohmann::json refined =
      o.stationary_share > 0 ? refine_plan(o, tree, P, task, plan, solution.v, exact_lambda, out)
                             : nlohmann::json(nullptr);
  const Eigen::VectorXd& v = solution.v;
  const double exact_residual = solution.balanced && !solution.balancing.rounds.empty()
                                    ? solution.balancing.rounds.back().residual
                                    : exact.residual;
  nlohmann::json summary = {
      {"command", "plan"},
      {"h", task.h},
      {"states", P.rows()},
      {"exact",
       {{"solver", to_string(exact_solver)},
        {"status", to_string(solution.status)},
        {"lambda", exact_lambda},
        {"average_cost", average_cost(exact_lambda, task.h)},
        {"residual", exact_residual},
        {"seconds", solution.seconds},
        {"v_range", v.maxCoeff() - v.minCoeff()},
        {"balanced", solution.balanced},
        {"rounds", static_cast<std::int64_t>(solution.balancing.rounds.size())},
        {"balancing", balancing_json(balance_mode, solution)},
        {"certificate", to_json(solution.certificate)},
        {"files", files}}},
      {"plan",
       {{"level", plan.level},
        {"coarsest", plan.coarsest},
        {"status", to_string(plan.status)},
        {"message", plan.message},
        {"lambda", plan.lambda},
        {"nonpositive_policy", to_string(o.planner.nonpositive_policy)},
        {"seconds", plan.seconds},
        {"total_matvecs", plan.total_matvecs},
        {"total_cold_matvecs", plan.total_cold_matvecs}}},
      {"tree_levels", tree.levels()},
      {"levels", rows},
      {"stationary_refinement", refined},
      {"memory", guard.json()},
      {"wall_seconds", elapsed_seconds()}};
  out.write_text("summary.json", summary.dump(2) + "\n");

  if (!o.common.quiet) {
    std::cout << "plan: " << P.rows() << " states, exact lambda " << std::setprecision(12)
              << exact_lambda << " (" << to_string(exact_solver)
              << (solution.balanced ? ", balanced" : "") << ", residual " << std::setprecision(3)
              << exact_residual << ", " << solution.seconds << " s), v range "
              << v.maxCoeff() - v.minCoeff() << ", certificate max |r| "
              << solution.certificate.max_abs << "\n";
    std::cout << " level    dim   rms v err   max v err   lambda err     mean KL  nonpos"
                 "  method  warm it  cold it\n";
    for (const LevelAccuracy& a : table) {
      std::cout << std::setw(6) << a.level << std::setw(7) << a.dim << std::setprecision(3)
                << std::setw(12) << a.rms_v << std::setw(12) << a.max_v << std::setw(13)
                << a.lambda_error << std::setw(12) << a.mean_kl << std::setw(8) << a.nonpositive
                << std::setw(8) << a.method << std::setw(9) << a.iterations << std::setw(9)
                << a.cold_iterations << "\n";
    }
    if (!refined.is_null())
      std::cout << "  stationary refinement at level " << plan.level << ": +"
                << refined["states"].get<std::int64_t>() << " states, lambda err "
                << refined["lambda_error"].get<double>() << ", rms v err "
                << refined["rms_v_error"].get<double>() << " (v_hat_refined.csv)\n";
    std::cout << "  wrote " << o.common.out << (files["z"].is_null() ? "/{" : "/{z.csv, ")
              << "v.csv, log_z.csv, q.csv, v_hat_<j>.csv, summary.json}\n";
  }
}

}  // namespace

void add_plan_command(CLI::App& app) {
  auto options = std::make_shared<PlanCommandOptions>();
  CLI::App* command = app.add_subcommand(
      "plan", "Solve a task by multiscale global planning (phase iii, Algorithm 2)");
  add_common_options(*command, options->common);
  add_problem_options(*command, options->problem);
  command->add_option("--tree", options->tree_file,
                      "A saved tree of this chain: localized (`dwplan tree`, planned by the "
                      "Galerkin pencil planner at one level) or orthonormal (`--basis "
                      "orthonormal`, the sweep over every level); none = build an orthonormal "
                      "tree");
  command
      ->add_option("--reference", options->reference,
                   "exact: also solve at full resolution and report the plan's error; none: the "
                   "plan alone (localized tree only)")
      ->check(CLI::IsMember({"exact", "none"}))
      ->capture_default_str();
  command
      ->add_option("--tasks", options->task_files,
                   "Several task files planned on one loaded tree (localized tree only): task k "
                   "writes DIR/task_<k>/, DIR/summary.json lists them")
      ->expected(1, -1);
  add_balanced_option(*command, options->balanced);
  command->add_flag("--goal-ball", options->goal_ball,
                    "Localized tree, balanced: complete every row from the goal's Dirichlet ball "
                    "(GalerkinPlannerOptions::goal_ball_always): the full-resolution values at the "
                    "cost of one sparse factorization over the states");
  command->add_option("--eps", options->tree.precision, "Tree QR precision epsilon")
      ->capture_default_str();
  command->add_option("--engine", options->engine, "Tree QR engine: gram-schmidt or spqr")
      ->check(CLI::IsMember({"gram-schmidt", "spqr"}))
      ->capture_default_str();
  options->level_option =
      command
          ->add_option("--level", options->planner.level,
                       "Output level l (localized tree: default the room level, see "
                       "apps/galerkin_plan.hpp)")
          ->capture_default_str();
  command
      ->add_option("--coarsest", options->planner.coarsest,
                   "Coarsest level J solved (-1 = the tree's)")
      ->capture_default_str();
  options->solver_option =
      command
          ->add_option("--solver", options->level_solver,
                       "Level solver of the orthonormal tree: power or arnoldi")
          ->check(CLI::IsMember({"power", "arnoldi"}))
          ->capture_default_str();
  command->add_option("--tolerance", options->planner.tolerance, "Residual tolerance per level")
      ->capture_default_str();
  command
      ->add_option("--nonpositive-policy", options->nonpositive_policy,
                   "Entries of z_hat below the floor: bellman_completion (re-solved from the "
                   "Bellman equation) or constant_floor")
      ->check(CLI::IsMember({"bellman_completion", "constant_floor"}))
      ->capture_default_str();
  command->add_option("--write-levels", options->write_levels,
                      "Levels whose v_hat is written (default: all solved)");
  command
      ->add_option(
          "--stationary-share", options->stationary_share,
          "Also refine the level-l plan at full resolution on this share of the states "
          "where its optimal chain settles (0 = off; needs a tree with wavelets). Fractal, "
          "0.04: RMS v error level 8 0.40 -> 0.18, level 10 0.46 -> 0.19, but level 6 "
          "0.50 -> 0.95; check stationary_refinement.rms_v_error in summary.json")
      ->check(CLI::Range(0.0, 0.5))
      ->capture_default_str();
  command->callback([options] { run_plan(*options); });
}

}  // namespace dwplan::cli
