#pragma once
// The three tiers of failure in dwplan (see docs/design.md):
//   1. InputError      — bad user input; the message names the file/line/field, the value and the
//   bound.
//   2. status enums    — numerical outcomes (not converged, ...), returned, never thrown.
//   3. DWPLAN_DEMAND   — an internal invariant that must hold; failing it is a dwplan bug.
#include <sstream>
#include <stdexcept>
#include <string>

namespace dwplan {

/// Bad user input: a file, a JSON key, an option or a state set that cannot be used as given.
class InputError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// An internal invariant was violated (a bug in dwplan, not in the caller's input).
class InternalError : public std::logic_error {
 public:
  using std::logic_error::logic_error;
};

namespace detail {
[[noreturn]] inline void demand_failed(const char* condition, const char* file, int line,
                                       const std::string& message) {
  std::ostringstream out;
  out << "dwplan internal error: DWPLAN_DEMAND(" << condition << ") failed at " << file << ":"
      << line;
  if (!message.empty()) out << ": " << message;
  throw InternalError(out.str());
}
}  // namespace detail

}  // namespace dwplan

/// Always-on invariant check: DWPLAN_DEMAND(rows == cols, "rows=" << rows << " cols=" << cols).
#define DWPLAN_DEMAND(condition, message_stream)                      \
  do {                                                                \
    if (!(condition)) {                                               \
      std::ostringstream dwplan_demand_message_;                      \
      dwplan_demand_message_ << message_stream;                       \
      ::dwplan::detail::demand_failed(#condition, __FILE__, __LINE__, \
                                      dwplan_demand_message_.str());  \
    }                                                                 \
  } while (false)

/// Input validation: throws dwplan::InputError with the streamed message when condition fails.
#define DWPLAN_REQUIRE(condition, message_stream)                \
  do {                                                           \
    if (!(condition)) {                                          \
      std::ostringstream dwplan_require_message_;                \
      dwplan_require_message_ << message_stream;                 \
      throw ::dwplan::InputError(dwplan_require_message_.str()); \
    }                                                            \
  } while (false)
