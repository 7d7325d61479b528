#pragma once
// Pieces every dwplan subcommand shares: the common options and the JSON form of summaries.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <string>

#include "dwplan/markov_chain.hpp"

namespace dwplan::cli {

/// Options every subcommand takes (--out, --threads, --quiet).
struct CommonOptions {
  std::string out;
  int threads = 0;
  bool quiet = false;
};

/// Adds --out (required), --threads and --quiet to `command`.
void add_common_options(CLI::App& command, CommonOptions& options);

nlohmann::json to_json(const ErrorStats& stats);
nlohmann::json to_json(const ChainSummary& summary);

/// Wall-clock seconds since the process started dwplan's main().
double elapsed_seconds();

}  // namespace dwplan::cli
