#include "balanced_reference.hpp"

#include <algorithm>
#include <cmath>
#include <iostream>
#include <stdexcept>
#include <utility>

#include "cli_common.hpp"
#include "dwplan/error.hpp"

namespace dwplan::cli {
namespace {

// A plain z from which v = −log z can be taken: non-empty, finite and positive throughout.
bool usable(const Eigen::VectorXd& z) {
  if (z.size() == 0) return false;
  for (Eigen::Index n = 0; n < z.size(); ++n)
    if (!(std::isfinite(z[n]) && z[n] > 0)) return false;
  return true;
}

}  // namespace

double resolve_threshold(double tolerance) { return std::max(1e-9, 1e4 * tolerance); }

const char* to_string(BalanceMode mode) {
  switch (mode) {
    case BalanceMode::automatic:
      return "auto";
    case BalanceMode::on:
      return "on";
    case BalanceMode::off:
      return "off";
  }
  return "?";
}

BalanceMode parse_balance_mode(const std::string& value) {
  if (value == "auto") return BalanceMode::automatic;
  if (value == "on") return BalanceMode::on;
  if (value == "off") return BalanceMode::off;
  DWPLAN_REQUIRE(false, "--balanced " << value << ": expected auto, on or off");
  return BalanceMode::off;  // unreachable
}

void add_balanced_option(CLI::App& command, std::string& value) {
  command
      .add_option("--balanced", value,
                  "Balanced full-resolution solve (issue 14): auto = when the plain z spans more "
                  "than its solve resolves (min z < max(1e-9, 1e4 tolerance) max z), on, off")
      ->capture_default_str();
}

FullSolution complete_solution(BalanceMode mode, PerronSolver plain_solver, EigenResult plain,
                               const TransitionMatrix& P, const Task& task,
                               const EigenOptions& eigen, double certificate_tolerance,
                               int threads) {
  FullSolution s;
  s.plain_solver = plain_solver;
  s.plain = std::move(plain);
  s.seconds = s.plain.seconds;
  const bool have_plain = usable(s.plain.z);
  const double threshold = resolve_threshold(eigen.tolerance);
  s.needs_balancing = have_plain && needs_balancing(s.plain.z, threshold);
  s.balanced = mode == BalanceMode::on ||
               (mode == BalanceMode::automatic && s.plain.ok() && s.needs_balancing);
  if (!s.balanced) {
    s.lambda = s.plain.lambda;
    s.status = s.plain.status;
    s.message = s.plain.message;
    if (have_plain) {
      s.v = value_from_desirability(s.plain.z);
      s.certificate = bellman_certificate(P, task, s.v, threads);
    }
    return s;
  }
  BalancedOptions bo;
  bo.eigen = eigen;
  bo.certificate_tolerance = certificate_tolerance;
  bo.resolve_threshold = threshold;
  bo.threads = threads;
  // The plain v is the first guess v₀; without a positive plain z, round 0 is the plain solve.
  if (have_plain) bo.initial_value = value_from_desirability(s.plain.z);
  s.balanced_solver =
      plain_solver == PerronSolver::lanczos ? PerronSolver::shift_invert : plain_solver;
  s.balancing = balanced_solve(s.balanced_solver, P, task, bo);
  s.seconds += s.balancing.seconds;
  s.v = s.balancing.v;
  s.lambda = s.balancing.lambda;
  s.certificate = s.balancing.certificate;
  s.message = s.balancing.message;
  if (s.balancing.converged) {
    s.status = EigenStatus::converged;
  } else {
    const EigenStatus last =
        s.balancing.rounds.empty() ? EigenStatus::not_converged : s.balancing.rounds.back().status;
    s.status = last == EigenStatus::converged ? EigenStatus::not_converged : last;
  }
  if (s.v.size() != P.rows()) s.v.resize(0);  // no round produced a value
  return s;
}

nlohmann::json to_json(const BellmanCertificate& c) {
  return {{"max_abs", c.max_abs}, {"rms", c.rms}, {"worst_state", c.worst_state}, {"c", c.c}};
}

nlohmann::json balancing_json(BalanceMode mode, const FullSolution& s) {
  nlohmann::json rounds = nlohmann::json::array();
  for (const BalancedRound& r : s.balancing.rounds) {
    rounds.push_back({{"status", to_string(r.status)},
                      {"lambda", r.lambda},
                      {"residual", r.residual},
                      {"iterations", r.iterations},
                      {"factorizations", r.factorizations},
                      {"log_s_range", r.log_s_range},
                      {"unresolved", r.unresolved},
                      {"slope", r.slope},
                      {"certificate_max", r.certificate_max},
                      {"certificate_rms", r.certificate_rms},
                      {"solver_seconds", r.solver_seconds},
                      {"seconds", r.seconds}});
  }
  return {{"mode", to_string(mode)},
          {"needs_balancing", s.needs_balancing},
          {"applied", s.balanced},
          {"solver", s.balanced ? nlohmann::json(to_string(s.balanced_solver)) : nullptr},
          {"rounds", static_cast<std::int64_t>(s.balancing.rounds.size())},
          {"converged", s.balanced ? nlohmann::json(s.balancing.converged) : nullptr},
          {"message", s.balancing.message},
          {"seconds", s.balancing.seconds},
          {"round_details", rounds}};
}

FullSolution certified_reference(BalanceMode mode, const TransitionMatrix& P, const Task& task,
                                 int threads, const std::string& command) {
  ExactReference reference = solve_exact_reference(P, task, threads, command);
  EigenOptions eigen;
  eigen.tolerance = 1e-12;  // that of solve_exact_reference
  FullSolution solution = complete_solution(mode, reference.solver, std::move(reference.result), P,
                                            task, eigen, /*certificate_tolerance=*/1e-10, threads);
  if (solution.v.size() != P.rows())
    throw std::runtime_error("the balanced reference solve produced no value: " + solution.message);
  if (solution.status != EigenStatus::converged)
    std::cerr << "dwplan " << command
              << ": warning: balanced reference: " << to_string(solution.status) << ": "
              << solution.message << "\n";
  return solution;
}

}  // namespace dwplan::cli
