#pragma once
// The ten tasks of the speed benchmark on one fractal world (issue 15, "Speed against full
// resolution") and the accuracy figures it reports against the certified reference.
//
// Task rule (scale_tasks):
//   task 0  the fractal goal task itself: q = 0 in the disk of radius FractalOptions::goal_radius
//           (0.3) at the centre of the goal room, 1 elsewhere (FractalWorld::cost);
//   task k  (k = 1 … extra) a goal disk of radius 0.4 at the centre of room r_k, q = 0 inside
//           (closed disk), 1 outside. r_1, r_2, … are drawn from std::mt19937_64 seeded with
//           `seed` (2017 by default) as r = engine() mod rooms — the raw engine output, so the
//           rooms do not depend on the standard library's distributions — and a draw is skipped
//           when it is the goal room, a room drawn before, a room whose centre is not free, or a
//           room whose disk holds no state (then q ≡ 1 and there is no goal).
// Every task starts from the fractal start room (FractalWorld::start_room: farthest left, then
// uppermost), and its route rooms are the rooms on the door path start room → the task's goal
// room (route_rooms: the door graph is a tree, so the path is unique; for task 0 it is
// FractalWorld::rooms_on_the_way()).
#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <queue>
#include <random>
#include <string>
#include <vector>

#include "dwplan/error.hpp"
#include "dwplan/planning/planning_metrics.hpp"
#include "dwplan/planning/task.hpp"
#include "dwplan/world/fractal_world.hpp"

