#include "world_source.hpp"

#include <filesystem>

#include "dwplan/error.hpp"

namespace dwplan::cli {
namespace {

// A directory opens as a stream and reads as an empty file: say what it is instead of reporting a
// syntax error at 1:1 or "no states".
void require_not_directory(const std::string& path, const char* option) {
  DWPLAN_REQUIRE(!std::filesystem::is_directory(path),
                 option << " " << path << ": is a directory, not a file");
}

}  // namespace

void add_world_source_options(CLI::App& command, WorldSourceOptions& options) {
  command.add_option("--world", options.world, "'fractal' or a world JSON file")
      ->capture_default_str();
  command.add_option("--points", options.points,
                     "State file (CSV or whitespace, one state per line) instead of sampling");
  command.add_option("--depth", options.fractal.depth, "Fractal depth L: 5^L rooms")
      ->capture_default_str();
  command
      .add_option("--samples-per-room", options.fractal.samples_per_room,
                  "Fractal samples per room")
      ->capture_default_str();
  command.add_flag("!--iid-samples", options.fractal.stratified,
                   "Fractal: i.i.d. uniform samples per room instead of stratified (one per cell "
                   "of an m x m grid of the room; see datasets/fractal/README.md)");
  command.add_option("--samples", options.samples, "States sampled in a JSON world")
      ->capture_default_str();
  command.add_option("--seed", options.fractal.seed, "Sampling seed")->capture_default_str();
}

WorldSource load_world_source(const WorldSourceOptions& options) {
  WorldSource source;
  if (options.world == "fractal") {
    source.fractal = make_fractal_world(options.fractal);
    source.world = source.fractal->world;
    source.states = source.fractal->states;
  } else {
    require_not_directory(options.world, "--world");
    source.world = load_world(options.world);
    if (options.points.empty()) {
      DWPLAN_REQUIRE(options.samples > 0, "--samples must be positive, got " << options.samples);
      try {
        source.states = sample_free_states(*source.world, options.samples, options.fractal.seed);
      } catch (const InputError& e) {  // e.g. no free space: say which world
        throw InputError("--world " + options.world + ": " + e.what());
      }
    }
  }
  if (!options.points.empty()) {
    require_not_directory(options.points, "--points");
    source.states = read_states(options.points);
    DWPLAN_REQUIRE(source.states.cols() == source.world->dim(),
                   options.points << ": states have dimension " << source.states.cols()
                                  << " but the world has dimension " << source.world->dim());
    // Room/group labels of generated samples do not apply to a user's states: drop them.
    if (source.fractal) {
      source.fractal->states = source.states;
      source.fractal->room.clear();
      source.fractal->group.clear();
    }
  }
  return source;
}

}  // namespace dwplan::cli
