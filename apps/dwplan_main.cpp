// dwplan — command-line front end. Each subcommand lives in its own *_command.cpp and writes its
// results into --out DIR, with DIR/summary.json written last.
#include <CLI/CLI.hpp>

#include <exception>
#include <iostream>

#include "dwplan/error.hpp"
#include "dwplan/io/atomic_output.hpp"

namespace dwplan::cli {
void add_chain_command(CLI::App& app);
void add_tree_command(CLI::App& app);
void add_plan_command(CLI::App& app);
void add_solve_command(CLI::App& app);
void add_fractal_command(CLI::App& app);
void add_quadrotor_command(CLI::App& app);
}  // namespace dwplan::cli

int main(int argc, char** argv) {
  dwplan::install_interrupt_cleanup();
  CLI::App app{"dwplan: multiscale stochastic optimal control with diffusion wavelets"};
  app.require_subcommand(1);
  dwplan::cli::add_chain_command(app);
  dwplan::cli::add_tree_command(app);
  dwplan::cli::add_plan_command(app);
  dwplan::cli::add_solve_command(app);
  dwplan::cli::add_fractal_command(app);
  dwplan::cli::add_quadrotor_command(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help and --version exit 0; every refused option (unknown, unconvertible, out of a
    // validator's range, missing) is bad input like any other: CLI11's message, status 2 rather
    // than CLI11's own 105–109 (docs/design.md "Errors").
    const int status = app.exit(e);
    return status == 0 ? 0 : 2;
  } catch (const dwplan::InputError& e) {
    std::cerr << "dwplan: error: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "dwplan: failed: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
