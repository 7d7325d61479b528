#pragma once
// The contract of a dwplan fuzz target (docs/fuzzing.md). Each target defines parse_input for one
// parser: it returns true when the input was accepted, false when the parser refused it with
// dwplan::InputError (the documented outcome for bad input), and lets everything else escape —
// another exception, a failed round-trip check (fuzz::check), a crash or a sanitizer report is a
// finding. The same function runs under libFuzzer (fuzz_entry.cpp) and in the normal test suite
// (replay_main.cpp, which also checks that corpus files named valid_* are accepted and bad_*
// refused, so a stale seed corpus fails the suite instead of silently fuzzing nothing).
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>

namespace dwplan::fuzz {

/// Defined once per target.
bool parse_input(const std::uint8_t* data, std::size_t size);

/// A property that must hold for every accepted input (e.g. a write/read round trip); failing it
/// is a finding, so it must not be an InputError.
class CheckFailed : public std::logic_error {
 public:
  using std::logic_error::logic_error;
};

inline void check(bool condition, const char* what) {
  if (!condition) throw CheckFailed(std::string("fuzz property failed: ") + what);
}

/// For parsers that only read paths: the input written to a file private to this process (its
/// pid in the name, so parallel fuzzing jobs do not share it), removed at exit.
const std::string& write_input_file(const std::uint8_t* data, std::size_t size,
                                    const char* extension);

}  // namespace dwplan::fuzz
