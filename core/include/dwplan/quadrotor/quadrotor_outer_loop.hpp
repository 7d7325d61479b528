#pragma once
// The quadrotor's outer loop (paper Section VI-B, Fig. quad_controller, Fig. 7): receding-horizon
// control (Section V, Proposition 1) on the reduced 4-D Kronecker chain P = P̄ ⊗ P̃ of
// reduced_quadrotor.hpp sends the desired pitch θ_d and roll φ_d to the 12-D quadrotor's PD inner
// loop (quadrotor.hpp); positions and velocities are read off the 12-D state.
//
// One planning step from the continuous planar state s = (x, v_x, y, v_y) (planar_state()):
//   1. passive law   p(·|s) = p̄(·|x, v_x) ⊗ p̃(·|y, v_y)  (one PassiveTransitionModel per axis,
//      no world: obstacles are costs here). Exactly the row rule of P = P̄ ⊗ P̃ per axis: at a
//      grid state (x̄_i, x̃_k) it is row i·ñ + k of P (the 4-D chain is the product of the axis
//      chains, not a chain built in 4-D, so the truncation is per axis).
//   2. eq. opt_tran1  Pr(x[1] = ·) = p ⊙ z / (pᵀ z);
//      eq. opt_tran2  k_RHC − 1 steps of P* = diag(P z)⁻¹ P diag(z), never forming P or P*:
//        (p P*) = z ⊙ (Pᵀ (p ⊘ P z)),  Pᵀ = P̄ᵀ ⊗ P̃ᵀ applied by kronecker_apply,
//      with P z computed once per desirability (KroneckerOptimalPropagator).
//   3. y_new = Σ_y y Pr(x[k_RHC] = y) over kronecker_states({X̄, X̃}) (eq. before opt_con).
//   4. eq. opt_con per axis: the reduced 4-D system is block diagonal (A = diag(Ā, Ã),
//      G = diag(Ḡ, G̃), one σ), so e^{Aᵀ(τ−t)}, Σ(τ) and hence Σ(τ)⁻¹(μ(τ) − y_new) are block
//      diagonal too and the 4-D control u* = (θ_d, φ_d) is exactly the pair of per-axis
//      minimum-energy controls: θ_d(t) from ControlPlan(DoubleIntegrator(+g, σ), (x, v_x),
//      (y_new_0, y_new_1), τ) and φ_d(t) from the y axis with gain −g (tested against a 4-D
//      ControlPlan to 1e-12). τ = h k_RHC.
// The commands are sent for τ_r ≤ τ (then re-plan), updated every `command_step` inside τ_r
// (zero-order hold of u*(t) at the start of each step), and clamped to ±max_tilt.
//
// The closed-loop runner integrates the 12-D QuadrotorSimulator one RK4 step (dt) at a time and
// after every step checks, in this order: the position segment of the step against every
// obstacle (box or disk in (x, y): a segment that touches one ends the run as `obstacle`, so
// nothing passes through between steps), the arena (|x| or |y| beyond the grid's position
// half-width: `left_arena`), the goal region (`goal`, success). Planning errors (InputError: e.g.
// a velocity so large that one axis has no admissible sample) end the run as `planning_failed`
// with the message kept; the time limit gives `timeout`.
//
// Defaults (documented choices; the paper gives none of them), tuned on the tasks of
// quadrotor_tasks.hpp (dwplan quadrotor, 30 runs per setting): k_RHC = 2 (τ = 1.2 s), τ_r = 0.2 s,
// command step 0.02 s, max tilt 0.35 rad (20°), 60 s limit, altitude 1 m. (k_RHC = 1 with
// τ_r = 0.1 s and k_RHC = 3 gave the same level-0 success and a lower level-4 success on task 2.)
// Process noise: the reduced model has velocity noise g σ per axis (g σ = 0.589 m/s/√s for
// σ = 0.06), which the paper attributes to "the linearization effect and the transient inside the
// red box" — effects the 12-D simulation already contains. The simulator therefore gets
// σ_v = noise_scale · g σ on every velocity component with noise_scale = 0.5 by default
// (0.294 m/s/√s) and σ_ω = 0; with noise_scale = 1 (the model's full noise on top of the real
// inner loop) level-0 success drops (measured figures in the closing note of issue 6).
#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <cstdint>
#include <memory>
#include <ostream>
#include <string>
#include <vector>

