// The speed benchmark's task rule and route metric (bench/scale_tasks.hpp, issue 15): the seeded
// goal rooms, the goal disks, the route rooms start → goal, and the accuracy shares.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <vector>

#include "../bench/scale_tasks.hpp"
#include "dwplan/error.hpp"
#include "dwplan/world/fractal_world.hpp"

namespace dwplan::bench {
namespace {

FractalWorld world_at(int depth) {
  FractalOptions o;
  o.depth = depth;
  return make_fractal_world(o);
}

TEST(ScaleTasks, FractalTaskFirstThenDistinctSeededRooms) {
  const FractalWorld w = world_at(3);
  const std::vector<ScaleTask> tasks = scale_tasks(w);
  ASSERT_EQ(tasks.size(), 10u);
  EXPECT_EQ(tasks[0].name, "fractal");
  EXPECT_EQ(tasks[0].goal_room, w.goal_room);
  EXPECT_EQ(tasks[0].q, w.cost(w.states));
  std::set<int> rooms;
  for (const ScaleTask& t : tasks) rooms.insert(t.goal_room);
  EXPECT_EQ(rooms.size(), tasks.size()) << "goal rooms repeat";
  // The documented rule, pinned: mt19937_64(2017), r = engine() mod 125, skipping the goal room
  // and repeats. A change of these rooms changes every figure of the benchmark.
  std::vector<int> drawn;
  for (std::size_t k = 1; k < tasks.size(); ++k) drawn.push_back(tasks[k].goal_room);
  EXPECT_EQ(drawn, (std::vector<int>{82, 52, 86, 7, 113, 111, 29, 109, 66}));
  // Deterministic, and the seed matters.
  const std::vector<ScaleTask> again = scale_tasks(w);
  for (std::size_t k = 0; k < tasks.size(); ++k) EXPECT_EQ(again[k].q, tasks[k].q);
  const std::vector<ScaleTask> other = scale_tasks(w, 9, 2018);
  std::vector<int> other_rooms;
  for (std::size_t k = 1; k < other.size(); ++k) other_rooms.push_back(other[k].goal_room);
  EXPECT_NE(other_rooms, drawn);
}

TEST(ScaleTasks, GoalDisksAreRadiusPointFourAtTheRoomCentre) {
  const FractalWorld w = world_at(2);
  const std::vector<ScaleTask> tasks = scale_tasks(w);
  for (std::size_t k = 1; k < tasks.size(); ++k) {
    const ScaleTask& t = tasks[k];
    EXPECT_NE(t.goal_room, w.goal_room);
    EXPECT_EQ(t.radius, 0.4);
    EXPECT_EQ(t.centre, w.room_center(t.goal_room));
    EXPECT_TRUE(w.world.is_free(t.centre.data()));
    Eigen::Index inside = 0;
    for (Eigen::Index n = 0; n < w.states.rows(); ++n) {
      const double d = (Eigen::Vector2d(w.states(n, 0), w.states(n, 1)) - t.centre).norm();
      ASSERT_EQ(t.q[n], d <= 0.4 ? 0.0 : 1.0) << "state " << n;
      if (d <= 0.4) {
        ++inside;
        EXPECT_EQ(w.room[static_cast<std::size_t>(n)], t.goal_room);  // the disk fits the room
      }
    }
    EXPECT_GT(inside, 20) << t.name;  // ~0.50 of the 0.81 interior, 100 samples per room
  }
}

TEST(ScaleTasks, TooFewRoomsIsAnInputError) {
  const FractalWorld w = world_at(1);  // 5 rooms: 4 besides the goal room
  EXPECT_EQ(scale_tasks(w, 4).size(), 5u);
  EXPECT_THROW(scale_tasks(w, 5), InputError);
  EXPECT_THROW(scale_tasks(w, -1), InputError);
}

TEST(ScaleTasks, RouteRoomsFollowTheDoors) {
  const FractalWorld w = world_at(3);
  EXPECT_EQ(route_rooms(w, w.start_room, w.goal_room), w.rooms_on_the_way());
  EXPECT_EQ(route_rooms(w, 7, 7), std::vector<int>{7});
  for (const ScaleTask& t : scale_tasks(w)) {
    ASSERT_FALSE(t.route.empty());
    EXPECT_EQ(t.route.front(), w.start_room);
    EXPECT_EQ(t.route.back(), t.goal_room);
    for (std::size_t k = 1; k < t.route.size(); ++k) {
      const std::vector<int>& nb = w.room_neighbours[static_cast<std::size_t>(t.route[k - 1])];
      EXPECT_TRUE(std::binary_search(nb.begin(), nb.end(), t.route[k]))
          << t.name << ": rooms " << t.route[k - 1] << " and " << t.route[k] << " share no door";
    }
    EXPECT_EQ(std::set<int>(t.route.begin(), t.route.end()).size(), t.route.size());
    std::vector<int> back = route_rooms(w, t.goal_room, w.start_room);
    std::reverse(back.begin(), back.end());
    EXPECT_EQ(back, t.route);
    // The route states are exactly the states of the route rooms.
    for (std::size_t n = 0; n < w.room.size(); ++n)
      ASSERT_EQ(t.route_states[n] != 0,
                std::find(t.route.begin(), t.route.end(), w.room[n]) != t.route.end());
  }
  EXPECT_THROW(route_rooms(w, -1, 0), InputError);
  EXPECT_THROW(route_rooms(w, 0, w.room_count()), InputError);
}

TEST(ScaleTasks, AccuracySharesOfTheRange) {
  // v over 6 states, range 10; the route is states 0–2.
  const Eigen::VectorXd v = (Eigen::VectorXd(6) << 0, 2, 4, 6, 8, 10).finished();
  const std::vector<char> route{1, 1, 1, 0, 0, 0};
  // A constant offset is no error.
  const ScaleAccuracy same = scale_accuracy(v, v.array() + 5.0, route, 4);
  EXPECT_EQ(same.v_range, 10.0);
  EXPECT_NEAR(same.rms_frac, 0.0, 1e-15);
  EXPECT_NEAR(same.route_rms_frac, 0.0, 1e-15);
  EXPECT_NEAR(same.start_error, 0.0, 1e-15);
  // An error off the route: +3 at state 5 only. Offset 0.5, deviations (−0.5 ×5, 2.5).
  Eigen::VectorXd off = v;
  off[5] += 3.0;
  const ScaleAccuracy a = scale_accuracy(v, off, route, 5);
  EXPECT_NEAR(a.rms_frac, std::sqrt((5 * 0.25 + 6.25) / 6.0) / 10.0, 1e-15);
  EXPECT_NEAR(a.max_frac, 0.25, 1e-15);
  EXPECT_NEAR(a.route_rms_frac, 0.0, 1e-15);
  EXPECT_NEAR(a.start_error, 3.0, 1e-15);
  // On the route: −1 at state 1 (the minima stay at state 0).
  Eigen::VectorXd on = v;
  on[1] -= 1.0;
  const ScaleAccuracy b = scale_accuracy(v, on, route, 1);
  EXPECT_NEAR(b.route_rms_frac, std::sqrt(2.0 / 9.0) / 10.0, 1e-15);  // deviations (−1, 2, −1)/3
  EXPECT_NEAR(b.start_error, -1.0, 1e-15);
  EXPECT_THROW(scale_accuracy(v, off, route, 6), InputError);
  EXPECT_THROW(scale_accuracy(Eigen::VectorXd::Ones(6), off, route, 0), InputError);
  EXPECT_THROW(scale_accuracy(v, off, std::vector<char>(6, 0), 0), InputError);
  EXPECT_THROW(scale_accuracy(v, Eigen::VectorXd::Zero(5), route, 0), InputError);
}

}  // namespace
}  // namespace dwplan::bench
