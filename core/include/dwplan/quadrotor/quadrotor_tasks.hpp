#pragma once
// The two quadrotor tasks of paper Fig. 7 (Section VI-B: "the cost functions were given so that
// the quadrotor reaches the goal region without colliding with obstacles"). The paper does not
// give the geometry; these are documented stand-ins on the arena [−2, 2]² m of
// reduced_quadrotor.hpp (position spacing 4/19 = 0.211 m):
//   task 1 "central block": one box [−0.5, 0.5]² (1 m ≈ 4.7 cells wide) between the start
//          (−1.5, −1.5) and the goal disk centred (1.5, 1.5), radius 0.35 m: the straight line
//          runs through the block, so the path must go round it (either side).
//   task 2 "passage": two boxes [−0.35, 0.35] × [0.6, 2] and [−0.35, 0.35] × [−2, −0.6] (0.7 m ≈
//          3.3 cells wide, from the arena's edges) leaving a 1.2 m passage at y ∈ [−0.6, 0.6]
//          (0.7 m ≈ 3.3 cells free of the inflated cost); start (−1.5, 1.2), goal disk centred
//          (1.5, −1.2), radius 0.35 m.
// Cost on the 4-D grid (x, v_x, y, v_y) (index convention of kronecker.hpp, n = i·ñ + k):
//   q = q_free + q_obstacle [distance to an obstacle ≤ margin] − (q_free − q_goal) [in the goal]
//       + q_distance · dist((x, y), goal region) + q_velocity (v_x² + v_y²)
//       + q_leaving [one-step mean leaves the arena: |x + h v_x| > w or |y + h v_y| > w],
// i.e. obstacles inflated by `margin` (0.25 m by default, above the one-step position std 0.158
// m) are a high cost, the goal region the lowest. The `leaving` term makes heading out of the
// arena as costly as an obstacle: without it the absorbing states of the axis chains
// (reduced_quadrotor.hpp: fast states at the wall moving outward, P_nn = 1) have the top
// eigenvalue exp(−h q_free) — four-fold, from the 2 × 2 absorbing pairs — whenever staying near
// the goal costs more per step than q_free (measured: with q_free = 1 the Perron vector sits on
// those states and every run leaves the arena). The distance and velocity terms shape z: with
// indicator costs alone v spans ~20 over the arena, z ~ e^{−20}, and the level-4 projection
// Φ_4 w_4 (37² = 1,369 bases) is nonpositive on ~45% of the states; the defaults (q_free = 0.5,
// q_distance = 1 per m, q_velocity = 0.5, q_obstacle = q_leaving = 30, margin 0.25 m) were tuned
// for closed-loop success at levels 0 and 4. Only the position part q_pos(x, y) (everything but
// the velocity and leaving terms) is drawn in the figures.
#include <Eigen/Core>

#include <string>

#include "dwplan/planning/task.hpp"
#include "dwplan/quadrotor/quadrotor_outer_loop.hpp"
#include "dwplan/world/state_set.hpp"

namespace dwplan {

/// The cost weights of a quadrotor task (units: cost per second).
struct QuadrotorTaskCosts {
  double free = 0.5;       ///< q_free, everywhere outside the goal (≥ 0)
  double goal = 0.0;       ///< q_goal in the goal region (≥ 0, ≤ free)
  double obstacle = 30.0;  ///< added inside the inflated obstacles (≥ 0)
  double margin = 0.25;    ///< inflation of the obstacles in the cost, m (≥ 0)
  double leaving = 30.0;   ///< added where the one-step mean leaves the arena (≥ 0)
  double velocity = 0.5;   ///< q_velocity, per (m/s)² (≥ 0)
  double distance = 1.0;   ///< q_distance, per m of distance to the goal region (≥ 0)
  /// Throws InputError naming the field, its value and the bound.
  void validate() const;
};

/// A task: its geometry (for the closed loop and the figures) and its costs on the 4-D chain.
struct QuadrotorTask {
  QuadrotorScenario scenario;
  QuadrotorTaskCosts costs;
  Task task;  ///< q on the n̄ ñ states of kronecker_states({X̄, X̃}), h of the chains
};

/// Scenario of task 1 or 2 (the geometry above). InputError for another number.
QuadrotorScenario quadrotor_scenario(int which);

/// q_pos(x, y) of the formula above (without the velocity and leaving terms).
double quadrotor_position_cost(const QuadrotorScenario& scenario, const QuadrotorTaskCosts& costs,
                               const Eigen::Vector2d& position);

/// The task on the product states `states` (columns x, v_x, y, v_y, e.g. QuadrotorOuterLoop::
/// states()) with time step h on the arena [−w, w]². Throws InputError for invalid costs, a
/// state set without 4 columns, h or w ≤ 0 (and as Task::validate).
QuadrotorTask make_quadrotor_task(const QuadrotorScenario& scenario,
                                  const QuadrotorTaskCosts& costs, const StateSet& states, double h,
                                  double arena_half_width = 2.0);

}  // namespace dwplan
