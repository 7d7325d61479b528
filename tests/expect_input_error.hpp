#pragma once
// The bad-input check the newer test files share: `f` must throw dwplan::InputError whose message
// contains `needle` (the field, value or file it names).
#include <gtest/gtest.h>

#include <string>

#include "dwplan/error.hpp"

namespace dwplan::testing {

template <class F>
void expect_input_error(F&& f, const char* needle) {
  try {
    f();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    return;
  }
  ADD_FAILURE() << "no InputError naming " << needle;
}

}  // namespace dwplan::testing
