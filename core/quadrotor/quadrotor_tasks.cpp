// The quadrotor tasks of paper Fig. 7 (geometry and costs: quadrotor_tasks.hpp).
#include "dwplan/quadrotor/quadrotor_tasks.hpp"

#include <cmath>

#include "dwplan/error.hpp"

namespace dwplan {

void QuadrotorTaskCosts::validate() const {
  DWPLAN_REQUIRE(std::isfinite(free) && free >= 0,
                 "QuadrotorTaskCosts.free = " << free << " must be finite and >= 0");
  DWPLAN_REQUIRE(std::isfinite(goal) && goal >= 0 && goal <= free,
                 "QuadrotorTaskCosts.goal = " << goal << " must be in [0, free = " << free << "]");
  DWPLAN_REQUIRE(std::isfinite(obstacle) && obstacle >= 0,
                 "QuadrotorTaskCosts.obstacle = " << obstacle << " must be finite and >= 0");
  DWPLAN_REQUIRE(std::isfinite(margin) && margin >= 0,
                 "QuadrotorTaskCosts.margin = " << margin << " must be finite and >= 0");
  DWPLAN_REQUIRE(std::isfinite(leaving) && leaving >= 0,
                 "QuadrotorTaskCosts.leaving = " << leaving << " must be finite and >= 0");
  DWPLAN_REQUIRE(std::isfinite(distance) && distance >= 0,
                 "QuadrotorTaskCosts.distance = " << distance << " must be finite and >= 0");
  DWPLAN_REQUIRE(std::isfinite(velocity) && velocity >= 0,
                 "QuadrotorTaskCosts.velocity = " << velocity << " must be finite and >= 0");
}

QuadrotorScenario quadrotor_scenario(int which) {
  QuadrotorScenario s;
  if (which == 1) {
    s.name = "task 1: central block";
    s.obstacles = {PlanarRegion::box({-0.5, -0.5}, {0.5, 0.5})};
    s.start = {-1.5, -1.5};
    s.goal = PlanarRegion::disk({1.5, 1.5}, 0.35);
  } else {
    DWPLAN_REQUIRE(which == 2, "quadrotor task = " << which << " must be 1 or 2");
    s.name = "task 2: passage";
    s.obstacles = {PlanarRegion::box({-0.35, 0.6}, {0.35, 2.0}),
                   PlanarRegion::box({-0.35, -2.0}, {0.35, -0.6})};
    s.start = {-1.5, 1.2};
    s.goal = PlanarRegion::disk({1.5, -1.2}, 0.35);
  }
  return s;
}

double quadrotor_position_cost(const QuadrotorScenario& scenario, const QuadrotorTaskCosts& costs,
                               const Eigen::Vector2d& position) {
  double q = scenario.goal.contains(position) ? costs.goal : costs.free;
  q += costs.distance * scenario.goal.distance(position);
  for (const PlanarRegion& o : scenario.obstacles)
    if (o.distance(position) <= costs.margin) {
      q += costs.obstacle;
      break;
    }
  return q;
}

QuadrotorTask make_quadrotor_task(const QuadrotorScenario& scenario,
                                  const QuadrotorTaskCosts& costs, const StateSet& states, double h,
                                  double arena_half_width) {
  DWPLAN_REQUIRE(std::isfinite(arena_half_width) && arena_half_width > 0,
                 "quadrotor task: arena_half_width = " << arena_half_width << " must be > 0");
  DWPLAN_REQUIRE(std::isfinite(h) && h > 0, "quadrotor task: h = " << h << " must be > 0");
  costs.validate();
  DWPLAN_REQUIRE(states.cols() == 4, "quadrotor task: the states have "
                                         << states.cols() << " columns (expected x, v_x, y, v_y)");
  QuadrotorTask out;
  out.scenario = scenario;
  out.costs = costs;
  out.task.h = h;
  out.task.q.resize(states.rows());
  for (Eigen::Index n = 0; n < states.rows(); ++n) {
    const double vx = states(n, 1), vy = states(n, 3);
    out.task.q[n] =
        quadrotor_position_cost(scenario, costs, Eigen::Vector2d(states(n, 0), states(n, 2))) +
        costs.velocity * (vx * vx + vy * vy);
    if (std::abs(states(n, 0) + h * vx) > arena_half_width ||
        std::abs(states(n, 2) + h * vy) > arena_half_width)
      out.task.q[n] += costs.leaving;
  }
  out.task.validate(states.rows());
  return out;
}

}  // namespace dwplan