#include "dwplan/chain/dynamics.hpp"
#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/control/passive_transition.hpp"
#include "dwplan/control/receding_horizon.hpp"
#include "dwplan/quadrotor/kronecker.hpp"
#include "dwplan/quadrotor/quadrotor.hpp"
#include "dwplan/quadrotor/reduced_quadrotor.hpp"
#include "dwplan/world/state_set.hpp"

namespace dwplan {

/// The optimal chain P* = diag(P z)⁻¹ P diag(z) (eq. opt_pi) of P = P̄ ⊗ P̃, applied without
/// forming P or P*. Holds copies of the factors (and their transposes), z and P z. Laws are dense
/// vectors over the n̄ ñ product states (index i · ñ + k, kronecker.hpp). Every method is const,
/// thread-safe and bit-identical for any thread count (kronecker_apply); results agree with
/// OptimalPropagator on the explicit kronecker_matrix to a few ulps per term.
class KroneckerOptimalPropagator {
 public:
  /// Throws InputError unless P̄, P̃ are square, z has n̄ ñ finite entries > 0 (e.g. a
  /// PlanResult::z, floored) and every (P z)_n > 0; threads ≥ 0 (0 = all cores) is used by the
  /// mat-vecs (1 inside parallel closed-loop runs).
  KroneckerOptimalPropagator(const TransitionMatrix& P_bar, const TransitionMatrix& P_tilde,
                             Eigen::VectorXd z, int threads = 1);

  Eigen::Index size() const { return z_.size(); }
  const Eigen::VectorXd& z() const { return z_; }
  const Eigen::VectorXd& Pz() const { return pz_; }  ///< (P z)_n by kronecker_apply

  /// eq. opt_tran1: p ⊙ z / (pᵀ z). Throws InputError unless p has size() finite entries ≥ 0
  /// with pᵀ z > 0.
  Eigen::VectorXd first_step(const Eigen::VectorXd& passive) const;
  /// eq. opt_tran2, one step: z ⊙ (Pᵀ (p ⊘ P z)). Mass is conserved to rounding.
  Eigen::VectorXd step(const Eigen::VectorXd& p) const;
  /// Pr(x[k] = ·): first_step(passive) then k − 1 steps (k ≥ 1, else InputError).
  Eigen::VectorXd law_after(const Eigen::VectorXd& passive, int k) const;

 private:
  std::vector<KroneckerFactor> forward_, transposed_;
  Eigen::VectorXd z_, pz_;
  int threads_ = 1;
};

/// p̄(·|x, v_x) ⊗ p̃(·|y, v_y) as a dense vector of n̄ ñ entries (index i · ñ + k) from the planar
/// state (x, v_x, y, v_y). Throws InputError as PassiveTransitionModel does (e.g. no admissible
/// sample on an axis; the message says which axis).
Eigen::VectorXd kronecker_passive_law(const PassiveTransitionModel& bar,
                                      const PassiveTransitionModel& tilde,
                                      const Eigen::Vector4d& planar);

/// An axis-aligned box or a disk in the (x, y) plane (obstacles, goal regions). Closed sets.
struct PlanarRegion {
  enum class Shape { box, disk };
  Shape shape = Shape::box;
  Eigen::Vector2d lo = Eigen::Vector2d::Zero(), hi = Eigen::Vector2d::Zero();  ///< box corners
  Eigen::Vector2d center = Eigen::Vector2d::Zero();                            ///< disk
  double radius = 0;                                                           ///< disk (≥ 0)

