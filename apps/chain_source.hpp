#pragma once
// How subcommands obtain a Markov chain: built from a world (`--world fractal|FILE.json`, the
// dynamics and chain options), or read back from a `dwplan chain` output directory (`--chain DIR`).
#include <CLI/CLI.hpp>

#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "dwplan/chain/dynamics.hpp"
#include "dwplan/chain/markov_chain.hpp"
#include "memory_estimate.hpp"
#include "world_source.hpp"

namespace dwplan::cli {

struct ChainSourceOptions {
  WorldSourceOptions world;
  ChainOptions chain;
  std::string dynamics = "single";  ///< "single" or "double"
  double sigma = 1.0;
  double gain = 9.81;
  std::string saved_chain;  ///< a `dwplan chain --out` directory to read instead of building
  /// The command's memory guard (memory_estimate.hpp), called by load_chain_source with the
  /// chain's shape once the states are known and before the chain is built (nonzeros per row
  /// estimated), or once a saved chain is read (exact). May throw; unset = no call.
  std::function<void(const ChainShape&)> memory_check;
};

/// Adds the world options and the chain options (--dynamics, --h, --sigma, --radius, ...).
/// `allow_saved` adds --chain DIR.
void add_chain_source_options(CLI::App& command, ChainSourceOptions& options, bool allow_saved);

struct ChainSource {
  /// World and labels. Read from --chain: the fractal world is regenerated when the saved states
  /// are exactly those of the --world fractal options given (default depth and seed), else empty.
  WorldSource world;
  MarkovChain chain;
  std::unique_ptr<Dynamics> dynamics;
  std::vector<int> room, group;  ///< per-state labels when known (fractal), else empty
};

/// The number of distinct labels of ChainSource::room or ::group (max label + 1; 0 when empty).
int label_count(const std::vector<int>& labels);

/// Builds or reads the chain (InputError on bad options and files).
ChainSource load_chain_source(const ChainSourceOptions& options, int threads);

/// The dynamics the options name, for states of dimension `dim`.
std::unique_ptr<Dynamics> make_dynamics(const ChainSourceOptions& options, int dim);

}  // namespace dwplan::cli
