// Fuzz target: the `dwplan fractal --config` parser (read_fractal_config, apps/fractal_config.cpp).
// An accepted configuration must round-trip through to_json/apply_json and validate again.
#include <string>

#include "dwplan/error.hpp"
#include "fractal_config.hpp"
#include "fuzz_target.hpp"

namespace dwplan::fuzz {

bool parse_input(const std::uint8_t* data, std::size_t size) {
  const std::string& path = write_input_file(data, size, ".config.json");
  cli::FractalConfig config;
  try {
    config = cli::read_fractal_config(path);
  } catch (const InputError&) {
    return false;
  }
  // Past this point an InputError is a finding: the configuration was accepted.
  cli::FractalConfig copy;
  copy.apply_json(config.to_json(), "fuzz round trip");
  copy.validate("fuzz round trip");
  check(copy.to_json() == config.to_json(), "to_json/apply_json round trip");
  return true;
}

}  // namespace dwplan::fuzz
