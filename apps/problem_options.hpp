#pragma once
// The problem a solving subcommand works on: a chain (built from a world or read from `dwplan
// chain` output, chain_source.hpp) and a task on it (a task file or the fractal world's goal).
// `plan` and `solve` take the same options, registered here once.
#include <CLI/CLI.hpp>

#include <string>

#include "chain_source.hpp"
#include "dwplan/planning/task.hpp"

namespace dwplan::cli {

struct ProblemOptions {
  ChainSourceOptions source;
  std::string task_file;  ///< empty = the fractal goal task
};

/// Adds the chain source options (with --chain DIR) and --task FILE.json.
void add_problem_options(CLI::App& command, ProblemOptions& options);

/// The task of --task FILE.json on the chain's states, or the fractal world's goal task (q = 0 in
/// the goal disk, 1 elsewhere). InputError when there is neither, or when some state cannot reach
/// the goal (the states of least q) along P: a disconnected world, whose values would be infinite.
Task make_task(const ProblemOptions& options, const ChainSource& source);

}  // namespace dwplan::cli
