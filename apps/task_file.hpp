#pragma once
// Task files for `dwplan plan --task FILE.json`: the state cost q as regions or per state.
//   {"regions": [{"type": "disk", "center": [x, y], "radius": r, "cost": c},
//                {"type": "box", "lo": [..], "hi": [..], "cost": c}, ...],
//    "default_cost": c0}                    — q(x) = cost of the first region containing x, else c0
//   {"q": [q_0, q_1, ..., q_{N-1}]}        — one value per state, in the chain's state order
#include <string>

#include "dwplan/planning/task.hpp"
#include "dwplan/world/state_set.hpp"

namespace dwplan::cli {

/// Reads the file and evaluates q on `states`. Errors name the file, the key path and the value.
Task read_task_file(const std::string& path, const StateSet& states, double h);

}  // namespace dwplan::cli
