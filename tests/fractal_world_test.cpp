// The fractal rooms world: counts, labels, geometry, connectivity, doors that carry transitions,
// start and goal, options, and the dataset file it must reproduce.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <deque>
#include <fstream>
#include <set>
#include <sstream>
#include <string>

#include "dwplan/error.hpp"
#include "dwplan/world/fractal_world.hpp"

namespace dwplan {
namespace {

// The chain's step: h = 0.01, σ = 1 → std 0.1, Gaussian truncated at 3 std.
constexpr double kTransitionRadius = 0.3;

int ipow(int b, int e) {
  int r = 1;
  while (e-- > 0) r *= b;
  return r;
}

FractalOptions options_for(int depth, std::uint64_t seed = 1) {
  FractalOptions o;
  o.depth = depth;
  o.seed = seed;
  return o;
}

TEST(FractalWorld, CountsAndLabels) {
  for (int depth = 1; depth <= 4; ++depth) {
    FractalOptions o = options_for(depth);
    o.samples_per_room = 37;  // not a square: 36 stratified + 1 uniform per room
    const FractalWorld fw = make_fractal_world(o);
    const int rooms = ipow(5, depth);
    ASSERT_EQ(fw.room_count(), rooms);
    ASSERT_EQ(fw.group_count(), rooms / 5);
    ASSERT_EQ(fw.states.rows(), std::int64_t(rooms) * 37);
    ASSERT_EQ(fw.states.cols(), 2);
    ASSERT_EQ(fw.room.size(), std::size_t(fw.states.rows()));
    ASSERT_EQ(fw.group.size(), std::size_t(fw.states.rows()));
    ASSERT_EQ(fw.doors.size(), std::size_t(rooms - 1));
    std::vector<int> per_room(rooms, 0), per_group(rooms / 5, 0);
    for (Eigen::Index k = 0; k < fw.states.rows(); ++k) {
      const double* x = &fw.states(k, 0);
      const int r = fw.room[k];
      ASSERT_GE(r, 0);
      ASSERT_LT(r, rooms);
      ASSERT_TRUE(fw.rooms[r].contains(x)) << "state " << k << " outside its room " << r;
      ASSERT_TRUE(fw.world.is_free(x)) << "state " << k;
      ASSERT_EQ(fw.locate_room(x[0], x[1]), r);
      ASSERT_EQ(fw.group[k], r / 5);
      ++per_room[r];
      ++per_group[fw.group[k]];
    }
    for (int c : per_room) EXPECT_EQ(c, 37);
    for (int c : per_group) EXPECT_EQ(c, 5 * 37);
    // Rooms sit on distinct lattice cells of a 3^L × 3^L lattice, inside the bounds.
    std::set<std::pair<int, int>> cells;
    for (int r = 0; r < rooms; ++r) {
      const Eigen::Vector2i c = fw.room_cells[r];
      EXPECT_TRUE(cells.insert({c.x(), c.y()}).second);
      EXPECT_LT(c.maxCoeff(), ipow(3, depth));
      EXPECT_GE(c.minCoeff(), 0);
    }
    EXPECT_EQ(fw.world.bounds().hi[0], ipow(3, depth) * o.cell_size);
  }
}

TEST(FractalWorld, GroupsAreCompactPluses) {
  // Each group's 5 rooms form a plus: a centre with its 4 lattice neighbours.
  const FractalWorld fw = make_fractal_world(options_for(3));
  for (int g = 0; g < fw.group_count(); ++g) {
    const Eigen::Vector2i centre = fw.room_cells[5 * g];
    std::set<std::pair<int, int>> arms;
    for (int p = 1; p < 5; ++p) {
      const Eigen::Vector2i d = fw.room_cells[5 * g + p] - centre;
      EXPECT_EQ(d.cwiseAbs().sum(), 1) << "group " << g;
      arms.insert({d.x(), d.y()});
    }
    EXPECT_EQ(arms.size(), 4u);
  }
}

TEST(FractalWorld, FreeSpaceIsRoomsAndDoorways) {
  const FractalWorld fw = make_fractal_world(options_for(2));
  const double c = fw.options.cell_size;
  const int side = 9;
  std::set<std::pair<int, int>> room_cells;
  for (const auto& cell : fw.room_cells) room_cells.insert({cell.x(), cell.y()});
  for (int i = 0; i < side; ++i) {
    for (int j = 0; j < side; ++j) {
      const double centre[2] = {(i + 0.5) * c, (j + 0.5) * c};
      const bool room = room_cells.count({i, j}) > 0;
      EXPECT_EQ(fw.world.is_free(centre), room) << "cell " << i << "," << j;
      // Just inside the cell's wall band (within half a wall of the boundary): never free
      // except in a doorway, which is centred on the side.
      const double band[2] = {i * c + 0.25 * fw.options.wall_thickness, (j + 0.2) * c};
      EXPECT_FALSE(fw.world.is_free(band)) << "cell " << i << "," << j;
    }
  }
  for (const FractalDoor& d : fw.doors) {
    const Eigen::Vector2d mid = 0.5 * (Eigen::Vector2d(d.box.lo) + Eigen::Vector2d(d.box.hi));
    EXPECT_TRUE(fw.world.is_free(mid.data()));
    EXPECT_EQ(fw.locate_room(mid.x(), mid.y()), -1);
    // Straight through the door centre from room centre to room centre: free. Shifted sideways
    // by more than half the door width: blocked by the wall.
    const Eigen::Vector2d a = fw.room_center(d.room_a), b = fw.room_center(d.room_b);
    EXPECT_TRUE(fw.world.segment_free(a.data(), b.data()));
    const Eigen::Vector2d across = (b - a).normalized();
    const Eigen::Vector2d shift =
        Eigen::Vector2d(-across.y(), across.x()) * (0.5 * fw.options.door_width + 0.02);
    const Eigen::Vector2d a2 = a + shift, b2 = b + shift;
    EXPECT_FALSE(fw.world.segment_free(a2.data(), b2.data()));
  }
  // Every pair of lattice-adjacent rooms is joined by exactly one door, and no other pair is.
  std::set<std::pair<int, int>> joined;
  for (const FractalDoor& d : fw.doors) {
    EXPECT_EQ((fw.room_cells[d.room_a] - fw.room_cells[d.room_b]).cwiseAbs().sum(), 1);
    EXPECT_TRUE(joined.insert({std::min(d.room_a, d.room_b), std::max(d.room_a, d.room_b)}).second);
  }
  int adjacent = 0;
  for (int a = 0; a < fw.room_count(); ++a) {
    for (int b = a + 1; b < fw.room_count(); ++b) {
      if ((fw.room_cells[a] - fw.room_cells[b]).cwiseAbs().sum() == 1) {
        ++adjacent;
        EXPECT_EQ(joined.count({a, b}), 1u) << a << " " << b;
      }
    }
  }
  EXPECT_EQ(adjacent, fw.room_count() - 1);
}

std::vector<int> hops_from(const FractalWorld& fw, int start) {
  std::vector<int> hops(fw.room_count(), -1);
  std::deque<int> q{start};
  hops[start] = 0;
  while (!q.empty()) {
    const int r = q.front();
    q.pop_front();
    for (int n : fw.room_neighbours[r]) {
      if (hops[n] < 0) {
        hops[n] = hops[r] + 1;
        q.push_back(n);
      }
    }
  }
  return hops;
}

TEST(FractalWorld, RoomGraphConnectedAndDoorLevels) {
  for (int depth = 1; depth <= 5; ++depth) {
    FractalOptions o = options_for(depth);
    o.samples_per_room = 1;
    const FractalWorld fw = make_fractal_world(o);
    const std::vector<int> hops = hops_from(fw, 0);
    for (int r = 0; r < fw.room_count(); ++r) ASSERT_GE(hops[r], 0) << "room " << r;
    std::vector<int> per_level(depth + 1, 0);
    for (const FractalDoor& d : fw.doors) ++per_level[d.level];
    for (int k = 1; k <= depth; ++k) EXPECT_EQ(per_level[k], 4 * ipow(5, depth - k));
  }
}

// For every door: some sample of room_a and some sample of room_b lie within the transition
// radius and the segment between them is free — the door carries transitions.
int doors_without_transitions(const FractalWorld& fw, double* worst_pair) {
  const int spr = fw.options.samples_per_room;
  int missing = 0;
  *worst_pair = 0.0;
  for (const FractalDoor& d : fw.doors) {
    double best = std::numeric_limits<double>::infinity();
    for (int i = 0; i < spr; ++i) {
      const double* p = &fw.states(std::int64_t(d.room_a) * spr + i, 0);
      for (int j = 0; j < spr; ++j) {
        const double* q = &fw.states(std::int64_t(d.room_b) * spr + j, 0);
        const double dist = std::hypot(p[0] - q[0], p[1] - q[1]);
        if (dist <= kTransitionRadius && dist < best && fw.world.segment_free(p, q)) best = dist;
      }
    }
    if (best > kTransitionRadius)
      ++missing;
    else
      *worst_pair = std::max(*worst_pair, best);
  }
  return missing;
}

TEST(FractalWorld, EveryDoorCarriesTransitionsForSeeds1To5) {
  for (int depth = 2; depth <= 3; ++depth) {
    for (std::uint64_t seed = 1; seed <= 5; ++seed) {
      const FractalWorld fw = make_fractal_world(options_for(depth, seed));
      double worst = 0.0;
      EXPECT_EQ(doors_without_transitions(fw, &worst), 0) << "depth " << depth << " seed " << seed;
      // The stratified sampler guarantees a pair within sqrt((2·0.09 + 0.1)² + 0.09²) ≈ 0.2941.
      EXPECT_LE(worst, 0.2942) << "depth " << depth << " seed " << seed;
    }
  }
}

TEST(FractalWorld, StartAndGoalAsDefined) {
  {
    const FractalWorld fw = make_fractal_world(options_for(1));
    EXPECT_EQ(fw.start, Eigen::Vector2d(0.5, 1.5));
    EXPECT_EQ(fw.goal_center, Eigen::Vector2d(2.5, 1.5));
  }
  {
    const FractalWorld fw = make_fractal_world(options_for(2));
    EXPECT_EQ(fw.start, Eigen::Vector2d(0.5, 4.5));
    EXPECT_EQ(fw.goal_center, Eigen::Vector2d(8.5, 4.5));
  }
  for (int depth = 1; depth <= 4; ++depth) {
    FractalOptions o = options_for(depth);
    o.samples_per_room = 1;
    const FractalWorld fw = make_fractal_world(o);
    // Start: minimum x-centre, ties by maximum y-centre (brute force over rooms).
    for (int r = 0; r < fw.room_count(); ++r) {
      const Eigen::Vector2d c = fw.room_center(r);
      EXPECT_TRUE(c.x() > fw.start.x() || (c.x() == fw.start.x() && c.y() <= fw.start.y()));
    }
    EXPECT_EQ(fw.room_center(fw.start_room), fw.start);
    // Goal: maximal hops, ties by Euclidean distance.
    const std::vector<int> hops = hops_from(fw, fw.start_room);
    for (int r = 0; r < fw.room_count(); ++r) {
      ASSERT_LE(hops[r], hops[fw.goal_room]);
      if (hops[r] == hops[fw.goal_room]) {
        EXPECT_LE((fw.room_center(r) - fw.start).norm(),
                  (fw.goal_center - fw.start).norm() + 1e-12);
      }
    }
    EXPECT_EQ(fw.room_center(fw.goal_room), fw.goal_center);
    EXPECT_EQ(hops[fw.goal_room], ipow(3, depth) - 1);  // the whole middle row, as documented
  }
}

// The path is a walk through doors from the start room to the goal room whose length is the hop
// distance (so it is the tree's unique path), with no room twice.
TEST(FractalWorld, RoomsOnTheWayAreTheDoorPath) {
  for (int depth = 1; depth <= 3; ++depth) {
    FractalOptions o = options_for(depth);
    o.samples_per_room = 1;
    const FractalWorld fw = make_fractal_world(o);
    const std::vector<int> path = fw.rooms_on_the_way();
    ASSERT_FALSE(path.empty());
    EXPECT_EQ(path.front(), fw.start_room);
    EXPECT_EQ(path.back(), fw.goal_room);
    EXPECT_EQ(static_cast<int>(path.size()) - 1, hops_from(fw, fw.start_room)[fw.goal_room]);
    for (std::size_t k = 1; k < path.size(); ++k) {
      const std::vector<int>& next = fw.room_neighbours[path[k - 1]];
      EXPECT_TRUE(std::binary_search(next.begin(), next.end(), path[k]))
          << "rooms " << path[k - 1] << " and " << path[k] << " share no door";
    }
    std::vector<int> sorted = path;
    std::sort(sorted.begin(), sorted.end());
    EXPECT_EQ(std::adjacent_find(sorted.begin(), sorted.end()), sorted.end());
  }
}

TEST(FractalWorld, CostIsGoalDisk) {
  FractalOptions o = options_for(2);
  o.goal_cost = -2.0;
  o.free_cost = 3.0;
  const FractalWorld fw = make_fractal_world(o);
  StateSet s(4, 2);
  s.row(0) = fw.goal_center.transpose();
  s.row(1) = (fw.goal_center + Eigen::Vector2d(0.29, 0.0)).transpose();  // inside, near the circle
  s.row(2) = (fw.goal_center + Eigen::Vector2d(0.0, 0.31)).transpose();  // just outside
  s.row(3) = fw.start.transpose();
  const Eigen::VectorXd q = fw.cost(s);
  EXPECT_EQ(q[0], -2.0);
  EXPECT_EQ(q[1], -2.0);
  EXPECT_EQ(q[2], 3.0);
  EXPECT_EQ(q[3], 3.0);
  const Eigen::VectorXd all = fw.cost(fw.states);
  int in_goal = 0;
  for (Eigen::Index k = 0; k < all.size(); ++k) {
    if (all[k] == -2.0) {
      ++in_goal;
      EXPECT_EQ(fw.room[k], fw.goal_room);
    }
  }
  // 100 stratified samples in a 0.9² room: about π·0.3²/0.81 · 100 ≈ 35 in the disk.
  EXPECT_GT(in_goal, 20);
  EXPECT_LT(in_goal, 50);
  EXPECT_THROW(fw.cost(StateSet::Zero(2, 3)), InputError);
}

TEST(FractalWorld, SamplingIsSeededAndUniform) {
  const FractalWorld a = make_fractal_world(options_for(2, 9));
  const FractalWorld b = make_fractal_world(options_for(2, 9));
  const FractalWorld c = make_fractal_world(options_for(2, 10));
  EXPECT_TRUE((a.states.array() == b.states.array()).all());
  EXPECT_FALSE((a.states.array() == c.states.array()).all());
  // Offsets from the room centres are uniform on [−0.45, 0.45]²: mean 0, variance 0.9²/12.
  for (bool stratified : {true, false}) {
    FractalOptions o = options_for(2, 3);
    o.stratified = stratified;
    const FractalWorld fw = make_fractal_world(o);
    Eigen::Vector2d mean = Eigen::Vector2d::Zero(), var = Eigen::Vector2d::Zero();
    const double n = double(fw.states.rows());
    for (Eigen::Index k = 0; k < fw.states.rows(); ++k) {
      const Eigen::Vector2d off = fw.states.row(k).transpose() - fw.room_center(fw.room[k]);
      mean += off / n;
      var += off.cwiseProduct(off) / n;
    }
    const double sd = 0.9 / std::sqrt(12.0);
    // 5 standard errors of the mean (i.i.d. case; stratified is tighter).
    EXPECT_NEAR(mean.x(), 0.0, 5 * sd / std::sqrt(n));
    EXPECT_NEAR(mean.y(), 0.0, 5 * sd / std::sqrt(n));
    EXPECT_NEAR(var.x(), sd * sd, 0.05 * sd * sd);
    EXPECT_NEAR(var.y(), sd * sd, 0.05 * sd * sd);
  }
}

TEST(FractalWorld, OptionsAreValidatedByName) {
  struct Case {
    const char* field;
    void (*edit)(FractalOptions&);
  };
  const Case cases[] = {
      {"depth", [](FractalOptions& o) { o.depth = 0; }},
      {"depth", [](FractalOptions& o) { o.depth = 8; }},
      {"samples_per_room", [](FractalOptions& o) { o.samples_per_room = 0; }},
      {"cell_size", [](FractalOptions& o) { o.cell_size = -1.0; }},
      {"cell_size", [](FractalOptions& o) { o.cell_size = std::nan(""); }},
      {"wall_thickness", [](FractalOptions& o) { o.wall_thickness = 0.0; }},
      {"wall_thickness", [](FractalOptions& o) { o.wall_thickness = 1.5; }},
      {"door_width", [](FractalOptions& o) { o.door_width = 0.95; }},
      {"door_width", [](FractalOptions& o) { o.door_width = -0.1; }},
      {"goal_radius", [](FractalOptions& o) { o.goal_radius = 0.0; }},
      {"goal_cost", [](FractalOptions& o) { o.goal_cost = INFINITY; }},
      {"free_cost", [](FractalOptions& o) { o.free_cost = std::nan(""); }},
      {"samples_per_room",
       [](FractalOptions& o) {
         o.depth = 7;
         o.samples_per_room = 100000;
       }},
  };
  for (const Case& c : cases) {
    FractalOptions o;
    c.edit(o);
    try {
      make_fractal_world(o);
      ADD_FAILURE() << c.field << ": accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(c.field), std::string::npos) << e.what();
    }
  }
}

TEST(FractalWorld, WorldJsonRoundTrip) {
  const FractalWorld fw = make_fractal_world(options_for(3));
  const std::string text = world_to_json(fw.world);
  const World back = parse_world(text, "fractal depth 3");
  EXPECT_EQ(world_to_json(back), text);
  for (Eigen::Index k = 0; k < fw.states.rows(); k += 7) {
    ASSERT_TRUE(back.is_free(&fw.states(k, 0)));
  }
}

// datasets/fractal/world_depth2.json must be exactly what the code generates, so the dataset
// cannot drift from the code. Set DWPLAN_REGENERATE_DATASETS=1 to rewrite it after a deliberate
// change of the geometry.
TEST(FractalWorld, DatasetFileMatchesGenerator) {
  const std::string path = std::string(DWPLAN_SOURCE_DIR) + "/datasets/fractal/world_depth2.json";
  const std::string generated = world_to_json(make_fractal_world(options_for(2)).world);
  if (const char* regen = std::getenv("DWPLAN_REGENERATE_DATASETS"); regen && *regen == '1') {
    std::ofstream(path, std::ios::binary) << generated;
  }
  std::ifstream in(path, std::ios::binary);
  ASSERT_TRUE(in.good()) << "cannot open " << path;
  std::ostringstream file;
  file << in.rdbuf();
  EXPECT_EQ(file.str(), generated) << path << " differs from world_to_json(make_fractal_world)";
  const World loaded = load_world(path);
  EXPECT_EQ(world_to_json(loaded), generated);
}

}  // namespace
}  // namespace dwplan
