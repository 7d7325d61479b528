#pragma once
// The full-resolution solution of a task, balanced when its values span more than double
// precision resolves (`--balanced auto|on|off` of `dwplan solve` and `dwplan plan`, issue 14).
//
// A plain eigensolve of Q P resolves z = e^{−v} only to ~1e-13 of max z, so beyond v ≈ 28 its v is
// noise (depth-4 fractal: v at the start 34.3 where the certified value is 93.2). The plain solve
// runs first; with --balanced auto (the default) the balanced rounds of
// dwplan/planning/balanced_solve.hpp follow when needs_balancing(plain z, resolve_threshold(τ))
// (min z below the threshold times max z), with the plain v as the first guess v₀; `on` always
// runs them, `off` never. Either way the answer carries the log-form Bellman certificate of its v
// (bellman_certificate.hpp).
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <string>

#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/planning/balanced_solve.hpp"
#include "dwplan/planning/bellman_certificate.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "dwplan/planning/task.hpp"

namespace dwplan::cli {

enum class BalanceMode { automatic, on, off };
/// "auto", "on", "off".
const char* to_string(BalanceMode mode);
/// Parses "auto", "on", "off"; InputError naming --balanced and the value otherwise.
BalanceMode parse_balance_mode(const std::string& value);

/// The share of max z below which a solve to residual τ no longer resolves z:
/// max(1e-9, 1e4 τ). Its noise floor grows with τ — measured on the fractal chains (shift-invert):
/// z flattens out at 2e-12 – 4e-12 at τ = 1e-13 and at 1.7e-9 at τ = 1e-10 (depth 4: plain v range
/// 20.2 where the certified one is 95) — so the fixed default 1e-9 of needs_balancing (right for
/// τ ≤ 1e-13) would not see the depth-4 plain solve at τ = 1e-10 as unresolved. 1e4 τ stays
/// 2–3 digits above the floor; it is both the auto trigger and the balanced rounds'
/// BalancedOptions::resolve_threshold.
double resolve_threshold(double tolerance);

/// Adds --balanced auto|on|off (parsed by parse_balance_mode, so a bad value exits with status 2).
void add_balanced_option(CLI::App& command, std::string& value);

struct FullSolution {
  PerronSolver plain_solver = PerronSolver::shift_invert;
  EigenResult plain;             ///< the plain solve of Q P
  bool needs_balancing = false;  ///< needs_balancing(plain.z); false without a usable plain z
  bool balanced = false;         ///< whether the balanced rounds ran
  PerronSolver balanced_solver = PerronSolver::shift_invert;  ///< their solver
  BalancedResult balancing;                                   ///< set when balanced
  /// The answer: the balanced v, or −log(plain z); min v = 0. Empty when the plain solve gave no
  /// positive vector and no balancing ran.
  Eigen::VectorXd v;
  double lambda = 0;
  EigenStatus status = EigenStatus::not_converged;  ///< balanced: converged iff certified
  std::string message;
  BellmanCertificate certificate;  ///< of v (when v is set)
  double seconds = 0;              ///< plain solve + balanced rounds
};

/// Completes the plain result `plain` (a solve of Q P by `plain_solver` with the options
/// `eigen`) as `mode` says. The balanced rounds use the plain solver with `eigen`, except
/// lanczos, which cannot run on B (its symmetrizing measure underflows exactly when balancing is
/// needed, balanced_solve.hpp): then shift_invert. They stop when the certificate's max |r| is at
/// most `certificate_tolerance`. InputError for bad options.
FullSolution complete_solution(BalanceMode mode, PerronSolver plain_solver, EigenResult plain,
                               const TransitionMatrix& P, const Task& task,
                               const EigenOptions& eigen, double certificate_tolerance,
                               int threads);

/// {"max_abs", "rms", "worst_state", "c"}.
nlohmann::json to_json(const BellmanCertificate& certificate);

/// {"mode", "needs_balancing", "applied", "solver", "rounds", "converged", "message", "seconds",
/// "round_details": [{"status", "lambda", "residual", "iterations", "factorizations",
/// "log_s_range", "unresolved", "slope", "certificate_max", "certificate_rms", "solver_seconds",
/// "seconds"}, ...]}; rounds counts round 0.
nlohmann::json balancing_json(BalanceMode mode, const FullSolution& solution);

/// The certified reference of `dwplan plan`: solve_exact_reference (cli_common.hpp, residual
/// 1e-12), then complete_solution with the certificate tolerance 1e-10. Throws
/// std::runtime_error when it yields no value; a balanced solve that did not certify is warned
/// about on stderr as "dwplan COMMAND: warning: …" and returned.
FullSolution certified_reference(BalanceMode mode, const TransitionMatrix& P, const Task& task,
                                 int threads, const std::string& command);

}  // namespace dwplan::cli
