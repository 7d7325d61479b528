// Fuzz target: the world JSON parser (parse_world, core/world/world_json.cpp). An accepted world
// must also answer point and segment queries and round-trip through world_to_json exactly
// (world.hpp: "load_world(save) reproduces the world exactly").
#include <Eigen/Core>

#include <memory>
#include <string>

#include "dwplan/error.hpp"
#include "dwplan/world/world.hpp"
#include "fuzz_target.hpp"

namespace dwplan::fuzz {

bool parse_input(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  std::unique_ptr<World> parsed;
  try {
    parsed = std::make_unique<World>(parse_world(text, "fuzz.json"));
  } catch (const InputError&) {
    return false;
  }
  // Past this point an InputError is a finding: the world was accepted.
  const World& world = *parsed;
  const Eigen::VectorXd lo = world.bounds().lo, hi = world.bounds().hi;
  const Eigen::VectorXd mid = 0.5 * (lo + hi);
  const bool free_mid = world.is_free(mid.data());
  check(!world.segment_free(lo.data(), hi.data()) || world.is_free(lo.data()),
        "segment_free(lo, hi) implies is_free(lo)");
  check(world.clearance(mid.data()) >= 0.0, "clearance is never negative");
  check(free_mid || world.clearance(mid.data()) == 0.0, "clearance is 0 outside free space");
  const std::string saved = world_to_json(world);
  check(world_to_json(parse_world(saved, "fuzz.json (saved)")) == saved,
        "world_to_json round trip");
  return true;
}

}  // namespace dwplan::fuzz