namespace dwplan::bench {

/// One task of the benchmark: where its goal is, its cost, and its route.
struct ScaleTask {
  std::string name;        ///< "fractal" (task 0) or "room<r>"
  int goal_room = 0;       ///< the room holding the goal disk
  Eigen::Vector2d centre;  ///< the goal disk's centre (the room centre)
  double radius = 0;       ///< the goal disk's radius
  Eigen::VectorXd q;       ///< state cost: 0 in the closed disk, 1 outside
  std::vector<int> route;  ///< rooms start room → goal_room, both included, in walking order
  std::vector<char> route_states;  ///< 1 for the states of the route rooms (FractalWorld::room)
};

/// q = inside in the closed disk of `radius` at `centre`, outside elsewhere (states: N × 2).
inline Eigen::VectorXd disk_cost(const StateSet& states, const Eigen::Vector2d& centre,
                                 double radius, double inside = 0.0, double outside = 1.0) {
  DWPLAN_REQUIRE(states.cols() == 2,
                 "disk_cost: states have dimension " << states.cols() << ", expected 2");
  DWPLAN_REQUIRE(std::isfinite(radius) && radius > 0,
                 "disk_cost: radius " << radius << " must be > 0");
  Eigen::VectorXd q(states.rows());
  for (Eigen::Index n = 0; n < states.rows(); ++n) {
    const double dx = states(n, 0) - centre.x(), dy = states(n, 1) - centre.y();
    q[n] = dx * dx + dy * dy <= radius * radius ? inside : outside;
  }
  return q;
}

/// The rooms on the door path from room `from` to room `to`, both included, in walking order:
/// a breadth-first search over FractalWorld::room_neighbours (a tree, so the path is unique).
inline std::vector<int> route_rooms(const FractalWorld& world, int from, int to) {
  const int rooms = world.room_count();
  DWPLAN_REQUIRE(from >= 0 && from < rooms,
                 "route_rooms: from = " << from << " is outside 0…" << rooms - 1);
  DWPLAN_REQUIRE(to >= 0 && to < rooms,
                 "route_rooms: to = " << to << " is outside 0…" << rooms - 1);
  std::vector<int> parent(static_cast<std::size_t>(rooms), -1);
  parent[static_cast<std::size_t>(from)] = from;
  std::queue<int> open;
  open.push(from);
  while (!open.empty() && parent[static_cast<std::size_t>(to)] < 0) {
    const int r = open.front();
    open.pop();
    for (int m : world.room_neighbours[static_cast<std::size_t>(r)])
      if (parent[static_cast<std::size_t>(m)] < 0) {
        parent[static_cast<std::size_t>(m)] = r;
        open.push(m);
      }
  }
  DWPLAN_REQUIRE(parent[static_cast<std::size_t>(to)] >= 0,
                 "route_rooms: room " << to << " is not reachable from room " << from);
  std::vector<int> path{to};
  while (path.back() != from) path.push_back(parent[static_cast<std::size_t>(path.back())]);
  std::reverse(path.begin(), path.end());
  return path;
}

/// 1 for every state whose room (FractalWorld::room) is in `rooms`, else 0.
inline std::vector<char> states_in_rooms(const FractalWorld& world, const std::vector<int>& rooms) {
  std::vector<char> in_set(static_cast<std::size_t>(world.room_count()), 0);
  for (int r : rooms) {
    DWPLAN_REQUIRE(r >= 0 && r < world.room_count(),
                   "states_in_rooms: room " << r << " is outside 0…" << world.room_count() - 1);
    in_set[static_cast<std::size_t>(r)] = 1;
  }
  std::vector<char> mask(world.room.size());
  for (std::size_t n = 0; n < world.room.size(); ++n)
    mask[n] = in_set[static_cast<std::size_t>(world.room[n])];
  return mask;
}

/// The task rule at the top of this header: the fractal goal task and `extra` goal disks of
/// `radius`. Throws InputError when the world has too few eligible rooms for `extra` tasks.
inline std::vector<ScaleTask> scale_tasks(const FractalWorld& world, int extra = 9,
                                          std::uint64_t seed = 2017, double radius = 0.4) {
  DWPLAN_REQUIRE(extra >= 0, "scale_tasks: extra = " << extra << " must be >= 0");
  DWPLAN_REQUIRE(
      extra <= world.room_count() - 1,
      "scale_tasks: extra = " << extra << " goal rooms requested, but the world has only "
                              << world.room_count() - 1 << " rooms besides the goal room");
  auto finish = [&](ScaleTask t) {
    t.route = route_rooms(world, world.start_room, t.goal_room);
    t.route_states = states_in_rooms(world, t.route);
    return t;
  };
  std::vector<ScaleTask> tasks;
  ScaleTask fractal;
  fractal.name = "fractal";
  fractal.goal_room = world.goal_room;
  fractal.centre = world.goal_center;
  fractal.radius = world.options.goal_radius;
  fractal.q = world.cost(world.states);
  tasks.push_back(finish(std::move(fractal)));

  std::mt19937_64 engine(seed);
  std::vector<char> used(static_cast<std::size_t>(world.room_count()), 0);
  used[static_cast<std::size_t>(world.goal_room)] = 1;
  // Each skipped room is marked used, so at most room_count draws can be skipped per task.
  std::int64_t eligible_left = world.room_count() - 1;
  while (static_cast<int>(tasks.size()) < extra + 1) {
    DWPLAN_REQUIRE(eligible_left > 0, "scale_tasks: only " << tasks.size() - 1
                                                           << " rooms qualify for a goal disk, "
                                                           << extra << " requested");
    const int r = static_cast<int>(engine() % static_cast<std::uint64_t>(world.room_count()));
    if (used[static_cast<std::size_t>(r)]) continue;
    used[static_cast<std::size_t>(r)] = 1;
    --eligible_left;
    ScaleTask t;
    t.name = "room" + std::to_string(r);
    t.goal_room = r;
    t.centre = world.room_center(r);
    t.radius = radius;
    if (!world.world.is_free(t.centre.data())) continue;
    t.q = disk_cost(world.states, t.centre, radius);
    if (t.q.minCoeff() > 0) continue;  // no state in the disk
    tasks.push_back(finish(std::move(t)));
  }
  return tasks;
}

/// Accuracy of v̂ against the reference v, as the benchmark reports it. Shares are of the
/// reference's range max v − min v; RMS errors remove the best constant offset
/// (planning_metrics.hpp: value_errors), over all states and over the route states.
struct ScaleAccuracy {
  double v_range = 0;         ///< max v − min v of the reference
  double rms_frac = 0;        ///< RMS error over all states / v_range
  double route_rms_frac = 0;  ///< RMS error over the route states / v_range
  double max_frac = 0;        ///< max error over all states / v_range
  /// (v̂_start − min v̂) − (v_start − min v): the error at the start, with both minima at 0.
  double start_error = 0;
};

/// Throws InputError on mismatched sizes, an empty route, a constant reference, a start out of
/// range or a NaN/Inf value.
inline ScaleAccuracy scale_accuracy(const Eigen::VectorXd& v, const Eigen::VectorXd& v_hat,
                                    const std::vector<char>& route_states, Eigen::Index start) {
  DWPLAN_REQUIRE(start >= 0 && start < v.size(),
                 "scale_accuracy: start = " << start << " is outside 0…" << v.size() - 1);
  ScaleAccuracy a;
  a.v_range = v.maxCoeff() - v.minCoeff();
  DWPLAN_REQUIRE(a.v_range > 0, "scale_accuracy: the reference v is constant");
  const ValueErrors all = value_errors(v, v_hat);
  const ValueErrors route = value_errors(v, v_hat, route_states);
  a.rms_frac = all.rms / a.v_range;
  a.max_frac = all.max / a.v_range;
  a.route_rms_frac = route.rms / a.v_range;
  a.start_error = (v_hat[start] - v_hat.minCoeff()) - (v[start] - v.minCoeff());
  return a;
}

/// The state nearest to the fractal world's start (the centre of the start room).
inline Eigen::Index start_state(const FractalWorld& world) {
  Eigen::Index start = 0;
  (world.states.rowwise() - world.start.transpose()).rowwise().squaredNorm().minCoeff(&start);
  return start;
}

}  // namespace dwplan::bench
