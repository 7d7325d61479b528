#include "problem_options.hpp"

#include "dwplan/error.hpp"
#include "task_file.hpp"

namespace dwplan::cli {

void add_problem_options(CLI::App& command, ProblemOptions& options) {
  add_chain_source_options(command, options.source, /*allow_saved=*/true);
  command.add_option("--task", options.task_file,
                     "Task JSON: cost regions or one q per state (default: the fractal goal)");
}

Task make_task(const ProblemOptions& o, const ChainSource& source) {
  if (!o.task_file.empty())
    return read_task_file(o.task_file, source.chain.states, o.source.chain.h);
  DWPLAN_REQUIRE(source.world.fractal.has_value(),
                 "--task FILE.json is required unless --world fractal (whose goal defines q)");
  Task task;
  task.h = o.source.chain.h;
  task.q = source.world.fractal->cost(source.chain.states);
  task.validate(source.chain.states.rows());
  return task;
}

}  // namespace dwplan::cli
