// libFuzzer's entry point: one call of the target's parse_input per input (fuzz_target.hpp).
#include "fuzz_target.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  dwplan::fuzz::parse_input(data, size);
  return 0;
}
