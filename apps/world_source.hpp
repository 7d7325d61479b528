#pragma once
// Where a subcommand's world and states come from: `--world fractal` (the paper's rooms world,
// generated) or `--world FILE.json` (a user's world, sampled or given by --points FILE).
#include <CLI/CLI.hpp>

#include <memory>
#include <optional>
#include <string>

#include "dwplan/world/fractal_world.hpp"
#include "dwplan/world/state_set.hpp"
#include "dwplan/world/world.hpp"

namespace dwplan::cli {

struct WorldSourceOptions {
  std::string world = "fractal";
  std::string points;           ///< optional state file overriding the sampled states
  FractalOptions fractal;       ///< --depth, --samples-per-room, --seed
  std::int64_t samples = 2500;  ///< states sampled in a JSON world
};

void add_world_source_options(CLI::App& command, WorldSourceOptions& options);

struct WorldSource {
  std::optional<FractalWorld> fractal;  ///< set for --world fractal
  std::optional<World> world;
  StateSet states;
  const World* world_ptr() const { return world ? &*world : nullptr; }
};

/// Builds the world and states the options describe (InputError on bad files or values).
WorldSource load_world_source(const WorldSourceOptions& options);

}  // namespace dwplan::cli
