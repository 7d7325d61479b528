#include "problem_options.hpp"

#include <sstream>
#include <vector>

#include "dwplan/error.hpp"
#include "task_file.hpp"

namespace dwplan::cli {
namespace {

// Every state must be able to reach the goal, the states of least cost: from a state that cannot,
// z = 0 and v = ∞ (the Perron vector vanishes there), and the eigensolvers stall or return a
// vector with zeros. A world split in parts by its walls is the usual cause, or a goal in a part
// without samples. A search backwards from the goal over Pᵀ, each state visited once, O(nnz).
void require_goal_reachable(const TransitionMatrix& P, const Task& task, const StateSet& states,
                            const std::string& task_name) {
  const Eigen::Index n = P.rows();
  const double q_min = task.q.minCoeff();
  const TransitionMatrix into = P.transpose();  // row j: the states i with P(i, j) > 0
  std::vector<char> reaches(static_cast<std::size_t>(n), 0);
  std::vector<Eigen::Index> frontier;
  for (Eigen::Index i = 0; i < n; ++i)
    if (task.q[i] == q_min) {
      reaches[static_cast<std::size_t>(i)] = 1;
      frontier.push_back(i);
    }
  while (!frontier.empty()) {
    const Eigen::Index j = frontier.back();
    frontier.pop_back();
    for (TransitionMatrix::InnerIterator it(into, j); it; ++it)
      if (it.value() > 0 && !reaches[static_cast<std::size_t>(it.index())]) {
        reaches[static_cast<std::size_t>(it.index())] = 1;
        frontier.push_back(it.index());
      }
  }
  Eigen::Index unreached = 0, first = -1;
  for (Eigen::Index i = 0; i < n; ++i)
    if (!reaches[static_cast<std::size_t>(i)] && unreached++ == 0) first = i;
  std::ostringstream at;
  if (unreached > 0)
    for (Eigen::Index k = 0; k < states.cols(); ++k) at << (k ? ", " : "") << states(first, k);
  DWPLAN_REQUIRE(unreached == 0,
                 task_name << ": " << unreached << " of " << n
                           << " states cannot reach the goal (the states of least cost, q = "
                           << q_min << "), e.g. state " << first << " at (" << at.str()
                           << "): the chain is disconnected (a wall without a door, or too few "
                              "samples), no path leads from there to the goal");
}

}  // namespace

void add_problem_options(CLI::App& command, ProblemOptions& options) {
  add_chain_source_options(command, options.source, /*allow_saved=*/true);
  command.add_option("--task", options.task_file,
                     "Task JSON: cost regions or one q per state (default: the fractal goal)");
}

Task make_task(const ProblemOptions& o, const ChainSource& source) {
  Task task;
  if (!o.task_file.empty()) {
    task = read_task_file(o.task_file, source.chain.states, o.source.chain.h);
  } else {
    DWPLAN_REQUIRE(source.world.fractal.has_value(),
                   "--task FILE.json is required unless --world fractal (whose goal defines q)");
    task.h = o.source.chain.h;
    task.q = source.world.fractal->cost(source.chain.states);
    task.validate(source.chain.states.rows());
  }
  require_goal_reachable(source.chain.P, task, source.chain.states,
                         o.task_file.empty() ? "the fractal goal task" : "--task " + o.task_file);
  return task;
}

}  // namespace dwplan::cli
