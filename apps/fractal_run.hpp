#pragma once
// The state of one `dwplan fractal` run and its stages (the list and the order are in
// fractal_command.cpp's header). Each stage is a function that reads what the earlier ones left
// in FractalRun and adds its own part; the files, one per phase:
//   fractal_model_stages.cpp   world, chain, tree               (phases i, ii)
//   fractal_global_plan.cpp    reference, plan                  (phase iii)
//   fractal_local_stage.cpp    local                            (phase iv)
//   fractal_closed_loop.cpp    control, and its summary entry   (phase v)
//   fractal_figure_stage.cpp   figures
//   fractal_summary.cpp        values.csv, summary.json and the console report
#include <nlohmann/json.hpp>

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cli_common.hpp"
#include "dwplan/chain/dynamics.hpp"
#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/control/closed_loop.hpp"
#include "dwplan/control/passive_transition.hpp"
#include "dwplan/io/atomic_output.hpp"
#include "dwplan/local/local_planner.hpp"
#include "dwplan/planning/desirability_policy.hpp"
#include "dwplan/planning/multiscale_planner.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "dwplan/planning/planning_metrics.hpp"
#include "dwplan/planning/task.hpp"
#include "dwplan/tree/diffusion_wavelet_tree.hpp"
#include "dwplan/world/fractal_world.hpp"
#include "fractal_config.hpp"

namespace dwplan::cli::fractal {

// Reusing the diffusion wavelet tree across runs (the depth-2 tree takes 70–110 s): --tree FILE
// loads a tree saved by --save-tree (or by `dwplan tree`) instead of building it; load_tree checks
// the chain's fingerprint, and the tree's ε and QR engine must equal the run's.
struct TreeFiles {
  std::string load;  // --tree
  std::string save;  // --save-tree
};

// Everything the stages produce, in stage order.
struct FractalRun {
  FractalConfig config;
  CommonOptions common;
  TreeFiles tree_files;
  std::unique_ptr<OutputDirectory> out;
  nlohmann::json timings = nlohmann::json::object();

  std::optional<FractalWorld> fractal;  // set by the world stage
  const FractalWorld& world() const { return *fractal; }
  MarkovChain chain;
  DiffusionWaveletTree tree;
  Eigen::VectorXd stationary;
  int room_level = -1, group_level = -1;
  nlohmann::json localization = nlohmann::json::object();
  Task task;
  PerronSolver exact_solver = PerronSolver::shift_invert;
  EigenResult exact;
  Eigen::VectorXd v;  // exact value −log z
  PlannerOptions planner;
  PlanResult plan;  // levels 0 … J
  std::vector<LevelAccuracy> table;
  FlooredDesirability global;  // ẑ_l, v̂_l of the global plan at level l
  std::vector<std::string> figures;

  // Phases (iv) and (v).
  std::unique_ptr<SingleIntegrator> dynamics;
  ChainOptions chain_options;
  std::unique_ptr<PassiveTransitionModel> passive;
  PlanResult plan_l;  // the global plan as a sweep stopped at level l (the local planner's input)
  std::unique_ptr<LocalPlanner> local;
  LocalPlanResult local_start;  // Algorithm 3 at the start
  std::vector<int> path_rooms;  // rooms from the start room to the goal room
  nlohmann::json local_report = nlohmann::json::object();
  Eigen::VectorXd error_before, error_after;  // |v − v̂ − c| before and after local planning
  struct PolicyRuns {
    std::string name;
    ClosedLoopResult result;
  };
  std::vector<PolicyRuns> closed_loop;         // config.collision, config.noise_scale
  std::vector<PolicyRuns> strict_closed_loop;  // CollisionPolicy::fail, strict_noise_scale
};

// Phases (i) and (ii) (fractal_model_stages.cpp).
void build_world(FractalRun& run);
void build_chain(FractalRun& run);
/// The tree (built, or loaded from --tree and checked against the run's ε and engine), then the
/// room and group levels and the localization of their scaling functions (paper Fig. 2).
void build_tree(FractalRun& run);

// Phase (iii) (fractal_global_plan.cpp).
/// The task q and the exact full-resolution baseline (solve_exact_reference, cli_common.hpp).
void solve_reference(FractalRun& run);
/// Algorithm 2 swept from J down to level 0, its per-level accuracy table, and the global plan
/// at level l.
void plan_global(FractalRun& run);
/// ẑ_j = Φ_j w_j of the sweep with the planner's nonpositive policy (desirability_policy.hpp).
FlooredDesirability desirability_at(const FractalRun& run, int j);
/// v̂_j of the sweep (desirability_at(run, j).v).
Eigen::VectorXd v_hat_at(const FractalRun& run, int j);

/// Phase (iv): Algorithm 3 with the robot at the centre of the start room (paper Fig. 5), three
/// local methods compared in run.local_report (fractal_local_stage.cpp).
void plan_local(FractalRun& run);

/// Phase (v): the closed loops of the three policies (fractal_closed_loop.cpp).
void run_closed_loop(FractalRun& run);
/// The "closed_loop" entry of summary.json.
nlohmann::json closed_loop_json(const FractalRun& run);

/// The figures (fractal_figures.hpp) in the configured format; their names go to run.figures
/// (fractal_figure_stage.cpp).
void write_figures(FractalRun& run);

// Outputs (fractal_summary.cpp).
/// DIR/values.csv: per state x, y, room, group, q, v and v̂_j of level l and the figure levels.
void write_values_csv(const FractalRun& run);
nlohmann::json summary_json(const FractalRun& run);
/// The console report (stdout) after a run that was not --quiet.
void print_report(const FractalRun& run);

}  // namespace dwplan::cli::fractal
