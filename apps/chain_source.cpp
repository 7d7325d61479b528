#include "chain_source.hpp"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "dwplan/error.hpp"
#include "dwplan/io/matrix_market.hpp"

namespace dwplan::cli {
namespace {

// labels.csv as written by `dwplan chain`: header "room,group", then one "room,group" per state.
void read_labels(const std::string& path, std::int64_t states, std::vector<int>& room,
                 std::vector<int>& group) {
  std::ifstream in(path);
  if (!in.good()) return;  // labels are optional
  std::string line;
  std::getline(in, line);
  DWPLAN_REQUIRE(line == "room,group",
                 path << ":1: expected header 'room,group', got '" << line << "'");
  long line_number = 1;
  while (std::getline(in, line)) {
    ++line_number;
    if (line.empty()) continue;
    std::istringstream fields(line);
    int r = -1, g = -1;
    char comma = 0;
    DWPLAN_REQUIRE(fields >> r >> comma >> g && comma == ',' && r >= 0 && g >= 0,
                   path << ":" << line_number << ": expected 'room,group', got '" << line << "'");
    room.push_back(r);
    group.push_back(g);
  }
  DWPLAN_REQUIRE(static_cast<std::int64_t>(room.size()) == states,
                 path << ": " << room.size() << " labels for " << states << " states");
}

}  // namespace

std::unique_ptr<Dynamics> make_dynamics(const ChainSourceOptions& o, int dim) {
  if (o.dynamics == "single") return std::make_unique<SingleIntegrator>(dim, o.sigma);
  DWPLAN_REQUIRE(dim == 2, "--dynamics double needs 2-D states (r, v), got dimension " << dim);
  return std::make_unique<DoubleIntegrator>(o.gain, o.sigma);
}

void add_chain_source_options(CLI::App& command, ChainSourceOptions& options, bool allow_saved) {
  add_world_source_options(command, options.world);
  if (allow_saved) {
    command.add_option("--chain", options.saved_chain,
                       "Read the chain from a `dwplan chain --out` directory instead of building");
  }
  command.add_option("--dynamics", options.dynamics, "single (integrator) or double")
      ->check(CLI::IsMember({"single", "double"}))
      ->capture_default_str();
  command.add_option("--h", options.chain.h, "Time step h")->capture_default_str();
  command.add_option("--sigma", options.sigma, "Noise level sigma")->capture_default_str();
  command.add_option("--gain", options.gain, "Double-integrator gain (g)")->capture_default_str();
  command
      .add_option("--radius", options.chain.mahalanobis_radius,
                  "Gaussian truncation radius (Mahalanobis)")
      ->capture_default_str();
  command
      .add_option("--kde-bandwidth", options.chain.kde.bandwidth,
                  "KDE bandwidth (0 = median distance to the 8th neighbour)")
      ->capture_default_str();
  command.add_flag("!--no-importance-weights", options.chain.importance_weights,
                   "Do not divide by the sample density");
  command.add_flag("--self-loops", options.chain.allow_self_loops,
                   "Give isolated states a self-loop instead of failing");
}

ChainSource load_chain_source(const ChainSourceOptions& o, int threads) {
  ChainSource source;
  if (!o.saved_chain.empty()) {
    namespace fs = std::filesystem;
    const fs::path dir(o.saved_chain);
    DWPLAN_REQUIRE(fs::is_directory(dir), "--chain " << o.saved_chain << ": not a directory");
    source.chain.states = read_states((dir / "states.csv").string());
    source.chain.P = read_matrix_market_file((dir / "P.mtx").string());
    DWPLAN_REQUIRE(source.chain.P.rows() == source.chain.states.rows() &&
                       source.chain.P.cols() == source.chain.states.rows(),
                   o.saved_chain << ": P.mtx is " << source.chain.P.rows() << " x "
                                 << source.chain.P.cols() << " but states.csv has "
                                 << source.chain.states.rows() << " states");
    // The tree checks P itself, `solve` and `plan --tree` would not: a P edited or damaged
    // by hand is refused here, naming the file.
    try {
      validate_transition_matrix(source.chain.P);
    } catch (const InputError& e) {
      throw InputError((dir / "P.mtx").string() + ": " + e.what());
    }
    source.chain.summary.states = source.chain.P.rows();
    source.chain.summary.dim = source.chain.states.cols();
    source.chain.summary.nnz = source.chain.P.nonZeros();
    if (o.memory_check)
      o.memory_check({source.chain.P.rows(),
                      static_cast<double>(source.chain.P.nonZeros()) /
                          static_cast<double>(std::max<Eigen::Index>(source.chain.P.rows(), 1)),
                      /*built=*/false});
    read_labels((dir / "labels.csv").string(), source.chain.P.rows(), source.room, source.group);
    source.dynamics = make_dynamics(o, static_cast<int>(source.chain.states.cols()));
    // A saved fractal chain: regenerate its world (cheap) so that tasks can use its goal, after
    // checking that the saved states are exactly the ones these fractal options generate.
    if (o.world.world == "fractal" && o.world.points.empty()) {
      WorldSource world = load_world_source(o.world);
      if (world.states.rows() == source.chain.states.rows() &&
          world.states == source.chain.states) {
        source.world = std::move(world);
      }
    }
    return source;
  }
  source.world = load_world_source(o.world);
  ChainOptions chain_options = o.chain;
  chain_options.threads = threads;
  chain_options.kde.threads = threads;
  source.dynamics = make_dynamics(o, static_cast<int>(source.world.states.cols()));
  if (o.memory_check)
    o.memory_check({source.world.states.rows(),
                    estimate_nnz_per_row(source.world.states, *source.dynamics, chain_options),
                    /*built=*/true});
  source.chain = build_markov_chain(source.world.states, *source.dynamics, source.world.world_ptr(),
                                    chain_options);
  if (source.world.fractal) {
    source.room = source.world.fractal->room;
    source.group = source.world.fractal->group;
  }
  return source;
}

int label_count(const std::vector<int>& labels) {
  int count = 0;
  for (int label : labels) count = std::max(count, label + 1);
  return count;
}

}  // namespace dwplan::cli
