#pragma once
// Phase (v): the closed loop — the receding-horizon controller (receding_horizon.hpp) driving the
// SDE  dx = f(x) dt + G(x) (u dt + σ dw)  (paper eq. conti_dyn; Section V).
//
// Simulation (Euler–Maruyama, seeded): substep dt = h / substeps,
//   x_{i+1} = x_i + f(x_i) dt + G(x_i) (u_i dt + σ √dt ξ_i),   ξ_i ~ N(0, I) i.i.d.,
// with u_i = u*(t_i − t_plan) from the current ControlPlan (left-point rule). Every τ_r (the
// replan interval, ≤ τ = h k_RHC) the plan is recomputed from the current x: the policy hook
// returns the desirability z to use (full-resolution z, a level-l global ẑ, or global + local
// planning re-run every k_LP replans — the hook decides), then plan_receding_horizon.
//
// Collisions: every substep's segment [x_i, x_{i+1}] is tested with World::segment_free; the
// robot never passes through a wall. What a blocked substep does is ClosedLoopOptions::collision:
//  - fail (default): the run ends there with outcome `collision`, a failure;
//  - stay: the substep is discarded (x_{i+1} = x_i), counted in ClosedLoopRun::contacts, and the
//    run goes on. This is the chain's own model of a wall: the transitions that would cross it
//    are removed from P (eq. approx_Gaussian), so the passive chain is reflected there.
// The run also ends when x_{i+1} is in the goal region (outcome `goal`), when the simulated time
// reaches the limit (`timeout`), or when the controller cannot plan from x (`planning_failed`:
// no admissible sample, singular Σ(τ); the message is kept).
//
// Cost: J = Σ_i (q(x_i) + |u_i|² / (2σ²)) dt (left-point rule for ∫ q + |u|²/(2σ²) dt, eq.
// conti_cost's integrand) up to the end of the run.
//
// Defaults (the paper gives h = 0.01 and σ = 1 for the fractal example, not these): k_RHC = 10
// (τ = 0.1 s), τ_r = h (replan every chain step), 10 substeps per h (dt = 1 ms), 120 s limit.
// Measured on the fractal (bench/closed_loop_benchmark.cpp, full-resolution z, 100 runs from the
// start room's centre): with σ = 1 a step has std 0.1 against 0.9-wide rooms, and the robot
// touches a wall after 0.19 s on average, so with `fail` no run succeeds (0/100 at depths 1 and
// 2: a mean-matching control cannot keep a Brownian path off a wall). With `stay`: depth 1
// 100/100, mean time 5.7 s (the optimal chain P*'s expected hitting time is 6.3 s); depth 2
// 100/100, mean time 27.5 s (P*: 22.5 s; 5 runs need more than 60 s, hence the 120 s limit),
// mean cost 49.0 of which 21.5 control (P*'s expected h q + KL: 28.6).
// The control part exceeds the chain's KL cost because u* also pays for the inward push that
// the chain's removed transitions give for free near walls.
#include <Eigen/Core>

#include <cmath>
#include <cstdint>
#include <functional>
#include <ostream>
#include <string>
#include <utility>
#include <vector>

#include "dwplan/control/passive_transition.hpp"
#include "dwplan/control/receding_horizon.hpp"
#include "dwplan/world/state_set.hpp"
#include "dwplan/world/world.hpp"