  static PlanarRegion box(Eigen::Vector2d lo, Eigen::Vector2d hi);  ///< InputError unless lo ≤ hi
  static PlanarRegion disk(Eigen::Vector2d center, double radius);  ///< InputError unless r ≥ 0
  bool contains(const Eigen::Vector2d& p) const;
  /// Euclidean distance from p to the region (0 inside).
  double distance(const Eigen::Vector2d& p) const;
  /// True when the closed segment [a, b] meets the region (exact for boxes by the slab test, for
  /// disks by the closest point of the segment).
  bool segment_meets(const Eigen::Vector2d& a, const Eigen::Vector2d& b) const;
  /// Throws InputError naming `what`, the value and the bound for non-finite or inverted data.
  void validate(const std::string& what) const;
};

/// What a closed-loop run is asked to do (the geometry of a task; the costs that the plan was
/// made with are not needed here).
struct QuadrotorScenario {
  std::string name;
  std::vector<PlanarRegion> obstacles;              ///< entering one ends the run (`obstacle`)
  PlanarRegion goal;                                ///< reaching it ends the run (`goal`)
  Eigen::Vector2d start = Eigen::Vector2d::Zero();  ///< hover at rest at (x, y, altitude)
  /// Throws InputError if a region is invalid, the start is outside the arena [−w, w]² or inside
  /// an obstacle or the goal.
  void validate(double arena_half_width) const;
};

/// How a run ended.
enum class QuadrotorOutcome { goal, obstacle, left_arena, timeout, planning_failed };
/// "goal", "obstacle", "left_arena", "timeout", "planning_failed".
const char* to_string(QuadrotorOutcome outcome);
std::ostream& operator<<(std::ostream& out, QuadrotorOutcome outcome);

struct QuadrotorLoopOptions {
  RecedingHorizonOptions rhc{2};  ///< k_RHC ≥ 1 (τ = h k_RHC); default 2
  double replan_interval = 0.2;   ///< τ_r (s): 0 < τ_r ≤ τ, a multiple of sim.dt
  double command_step = 0.02;     ///< zero-order-hold step of u*(t) (s): a multiple of sim.dt,
                                  ///< ≤ τ_r
  double max_tilt = 0.35;         ///< |θ_d|, |φ_d| clamp (rad), in (0, 1.2]
  double time_limit = 60;         ///< simulated seconds (> 0)
  double altitude = 1.0;          ///< z₀ (m), finite
  double noise_scale = 0.5;       ///< σ_v = noise_scale · g σ (≥ 0, finite); see the header
  QuadrotorParameters params;
  InnerLoopGains gains;
  /// dt and σ_ω are used; sigma_velocity and seed are overwritten per run (noise_scale, the run
  /// seed). Default dt = 1e-3 s.
  QuadrotorSimOptions sim;
  int record_every = 20;  ///< integration steps between recorded trajectory points (≥ 1)
  bool record_trajectory = true;
  int threads = 0;  ///< run_many: 0 = all cores; results do not depend on it
  /// Throws InputError naming the field, its value and the bound (h: the chains' time step).
  void validate(double h) const;
};

/// One planning step's result.
struct QuadrotorPlan {
  Eigen::VectorXd law;    ///< Pr(x[k_RHC] = · | s, π*) over the n̄ ñ states
  Eigen::Vector4d y_new;  ///< Σ y Pr(x[k_RHC] = y)
  ControlPlan x_plan;     ///< θ_d(t) on [0, τ] (x axis)
  ControlPlan y_plan;     ///< φ_d(t) on [0, τ] (y axis)
  /// (θ_d, φ_d) = (u_x*(t), u_y*(t)) before clamping.
  Eigen::Vector2d control(double t) const;
};

/// One run. Time and path length are measured at every integration step.
struct QuadrotorRun {
  QuadrotorOutcome outcome = QuadrotorOutcome::timeout;
  double time = 0;         ///< simulated time at the end (time to goal when outcome == goal)
  double path_length = 0;  ///< Σ ‖Δ(x, y)‖ over the integration steps
  int replans = 0;
  std::uint64_t seed = 0;
  std::string message;  ///< planning_failed: the error; obstacle: which obstacle
  QuadrotorState final_state = QuadrotorState::Zero();
  /// Recorded points, one row (t, x, y, z, v_x, v_y) at the start, every record_every steps and
  /// at the end.
  Eigen::MatrixXd trajectory;
};

/// Aggregates (time and path length over successful runs; 0 without one).
struct QuadrotorLoopStats {
  int runs = 0, successes = 0, obstacles = 0, left_arena = 0, timeouts = 0, planning_failures = 0;
  double success_rate = 0;
  double mean_time = 0, std_time = 0, mean_path_length = 0, std_path_length = 0;
  double mean_replans = 0;  ///< over all runs
};
/// Sums in run order.
QuadrotorLoopStats quadrotor_loop_stats(const std::vector<QuadrotorRun>& runs);

struct QuadrotorLoopResult {
  std::vector<QuadrotorRun> runs;  ///< run-index order
  QuadrotorLoopStats stats;
  double seconds = 0;  ///< wall time
};

/// The outer loop on two reduced axes. Holds references to the axes (which must outlive it), its
/// own per-axis dynamics and passive models. const methods are thread-safe.
class QuadrotorOuterLoop {
 public:
  /// `axis_options` must be the options the axes were built with (h, σ, g, chain options).
  /// Throws InputError for invalid options, axes of the wrong kind (x then y) or of another size
  /// than the options' grid.
  QuadrotorOuterLoop(const ReducedAxis& x_axis, const ReducedAxis& y_axis,
                     const ReducedAxisOptions& axis_options, QuadrotorLoopOptions options);
  QuadrotorOuterLoop(const QuadrotorOuterLoop&) = delete;
  QuadrotorOuterLoop& operator=(const QuadrotorOuterLoop&) = delete;

