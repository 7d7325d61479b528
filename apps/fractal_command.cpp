// `dwplan fractal`: the fractal example of the paper (Section VI-A) end to end, the README's main
// command. Stages (each a function of fractal_run.hpp, timed, shown by the progress line):
//   world      the fractal rooms world and its samples                   (phase i)
//   chain      the Markov chain P of the single integrator (h, σ)        (phase i)
//   tree       the diffusion wavelet tree of Pᵀ (ε), room/group levels   (phase ii, Algorithm 1);
//              orthonormal at depth ≤ 2, localized above (config basis)
//   reference  the full-resolution solution (shift-invert), balanced and certified when the
//              plain one spans more than double resolves (issue 14)      (phase iii baseline)
//   plan       global planning (Algorithm 2) swept from J down to level 0, so that the per-level
//              table and Fig. 4 cover every level; the global plan is level l of that sweep
//              (identical to a sweep stopped at l, since each level is solved from the coarser
//              one only); on the localized tree the Galerkin pencil planner at the room level
//              (galerkin_planner.hpp; balanced when the reference is)    (phase iii)
//   local      local planning (Algorithm 3) with the robot at the centre of the start room
//              (the furthest-left, uppermost room): |v − v̂| before/after, weighted by the
//              occupancy d^{π*} and on the rooms on the way to the goal  (phase iv, Fig. 5);
//              on the localized tree the balanced Bellman region on v̂ around the robot
//              (bellman_region_refiner.hpp, region_share of the states)
//   control    closed loop on the SDE with receding-horizon control (Proposition 1) from the
//              start room to the goal, `runs` seeded runs per policy: full resolution, global
//              level l, global + local (stationary refinement once, then the Bellman region
//              re-planned every k_LP steps; on the localized tree the Bellman region on v̂
//              re-planned every k_LP steps)                              (phase v)
//   figures    PNG/SVG/PDF figures (fractal_figures.hpp)
//   summary    DIR/values.csv, then DIR/summary.json last (its presence marks a finished run)
//
// The run's state and the stages' functions: fractal_run.hpp (one file per phase); this file
// runs them in order under the progress line and registers the subcommand and its options.
#include <memory>
#include <sstream>
#include <string>
#include <utility>

#include "cli_common.hpp"
#include "fractal_config.hpp"
#include "fractal_run.hpp"
#include "memory_estimate.hpp"
#include "progress.hpp"

namespace dwplan::cli {
namespace {

using fractal::FractalRun;
using fractal::TreeFiles;

// Runs one stage under the progress line and records its wall time.
template <class F>
void stage(FractalRun& run, Progress& progress, const std::string& name, const std::string& detail,
           F&& body) {
  run.timings[name] = run_stage(progress, name, detail, std::forward<F>(body));
}

void run_fractal(const CommonOptions& common, const FractalConfig& config,
                 const TreeFiles& tree_files) {
  MemoryGuard guard("dwplan fractal", common.max_memory);  // before anything is created
  std::int64_t states = config.samples_per_room;
  for (int d = 0; d < config.depth; ++d) states *= 5;
  guard.check(fractal_memory(states, fractal::tree_basis(config) == TreeBasis::localized,
                             !tree_files.load.empty()));
  FractalRun run;
  run.config = config;
  run.common = common;
  run.tree_files = tree_files;
  run.out = std::make_unique<OutputDirectory>(common.out);  // fail before the long stages

  // Weights: rough shares of the depth-2 run time (tree ≈ 70 s of ≈ 100 s).
  Progress progress({{"world", 0.5},
                     {"chain", 5},
                     {"tree", 65},
                     {"reference", 1},
                     {"plan", 20},
                     {"local", 2},
                     {"control", 30},
                     {"figures", 4},
                     {"summary", 0.5}},
                    common.quiet);
  stage(run, progress, "world", "fractal rooms, depth " + std::to_string(config.depth),
        [&] { fractal::build_world(run); });
  stage(run, progress, "chain", std::to_string(run.world().states.rows()) + " states",
        [&] { fractal::build_chain(run); });
  std::ostringstream eps;
  eps << "diffusion wavelets, eps " << config.eps;
  if (!tree_files.load.empty()) eps << " (loading " << tree_files.load << ")";
  stage(run, progress, "tree", eps.str(), [&] { fractal::build_tree(run); });
  stage(run, progress, "reference", "exact solution", [&] { fractal::solve_reference(run); });
  stage(run, progress, "plan", "levels " + std::to_string(fractal::tree_levels(run)) + " to 0",
        [&] { fractal::plan_global(run); });
  stage(run, progress, "local", "Algorithm 3 at the start room", [&] { fractal::plan_local(run); });
  const int policies =
      1 + (run.balanced_used ? 1 : 0) + (run.planned() ? 1 : 0) + (run.has_local() ? 1 : 0);
  stage(run, progress, "control",
        std::to_string(config.runs) + " closed-loop runs x " + std::to_string(policies) +
            " policies" + (config.strict_noise_scale > 0 ? " x 2 wall rules" : ""),
        [&] { fractal::run_closed_loop(run); });
  stage(run, progress, "figures", config.format, [&] { fractal::write_figures(run); });
  stage(run, progress, "summary", "", [&] {
    fractal::write_values_csv(run);
    nlohmann::json summary = fractal::summary_json(run);
    summary["memory"] = guard.json();
    run.out->write_text("summary.json", summary.dump(2) + "\n");
  });
  if (!common.quiet) fractal::print_report(run);
}

}  // namespace

void add_fractal_command(CLI::App& app) {
  auto common = std::make_shared<CommonOptions>();
  CLI::App* command = app.add_subcommand(
      "fractal",
      "The paper's fractal example end to end (Section VI-A): world, chain, tree, global plan "
      "against the exact solution, figures (Figs. 2-4) and DIR/summary.json");
  add_common_options(*command, *common);
  auto binding = std::make_shared<FractalOptionBinding>(*command);
  auto tree_files = std::make_shared<TreeFiles>();
  command->add_option("--tree", tree_files->load,
                      "Load the diffusion wavelet tree from FILE (written by --save-tree or "
                      "`dwplan tree`) instead of building it; it must belong to this run's chain "
                      "and basis (orthonormal: eps and engine too)");
  command->add_option("--save-tree", tree_files->save,
                      "Also save the diffusion wavelet tree to FILE (for --tree)");
  command->callback(
      [common, binding, tree_files] { run_fractal(*common, binding->resolve(), *tree_files); });
}

}  // namespace dwplan::cli
