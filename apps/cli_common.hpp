#pragma once
// Pieces every dwplan subcommand shares: the common options and the JSON form of summaries.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <string>

#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/planning/multiscale_planner.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "dwplan/planning/task.hpp"

namespace dwplan::cli {

/// Options every subcommand takes (--out, --threads, --quiet, --max-memory).
struct CommonOptions {
  std::string out;
  int threads = 0;
  bool quiet = false;
  /// The memory guard's limit (memory_estimate.hpp: parse_memory_size, memory_limit); "" = the
  /// machine's MemAvailable only, "none" = no guard.
  std::string max_memory;
};

/// Adds --out (required), --threads, --quiet and --max-memory to `command`.
void add_common_options(CLI::App& command, CommonOptions& options);

nlohmann::json to_json(const ErrorStats& stats);
nlohmann::json to_json(const ChainSummary& summary);

/// The per-level accuracy table (plan_accuracy) as the `levels` list of a summary.json.
nlohmann::json to_json(const std::vector<LevelAccuracy>& table);

/// The exact full-resolution baseline of `plan` and `fractal`: shift-invert with a sparse LU at
/// residual ≤ 1e-12; if it does not deliver a converged Perron vector (clustered top eigenvalues
/// can stall it), the dense solver (≤ 3,000 states) and then Arnoldi, each failure warned about on
/// stderr as "dwplan COMMAND: warning: …". Throws std::runtime_error when none converges.
struct ExactReference {
  PerronSolver solver = PerronSolver::shift_invert;  ///< the one that produced `result`
  EigenResult result;
};
ExactReference solve_exact_reference(const TransitionMatrix& P, const Task& task, int threads,
                                     const std::string& command);

/// Wall-clock seconds since the process started dwplan's main().
double elapsed_seconds();

}  // namespace dwplan::cli
