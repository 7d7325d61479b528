// Validation of the N × d state layout every kernel works on.
#include "dwplan/kernels/state_matrix.hpp"

#include <cmath>

#include "dwplan/error.hpp"

namespace dwplan {

void validate_states(const StateSet& states, const std::string& what) {
  DWPLAN_REQUIRE(states.rows() > 0, what << ": the state set is empty (0 states)");
  DWPLAN_REQUIRE(states.cols() >= 1 && states.cols() <= kMaxStateDim,
                 what << ": states have dimension " << states.cols() << ", which must be in 1…"
                      << kMaxStateDim);
  for (Eigen::Index n = 0; n < states.rows(); ++n) {
    for (Eigen::Index i = 0; i < states.cols(); ++i) {
      DWPLAN_REQUIRE(std::isfinite(states(n, i)), what << ": state " << n << ", coordinate " << i
                                                       << " is " << states(n, i)
                                                       << " (not finite)");
    }
  }
}

}  // namespace dwplan