namespace dwplan {

/// How a closed-loop run ended.
enum class ClosedLoopOutcome {
  goal,             ///< reached the goal region (success)
  collision,        ///< a substep's segment was not collision-free (failure)
  timeout,          ///< the time limit passed first (failure)
  planning_failed,  ///< the controller could not plan from the current state (failure)
};
/// "goal", "collision", "timeout" or "planning_failed".
const char* to_string(ClosedLoopOutcome outcome);
std::ostream& operator<<(std::ostream& out, ClosedLoopOutcome outcome);

/// What a blocked substep (segment_free false) does.
enum class CollisionPolicy {
  fail,  ///< the run ends with outcome `collision` (a failure)
  stay,  ///< the substep is discarded: the robot stays at x_i (the chain's model, whose
         ///< transitions across walls are removed), the contact is counted, the run goes on
};
/// "fail" or "stay".
const char* to_string(CollisionPolicy policy);

struct ClosedLoopOptions {
  RecedingHorizonOptions rhc;  ///< k_RHC (τ = h k_RHC)
  double replan_interval = 0;  ///< τ_r in seconds, 0 < τ_r ≤ τ, a multiple of dt; 0 = h
  int substeps = 10;        ///< Euler–Maruyama substeps per chain step h (≥ 1), dt = h/substeps
  double time_limit = 120;  ///< simulated seconds (> 0)
  int record_every = 10;    ///< keep every this many substeps in the trajectory (≥ 1)
  CollisionPolicy collision = CollisionPolicy::fail;
  /// The simulated noise is noise_scale · σ (≥ 0, finite); 1 = the model's SDE. The controller
  /// always uses the model's σ.
  double noise_scale = 1.0;
  bool record_trajectory = true;
  int threads = 0;  ///< run_many: 0 = all cores; results do not depend on it
  /// Throws InputError naming the field, its value and the bound (h: the chain's time step).
  void validate(double h) const;
};

/// The policy hook: called at every replan (replan_index 0, 1, …) of a run with the robot at
/// x_cur; returns the desirability z (|X| finite positive values) to plan with. The reference
/// must stay valid until the next call. When the returned values equal the previous call's, the
/// controller reuses its optimal chain (P z is not recomputed).
using DesirabilityHook =
    std::function<const Eigen::VectorXd&(const Eigen::VectorXd& x_cur, int replan_index)>;
/// Makes the hook of run `run_index` (so a hook may keep per-run state, e.g. a local plan).
/// Called once per run, concurrently from run_many's threads: it must be thread-safe.
using PolicyFactory = std::function<DesirabilityHook(int run_index)>;
/// A factory whose hooks all return this z (copied once, shared read-only).
PolicyFactory fixed_policy(Eigen::VectorXd z);
/// A factory whose hooks call replan(x_cur) at replans 0, every, 2·every, … of their run and
/// return its latest result in between (each run keeps its own copy). For global + local
/// planning re-run every k_LP chain steps with τ_r = h: every = k_LP, and replan(x) =
/// the local planner's ẑ from p(·|x) (PassiveTransitionModel). `replan` is called concurrently
/// from run_many's threads (must be thread-safe); every ≥ 1 (InputError otherwise).
PolicyFactory periodic_policy(std::function<Eigen::VectorXd(const Eigen::VectorXd& x_cur)> replan,
                              int every);

/// What a run is asked to do: reach `goal` while paying q(x) per unit time.
struct ClosedLoopTask {
  std::function<bool(const Eigen::VectorXd&)> goal;  ///< goal region membership (thread-safe)
  std::function<double(const Eigen::VectorXd&)> q;   ///< state cost (finite; thread-safe)
};
/// Goal predicates for the common cases: the closed box, the closed Euclidean ball.
std::function<bool(const Eigen::VectorXd&)> goal_box(Box box);
std::function<bool(const Eigen::VectorXd&)> goal_ball(Eigen::VectorXd center, double radius);

/// One run.
struct ClosedLoopRun {
  ClosedLoopOutcome outcome = ClosedLoopOutcome::timeout;
  double time = 0;            ///< simulated time at the end (the time to goal when outcome == goal)
  double cost = 0;            ///< Σ (q + |u|²/(2σ²)) dt up to the end
  double control_cost = 0;    ///< the |u|²/(2σ²) part
  std::int64_t substeps = 0;  ///< Euler–Maruyama substeps taken
  int replans = 0;            ///< plans computed
  int collisions = 0;         ///< 1 when the run ended in a collision, else 0
  std::int64_t contacts = 0;  ///< CollisionPolicy::stay: substeps discarded at a wall
  Eigen::VectorXd final_state;      ///< x at the end (the last free state before a collision)
  Eigen::VectorXd collision_state;  ///< the blocked substep's end point (empty without one)
  std::uint64_t seed = 0;           ///< the run's own seed (run_many: derived from its index)
  std::string message;              ///< planning_failed: the controller's error
  StateSet trajectory;              ///< recorded states (first, every record_every-th, last)
  Eigen::VectorXd times;            ///< their times
};

/// Aggregates over runs (time and cost over successful runs only; 0 when there are none).
struct ClosedLoopStats {
  int runs = 0, successes = 0, collisions = 0, timeouts = 0, planning_failures = 0;
  double success_rate = 0;  ///< successes / runs
  double mean_time = 0, mean_cost = 0, mean_control_cost = 0;
  double std_time = 0, std_cost = 0;  ///< sample standard deviations (0 with < 2 successes)
  double mean_contacts = 0;           ///< over all runs (CollisionPolicy::stay)
};
/// Statistics of a set of runs, summed in run order.
ClosedLoopStats closed_loop_stats(const std::vector<ClosedLoopRun>& runs);

/// (mean, sample standard deviation) of value(r) over the runs r with success(r), summed in run
/// order: the aggregate of closed_loop_stats and of the quadrotor's loop statistics. value is a
/// callable or a data member (e.g. &ClosedLoopRun::time). The mean is 0 without a successful run;
/// the deviation (divisor: successes − 1) is 0 with fewer than two.
template <class Run, class Success, class Value>
std::pair<double, double> success_mean_std(const std::vector<Run>& runs, const Success& success,
                                           const Value& value) {
  int count = 0;
  double sum = 0;
  for (const Run& r : runs) {
    if (!success(r)) continue;
    ++count;
    sum += std::invoke(value, r);
  }
  const double mean = count > 0 ? sum / count : 0.0;
  if (count < 2) return {mean, 0.0};
  double squares = 0;
  for (const Run& r : runs) {
    if (!success(r)) continue;
    const double deviation = std::invoke(value, r) - mean;
    squares += deviation * deviation;
  }
  return {mean, std::sqrt(squares / (count - 1))};
}

struct ClosedLoopResult {
  std::vector<ClosedLoopRun> runs;  ///< in run-index order
  ClosedLoopStats stats;
  double seconds = 0;  ///< wall time
};

/// The closed-loop simulator on a chain (through its PassiveTransitionModel, which must outlive
/// the simulator). const methods are thread-safe.
class ClosedLoopSimulator {
 public:
  /// Throws InputError for invalid options (validated against passive.options().h).
  ClosedLoopSimulator(const PassiveTransitionModel& passive, ClosedLoopOptions options);

