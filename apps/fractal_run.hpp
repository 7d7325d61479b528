#pragma once
// The state of one `dwplan fractal` run and its stages (the list and the order are in
// fractal_command.cpp's header). Each stage is a function that reads what the earlier ones left
// in FractalRun and adds its own part; the files, one per phase:
//   fractal_model_stages.cpp   world, chain, tree               (phases i, ii)
//   fractal_reference_stage.cpp  reference (plain and balanced)  (phase iii baseline)
//   fractal_global_plan.cpp    plan, and the planner per tree kind (plan_on_tree)  (phase iii)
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
#include "dwplan/local/bellman_region_refiner.hpp"
#include "dwplan/local/local_planner.hpp"
#include "dwplan/planning/balanced_solve.hpp"
#include "dwplan/planning/bellman_certificate.hpp"
#include "dwplan/planning/desirability_policy.hpp"
#include "dwplan/planning/galerkin_planner.hpp"
#include "dwplan/planning/multiscale_planner.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "dwplan/planning/planning_metrics.hpp"
#include "dwplan/planning/task.hpp"
#include "dwplan/tree/diffusion_wavelet_tree.hpp"
#include "dwplan/tree/localized_tree.hpp"
#include "dwplan/tree/tree_io.hpp"
#include "dwplan/world/fractal_world.hpp"
#include "fractal_config.hpp"

namespace dwplan::cli::fractal {

// Reusing the diffusion wavelet tree across runs (the depth-2 tree takes 70–110 s): --tree FILE
// loads a tree saved by --save-tree (or by `dwplan tree`) instead of building it; the file's basis
// kind must be the run's (tree_basis), load_tree checks the chain's fingerprint, and the tree's
// options must equal the run's (orthonormal: ε and QR engine; localized: the default precision).
struct TreeFiles {
  std::string load;  // --tree
  std::string save;  // --save-tree
};

// The Galerkin planner's run on the localized tree (plan_on_tree): its options, where the task's
// time went and the task-independent operators' build time.
struct GalerkinReport {
  GalerkinPlannerOptions options;
  GalerkinPlanTimes times;
  double build_seconds = 0;  // GalerkinOperators::build (once per tree and level)
  double plan_seconds = 0;   // plan_galerkin (the task's part)
  std::string level_rule;    // why this level (room level, or the configured one)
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
  /// The basis the run plans on (tree_basis(config)); exactly one of the two trees is built.
  TreeBasis basis = TreeBasis::orthonormal;
  DiffusionWaveletTree tree;               // basis == orthonormal
  std::optional<LocalizedTree> localized;  // basis == localized
  Eigen::VectorXd stationary;
  int room_level = -1, group_level = -1;
  nlohmann::json localization = nlohmann::json::object();
  Task task;
  // The reference (fractal_reference_stage.cpp): the plain solve, and the balanced one when
  // config.balanced asks for it (balanced_used). v is the certified value, z_reference = e^{−v}
  // shifted to max 1 (never 0: the certified v spans ≈ 95 at depth 4, far from underflow).
  PerronSolver exact_solver = PerronSolver::shift_invert;
  EigenResult exact;        // the plain solve (solve_exact_reference)
  Eigen::VectorXd v_plain;  // −log of the plain z
  BellmanCertificate plain_certificate;
  bool balanced_used = false;
  std::string balanced_reason;   // why the run balanced or not
  BalancedResult balanced;       // when balanced_used
  Eigen::VectorXd v;             // the certified value: balanced.v, else v_plain
  double lambda = 0;             // its eigenvalue
  Eigen::VectorXd z_reference;   // e^{−(v − min v)}
  Eigen::Index start_state = 0;  // the sample nearest the start (the robot's x_0)
  PlannerOptions planner;
  /// Why the global (and so the local) planning was not run on this tree ("" = it was).
  std::string global_skipped;
  bool planned() const { return global_skipped.empty(); }
  /// Orthonormal tree: the sweep, levels 0 … J. Localized tree: the Galerkin plan, levels l … J
  /// (its PlanResult::v is v̂_l; z may underflow when balanced, so it is not used).
  PlanResult plan;
  std::vector<LevelAccuracy> table;  // orthonormal tree only (plan_accuracy)
  FlooredDesirability global;        // ẑ_l, v̂_l of the global plan at level l (orthonormal)
  GalerkinReport galerkin;           // localized tree
  /// v̂_l of the global plan on either tree (finite): the closed loop's and values.csv's input.
  Eigen::VectorXd global_v;
  std::vector<std::string> figures;

