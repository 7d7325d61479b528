#pragma once
// The layout of a state set, shared by every kernel and every phase: N sampled states of
// dimension d (1 ≤ d ≤ 12), one state per row. Grids and state files are in
// dwplan/world/state_set.hpp.
#include <Eigen/Core>

#include <string>

namespace dwplan {

/// N × d, row-major so that state n is the contiguous row `states.row(n)`.
using StateSet = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

inline constexpr int kMaxStateDim = 12;

/// Throws InputError naming `what` if the set is empty, has d outside 1…12, or holds NaN/Inf
/// (the message gives the first offending row and column).
void validate_states(const StateSet& states, const std::string& what);

}  // namespace dwplan
