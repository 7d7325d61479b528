#pragma once
// State sets: regular grids, reading and writing state files. The type itself, StateSet (N
// states of dimension 1 ≤ d ≤ 12, one per row), and validate_states live in the kernels layer.
#include <Eigen/Core>

#include <cstdint>
#include <string>
#include <vector>

#include "dwplan/kernels/state_matrix.hpp"

namespace dwplan {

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
