// Fuzz target: the state file parser (read_states, core/world/state_set.cpp: CSV and
// whitespace-separated). An accepted set must hold finite values of a dimension in 1…12 and
// round-trip bit for bit through write_states_csv (state_set.hpp).
#include <cstring>
#include <sstream>
#include <string>

#include "dwplan/error.hpp"
#include "dwplan/world/state_set.hpp"
#include "fuzz_target.hpp"

namespace dwplan::fuzz {

bool parse_input(const std::uint8_t* data, std::size_t size) {
  const std::string& path = write_input_file(data, size, ".states");
  StateSet states;
  try {
    states = read_states(path);
  } catch (const InputError&) {
    return false;
  }
  check(states.rows() >= 1 && states.cols() >= 1 && states.cols() <= kMaxStateDim,
        "1 … kMaxStateDim values per state");
  check(states.allFinite(), "finite values");
  std::ostringstream csv;
  write_states_csv(states, csv);
  const std::string text = csv.str();
  const StateSet again = read_states(
      write_input_file(reinterpret_cast<const std::uint8_t*>(text.data()), text.size(), ".states"));
  check(again.rows() == states.rows() && again.cols() == states.cols() &&
            std::memcmp(again.data(), states.data(), sizeof(double) * states.size()) == 0,
        "write_states_csv/read_states round trip is bitwise");
  return true;
}

}  // namespace dwplan::fuzz