  /// Steps 1–4 of the header from the planar state. Throws InputError as its parts do.
  QuadrotorPlan plan(const KroneckerOptimalPropagator& policy, const Eigen::Vector4d& planar) const;

  /// One seeded run from hover at rest at the scenario's start. Deterministic.
  QuadrotorRun run(const KroneckerOptimalPropagator& policy, const QuadrotorScenario& scenario,
                   std::uint64_t seed) const;
  /// n_runs ≥ 1 runs in parallel over options().threads, run i seeded with run_seed(seed, i)
  /// (closed_loop.hpp). Bit-identical for any thread count.
  QuadrotorLoopResult run_many(const KroneckerOptimalPropagator& policy,
                               const QuadrotorScenario& scenario, int n_runs,
                               std::uint64_t seed) const;

  /// A propagator for z on this loop's chains (mat-vec threads 1, as inside parallel runs).
  KroneckerOptimalPropagator propagator(Eigen::VectorXd z) const;

  const QuadrotorLoopOptions& options() const { return options_; }
  double h() const { return h_; }
  double tau() const { return h_ * options_.rhc.k_rhc; }  ///< τ = h k_RHC
  double arena_half_width() const { return axis_options_.position_half_width; }
  double sigma_velocity() const;  ///< σ_v of the simulation, noise_scale · g σ
  const StateSet& states() const { return states_; }  ///< kronecker_states({X̄, X̃})
  const PassiveTransitionModel& passive_x() const { return *passive_x_; }
  const PassiveTransitionModel& passive_y() const { return *passive_y_; }
  const Dynamics& dynamics_x() const { return *dyn_x_; }
  const Dynamics& dynamics_y() const { return *dyn_y_; }

 private:
  const ReducedAxis& x_axis_;
  const ReducedAxis& y_axis_;
  ReducedAxisOptions axis_options_;
  QuadrotorLoopOptions options_;
  double h_ = 0;
  std::unique_ptr<DoubleIntegrator> dyn_x_, dyn_y_;
  std::unique_ptr<PassiveTransitionModel> passive_x_, passive_y_;
  StateSet states_;
  int replan_steps_ = 0, command_steps_ = 0;
};

}  // namespace dwplan