  /// One seeded run from x0 (state_dim finite values, collision-free when the model has a
  /// world, else InputError). Deterministic: the same inputs and seed give the same bits.
  ClosedLoopRun run(const Eigen::VectorXd& x0, const DesirabilityHook& policy,
                    const ClosedLoopTask& task, std::uint64_t seed) const;

  /// n_runs ≥ 1 runs in parallel (options.threads); run i uses the seed derived from (seed, i) by
  /// SplitMix64 and the hook factory(i). Bit-identical for any thread count.
  ClosedLoopResult run_many(const Eigen::VectorXd& x0, const PolicyFactory& factory,
                            const ClosedLoopTask& task, int n_runs, std::uint64_t seed) const;

  const ClosedLoopOptions& options() const { return options_; }
  double substep() const { return dt_; }             ///< dt = h / substeps
  double replan_interval() const { return tau_r_; }  ///< τ_r actually used
  int replan_substeps() const { return replan_every_; }

 private:
  const PassiveTransitionModel& passive_;
  ClosedLoopOptions options_;
  double dt_ = 0, tau_r_ = 0;
  int replan_every_ = 1;
};

/// The seed of run `index` of run_many(…, seed): SplitMix64 of seed + index · golden ratio.
std::uint64_t run_seed(std::uint64_t seed, int index);

}  // namespace dwplan