  // Phases (iv) and (v).
  std::unique_ptr<SingleIntegrator> dynamics;
  ChainOptions chain_options;
  std::unique_ptr<PassiveTransitionModel> passive;
  PlanResult plan_l;  // the global plan as a sweep stopped at level l (the local planner's input)
  std::unique_ptr<LocalPlanner> local;
  /// The localized tree's local planner: the balanced Bellman region on v̂ around the robot
  /// (local/bellman_region_refiner.hpp); the "global + local" policy when `local` is null.
  std::unique_ptr<BellmanRegionRefiner> region_refiner;
  bool has_local() const { return local || region_refiner; }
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
/// The tree of run.basis (built, or loaded from --tree and checked against the run's basis and
/// options), then the room and group levels and the localization of their scaling functions
/// (paper Fig. 2).
void build_tree(FractalRun& run);
/// The unpacked Φ_j, J and |X_j| of whichever tree the run built.
const SparseMatrixD& scaling_functions(const FractalRun& run, int j);
int tree_levels(const FractalRun& run);
std::int64_t tree_dim(const FractalRun& run, int j);

/// The basis of config.basis ("auto": orthonormal at depth ≤ 2, localized at depth ≥ 3).
TreeBasis tree_basis(const FractalConfig& config);

// Phase (iii), the reference (fractal_reference_stage.cpp).
/// The task q, the plain full-resolution solve (solve_exact_reference, cli_common.hpp) and, when
/// config.balanced is "on" or ("auto" and needs_balancing(plain z, resolve_threshold(1e-12)), or
/// a plain z with entries ≤ 0), the balanced rounds from the plain v (issue 14), both through
/// complete_solution (balanced_reference.hpp, as `plan` and `solve`); the Bellman certificate
/// of each.
void solve_reference(FractalRun& run);

// Phase (iii), global planning (fractal_global_plan.cpp).
/// THE place where the tree kind picks the global planner (Algorithm 2 with options o, swept
/// from J down to o.level): plan_multiscale on the orthonormal tree; on the localized tree
/// plan_galerkin (planning/galerkin_planner.hpp) at o.level, balanced when the reference was
/// (run.balanced_used; no initial value: it balances coarse to fine itself), its operators built
/// here, its times in `*galerkin` when given. `skipped` is cleared (no tree kind is without a
/// planner now; the parameter stays for the callers' uniform handling).
std::optional<PlanResult> plan_on_tree(const FractalRun& run, const PlannerOptions& o,
                                       std::string& skipped, GalerkinReport* galerkin = nullptr);
/// Orthonormal tree: Algorithm 2 swept from J down to level 0, its per-level accuracy table,
/// and the global plan at level l. Localized tree: the Galerkin plan at level l (the room level
/// unless config.level_given; config.level is set to the level planned at). Sets run.global_v.
void plan_global(FractalRun& run);
/// ẑ_j = Φ_j w_j of the orthonormal sweep with the planner's nonpositive policy
/// (desirability_policy.hpp).
FlooredDesirability desirability_at(const FractalRun& run, int j);
/// v̂_j: of the sweep (desirability_at(run, j).v) on the orthonormal tree; on the localized tree
/// only j = l exists (the Galerkin plan's v, InputError otherwise).
Eigen::VectorXd v_hat_at(const FractalRun& run, int j);
/// The levels v̂ is written and drawn at: l, then config.figure_levels (orthonormal tree only;
/// the Galerkin plan has v̂ at l alone); empty without a global plan.
std::vector<int> value_levels(const FractalRun& run);

/// Phase (iv): Algorithm 3 with the robot at the centre of the start room (paper Fig. 5), three
/// local methods compared in run.local_report (fractal_local_stage.cpp). Without a global plan
/// (run.planned() false) it only builds the passive model and records the skip.
void plan_local(FractalRun& run);

/// Phase (v): the closed loops (fractal_closed_loop.cpp) of the policies: full resolution (the
/// certified v), full resolution with the plain solve (only when the reference was balanced),
/// and, when there is a global plan, global level l (and global + local on the orthonormal tree).
void run_closed_loop(FractalRun& run);
/// z = e^{−(v − min v)} for the controller (max 1), entries below the smallest normal double
/// floored there (their count in *floored): a desirability from a finite v that never underflows.
Eigen::VectorXd controller_desirability(const Eigen::VectorXd& v, std::int64_t* floored = nullptr);
/// The simulated time limit per run (config.time_limit, or its automatic value).
double closed_loop_time_limit(const FractalRun& run);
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
