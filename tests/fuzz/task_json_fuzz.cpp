// Fuzz target: the task file parser (read_task_file, apps/task_file.cpp) on a fixed 4 × 4 grid of
// 2-D states in [0, 1]², h = 0.01. An accepted task must pass Task::validate and give finite,
// positive weights exp(−h q).
#include <string>

#include "dwplan/error.hpp"
#include "dwplan/planning/task.hpp"
#include "dwplan/world/state_set.hpp"
#include "fuzz_target.hpp"
#include "task_file.hpp"

namespace dwplan::fuzz {

bool parse_input(const std::uint8_t* data, std::size_t size) {
  static const StateSet states =
      grid_states(Eigen::Vector2d(0.0, 0.0), Eigen::Vector2d(1.0, 1.0), {4, 4});
  const std::string& path = write_input_file(data, size, ".task.json");
  Task task;
  try {
    task = cli::read_task_file(path, states, 0.01);
  } catch (const InputError&) {
    return false;
  }
  // Past this point an InputError is a finding: the task was accepted.
  check(task.q.size() == states.rows(), "one cost per state");
  task.validate(states.rows());
  const Eigen::VectorXd w = task.weights();
  check(w.allFinite() && (w.array() > 0.0).all(), "finite positive weights");
  return true;
}

}  // namespace dwplan::fuzz
