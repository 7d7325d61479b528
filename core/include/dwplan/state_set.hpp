#pragma once
// A state set: N sampled states of dimension d (1 ≤ d ≤ 12), one state per row.
#include <Eigen/Core>

#include <cstdint>
#include <string>
#include <vector>

namespace dwplan {

/// N × d, row-major so that state n is the contiguous row `states.row(n)`.
using StateSet = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

inline constexpr int kMaxStateDim = 12;

/// Throws InputError naming `what` if the set is empty, has d outside 1…12, or holds NaN/Inf
/// (the message gives the first offending row and column).
void validate_states(const StateSet& states, const std::string& what);

/// Regular grid over the box [lo, hi] with counts[i] ≥ 1 points along axis i (endpoints
/// included; a count of 1 puts the point at the box centre). The first axis varies slowest.
StateSet grid_states(const Eigen::VectorXd& lo, const Eigen::VectorXd& hi,
                     const std::vector<int>& counts);

/// Reads a user's state file: one state per line, values separated by commas and/or whitespace;
/// blank lines and lines starting with '#' are skipped. Errors name the file, line and column.
StateSet read_states(const std::string& path);

/// Writes states as CSV with full precision (round-trips through read_states bit for bit).
void write_states_csv(const StateSet& states, std::ostream& out);

}  // namespace dwplan
