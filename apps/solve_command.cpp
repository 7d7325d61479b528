// `dwplan solve`: the full-resolution baseline as a command of its own (issue 15) — the task's
// Perron eigenpair λ z = Q P z (eq. lin_Bellman2) by one named solver, balanced when its values
// span more than double precision resolves (issue 14). Never builds or loads a wavelet tree.
// Writes DIR/v.csv, DIR/log_z.csv, DIR/z.csv (by the rule of value_output.hpp) and
// DIR/summary.json (last): λ, residual, status, iterations, mat-vecs, seconds, the balancing
// rounds, the log-form Bellman certificate of v, the v range and the BLAS the run loaded.
#include <chrono>
#include <cmath>
#include <iomanip>
#include <iostream>
#include <memory>
#include <stdexcept>
#include <string>

#include "balanced_reference.hpp"
#include "blas_library.hpp"
#include "chain_source.hpp"
#include "cli_common.hpp"
#include "dwplan/error.hpp"
#include "dwplan/io/atomic_output.hpp"
#include "dwplan/planning/goal_ball_solve.hpp"
#include "dwplan/planning/linear_operator.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "problem_options.hpp"
#include "progress.hpp"
#include "value_output.hpp"

namespace dwplan::cli {
namespace {

struct SolveCommandOptions {
  CommonOptions common;
  ProblemOptions problem;
  std::string solver = "shift-invert";
  double tolerance = 1e-10;
  int max_iterations = EigenOptions{}.max_iterations;
  std::string balanced = "auto";
  double certificate_tolerance = 1e-10;
};

// The CLI's solver names (those of the issue and of SciPy/MATLAB users) to PerronSolver.
PerronSolver parse_solver(const std::string& name) {
  if (name == "power") return PerronSolver::power;
  if (name == "arnoldi") return PerronSolver::arnoldi_spectra;
  if (name == "arpack") return PerronSolver::arnoldi_arpack;
  if (name == "lanczos") return PerronSolver::lanczos;
  if (name == "shift-invert") return PerronSolver::shift_invert;
  DWPLAN_REQUIRE(
      false,
      "--solver " << name
                  << ": expected power, arnoldi, arpack, lanczos, shift-invert or goal-ball");
  return PerronSolver::power;  // unreachable
}

nlohmann::json blas_json(const BlasLibrary& b) {
  return {{"name", b.name},
          {"config", b.config},
          {"threads", b.threads},
          {"libraries", b.libraries},
          {"description", b.describe()}};
}

// The fields every solve's summary.json ends with (the keys are sorted on output).
nlohmann::json run_fields(const Eigen::VectorXd& v, const nlohmann::json& files,
                          const BlasLibrary& blas, double chain_seconds, const MemoryGuard& guard) {
  return {{"v_range", v.maxCoeff() - v.minCoeff()},
          {"v_max", v.maxCoeff()},
          {"files", files},
          {"blas", blas_json(blas)},
          {"chain_seconds", chain_seconds},
          {"memory", guard.json()},
          {"wall_seconds", elapsed_seconds()}};
}

void check_certificate_tolerance(const SolveCommandOptions& o) {
  DWPLAN_REQUIRE(o.certificate_tolerance > 0 && std::isfinite(o.certificate_tolerance),
                 "--certificate-tolerance = " << o.certificate_tolerance << " must be > 0");
}

// The chain and the task of a solve, read under the memory guard (`factorizes`: the solver
// holds a sparse factorization of the chain's size).
struct SolveInput {
  ChainSource source;
  Task task;
  double chain_seconds = 0;
};

SolveInput load_solve_input(const SolveCommandOptions& o, MemoryGuard& guard, bool factorizes,
                            Progress& progress) {
  ChainSourceOptions source_options = o.problem.source;
  source_options.memory_check = [&](const ChainShape& shape) {
    guard.check(solve_memory(shape, factorizes));
  };
  progress.begin("chain", o.problem.source.saved_chain.empty() ? "building" : "reading");
  const auto chain_start = std::chrono::steady_clock::now();
  SolveInput in{load_chain_source(source_options, o.common.threads), Task{}, 0};
  in.task = make_task(o.problem, in.source);
  in.chain_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - chain_start).count();
  return in;
}

// --solver goal-ball (planning/goal_ball_solve.hpp): λ from the goal's Dirichlet balls, every
// other row from the Bellman equation; no eigensolver over |X|, certified like the balanced
// solves. --tolerance and --balanced do not apply (it is balanced by construction).
void run_goal_ball_solve(const SolveCommandOptions& o) {
  check_certificate_tolerance(o);
  DWPLAN_REQUIRE(parse_balance_mode(o.balanced) != BalanceMode::off,
                 "--solver goal-ball is balanced by construction: it cannot run with --balanced "
                 "off (use --balanced auto or on, or another --solver)");
  MemoryGuard guard("dwplan solve", o.common.max_memory);
  Progress progress({{"chain", 1}, {"solve", 1}}, o.common.quiet);
  const SolveInput in = load_solve_input(o, guard, true, progress);
  const TransitionMatrix& P = in.source.chain.P;
  const Task& task = in.task;
  const double chain_seconds = in.chain_seconds;
  progress.begin("solve", "goal ball, " + std::to_string(P.rows()) + " states");
  GoalBallOptions options;
  options.threads = o.common.threads;
  const GoalBallResult g = goal_ball_solve(P, task, options);
  progress.end();
  // A task without a goal is a bad input (exit 2); a ball that fails is a numerical failure.
  DWPLAN_REQUIRE(g.goal_states > 0,
                 "--solver goal-ball: "
                     << g.message << " (task "
                     << (o.problem.task_file.empty() ? std::string("default") : o.problem.task_file)
                     << "; nothing written)");
  if (g.core_rows == 0)
    throw std::runtime_error("solver goal-ball: " + g.message + " (nothing written)");
  const BellmanCertificate certificate = bellman_certificate(P, task, g.v, o.common.threads);
  const bool certified = g.converged && certificate.max_abs <= o.certificate_tolerance;
  const OutputDirectory out(o.common.out);
  const nlohmann::json files = write_value_files(out, g.v, nullptr);
  const BlasLibrary blas = loaded_blas();
  const double v_range = g.v.maxCoeff() - g.v.minCoeff();
  nlohmann::json summary = {{"command", "solve"},
                            {"states", P.rows()},
                            {"nnz", P.nonZeros()},
                            {"h", task.h},
                            {"solver", "goal_ball"},
                            {"threads", o.common.threads},
                            {"status", certified ? "converged" : "not_converged"},
                            {"message", g.message},
                            {"lambda", g.lambda},
                            {"average_cost", average_cost(g.lambda, task.h)},
                            {"goal_states", g.goal_states},
                            {"balls", g.balls},
                            {"ball_states", g.ball_states},
                            {"core_rows", g.core_rows},
                            {"rounds", g.rounds},
                            {"unresolved", g.unresolved},
                            {"factorization", g.method},
                            {"eigenvalue_seconds", g.eigenvalue_seconds},
                            {"completion_seconds", g.completion_seconds},
                            {"seconds", g.seconds},
                            {"certificate", to_json(certificate)},
                            {"certified", certified}};
  summary.update(run_fields(g.v, files, blas, chain_seconds, guard));
  out.write_text("summary.json", summary.dump(2) + "\n");
  if (!certified)
    std::cerr << "dwplan solve: warning: goal ball: " << g.message << ", certificate max |r| "
              << certificate.max_abs << " (tolerance " << o.certificate_tolerance << ")\n";
  if (!o.common.quiet) {
    std::cout << "solve: " << P.rows() << " states, goal ball: lambda " << std::setprecision(12)
              << g.lambda << std::setprecision(3) << " from " << g.balls << " balls (last "
              << g.ball_states << " states, " << g.eigenvalue_seconds << " s), " << g.core_rows
              << " core rows, " << g.rounds << " rounds (" << g.method << ", "
              << g.completion_seconds << " s), " << g.unresolved << " unresolved\n";
    std::cout << "  certificate max |r| " << certificate.max_abs << " (rms " << certificate.rms
              << "), v range " << v_range << "\n";
    std::cout << "  wrote " << o.common.out << "/{v.csv, log_z.csv, summary.json}\n";
  }
}

void run_solve(const SolveCommandOptions& o) {
  if (o.solver == "goal-ball") return run_goal_ball_solve(o);
  // Every option is checked before any work (a refused run writes nothing).
  const PerronSolver solver = parse_solver(o.solver);
  const BalanceMode mode = parse_balance_mode(o.balanced);
  DWPLAN_REQUIRE(o.tolerance > 0 && std::isfinite(o.tolerance),
                 "--tolerance = " << o.tolerance << " must be > 0");
  DWPLAN_REQUIRE(o.max_iterations >= 1,
                 "--max-iterations = " << o.max_iterations << " must be >= 1");
  check_certificate_tolerance(o);

  MemoryGuard guard("dwplan solve", o.common.max_memory);
  // A heartbeat on a terminal (progress.hpp): large balanced solves take minutes.
  Progress progress({{"chain", 1}, {"solve", 5}}, o.common.quiet);
  const SolveInput in = load_solve_input(
      o, guard, solver == PerronSolver::shift_invert || solver == PerronSolver::lanczos, progress);
  const TransitionMatrix& P = in.source.chain.P;
  const Task& task = in.task;
  const double chain_seconds = in.chain_seconds;

  EigenOptions eigen;
  eigen.tolerance = o.tolerance;
  eigen.max_iterations = o.max_iterations;
  eigen.validate(P.rows());
  progress.begin("solve",
                 std::string(to_string(solver)) + ", " + std::to_string(P.rows()) + " states");
  const Eigen::VectorXd weights = task.weights();  // QPOperator keeps a reference
  const QPOperator qp(P, weights, o.common.threads);
  EigenResult plain = solve_perron(solver, qp, eigen);
  const FullSolution s = complete_solution(mode, solver, std::move(plain), P, task, eigen,
                                           o.certificate_tolerance, o.common.threads);
  progress.end();
  if (s.v.size() == 0)
    throw std::runtime_error(std::string("solver ") + to_string(solver) + ": " +
                             to_string(s.status) + ": " + s.message +
                             " (no positive vector, nothing written)");

  const OutputDirectory out(o.common.out);
  const nlohmann::json files = write_value_files(out, s.v, s.balanced ? nullptr : &s.plain.z);
  const BlasLibrary blas = loaded_blas();
  const EigenResult& p = s.plain;
  const double v_range = s.v.maxCoeff() - s.v.minCoeff();
  std::int64_t iterations = p.iterations;
  for (const BalancedRound& r : s.balancing.rounds) iterations += r.iterations;
  nlohmann::json summary = {
      {"command", "solve"},
      {"states", P.rows()},
      {"nnz", P.nonZeros()},
      {"h", task.h},
      {"solver", to_string(solver)},
      {"tolerance", o.tolerance},
      {"max_iterations", o.max_iterations},
      {"threads", o.common.threads},
      {"status", to_string(s.status)},
      {"message", s.message},
      {"lambda", s.lambda},
      {"average_cost", average_cost(s.lambda, task.h)},
      // Of the last eigensolve: the plain one on Q P, or the last balanced round's on B.
      {"residual",
       s.balanced && !s.balancing.rounds.empty() ? s.balancing.rounds.back().residual : p.residual},
      {"iterations", iterations},
      {"matvecs", p.matvecs},  // the plain solve's; balanced rounds count iterations only
      {"seconds", s.seconds},
      {"balanced", s.balanced},
      {"rounds", static_cast<std::int64_t>(s.balancing.rounds.size())},
      {"plain",
       {{"status", to_string(p.status)},
        {"message", p.message},
        {"lambda", p.lambda},
        {"residual", p.residual},
        {"iterations", p.iterations},
        {"matvecs", p.matvecs},
        {"factorizations", p.factorizations},
        {"nonpositive", p.nonpositive},
        {"seconds", p.seconds}}},
      {"balancing", balancing_json(mode, s)},
      {"certificate", to_json(s.certificate)}};
  summary.update(run_fields(s.v, files, blas, chain_seconds, guard));
  out.write_text("summary.json", summary.dump(2) + "\n");

  if (!s.plain.ok() || s.status != EigenStatus::converged)
    std::cerr << "dwplan solve: warning: " << to_string(s.status) << ": " << s.message << "\n";
  // --balanced off on a task whose z = e^-v spans more than the solve resolves (or underflows):
  // the plain solve converged, but its far values are noise; summary.json says so too
  // (balancing.needs_balancing, the certificate).
  if (s.needs_balancing && !s.balanced)
    std::cerr << "dwplan solve: warning: the plain solution does not resolve z = e^-v (min z below "
              << resolve_threshold(o.tolerance) << " max z): v is unreliable far from the goal "
              << "(certificate max |r| " << s.certificate.max_abs
              << "); run with --balanced auto or on\n";
  if (!o.common.quiet) {
    std::cout << "solve: " << P.rows() << " states, " << to_string(solver) << ": "
              << to_string(p.status) << ", lambda " << std::setprecision(12) << p.lambda
              << std::setprecision(3) << ", residual " << p.residual << ", " << p.iterations
              << " iterations, " << p.matvecs << " mat-vecs, " << p.seconds << " s\n";
    if (s.balanced)
      std::cout << "  balanced (" << to_string(s.balanced_solver)
                << "): " << s.balancing.rounds.size() << " rounds, " << to_string(s.status)
                << ", lambda " << std::setprecision(12) << s.lambda << std::setprecision(3) << ", "
                << s.balancing.seconds << " s\n";
    std::cout << "  certificate max |r| " << s.certificate.max_abs << " (rms " << s.certificate.rms
              << "), v range " << v_range << "\n";
    std::cout << "  BLAS: " << blas.describe() << "\n";
    std::cout << "  wrote " << o.common.out << "/{v.csv, log_z.csv"
              << (files["z"].is_null() ? "" : ", z.csv") << ", summary.json}\n";
  }
}

}  // namespace

void add_solve_command(CLI::App& app) {
  auto options = std::make_shared<SolveCommandOptions>();
  CLI::App* command = app.add_subcommand(
      "solve", "Solve a task at full resolution by one eigensolver (the baseline; no tree)");
  add_common_options(*command, options->common);
  add_problem_options(*command, options->problem);
  command
      ->add_option("--solver", options->solver,
                   "power, arnoldi (Spectra), arpack, lanczos (reversible chains), shift-invert "
                   "or goal-ball (no eigensolver over the chain: planning/goal_ball_solve.hpp)")
      ->capture_default_str();
  command
      ->add_option("--tolerance", options->tolerance,
                   "Residual tolerance |QPz - lambda z| / |z| of every eigensolve")
      ->capture_default_str();
  command
      ->add_option("--max-iterations", options->max_iterations,
                   "Iteration budget in the solver's unit (power steps, restarts, solves)")
      ->capture_default_str();
  add_balanced_option(*command, options->balanced);
  command
      ->add_option("--certificate-tolerance", options->certificate_tolerance,
                   "Balanced rounds stop when the log-form Bellman residual max |r| is this small")
      ->capture_default_str();
  command->callback([options] { run_solve(*options); });
}

}  // namespace dwplan::cli
