// The fractal rooms world (paper Section VI-A) by depth; geometry documented in
// fractal_world.hpp and datasets/fractal/README.md.
#include "dwplan/world/fractal_world.hpp"

#include <algorithm>
#include <cmath>
#include <deque>
#include <limits>
#include <random>

#include "dwplan/error.hpp"

namespace dwplan {
namespace {

constexpr int kMaxDepth = 7;
// Plus positions: 0 centre, 1 left, 2 right, 3 down, 4 up.
constexpr int kDx[5] = {1, 0, 2, 1, 1};
constexpr int kDy[5] = {1, 1, 1, 0, 2};
constexpr int kOpposite[5] = {0, 2, 1, 4, 3};

int plus_position(int dx, int dy) {
  for (int p = 0; p < 5; ++p) {
    if (kDx[p] == dx && kDy[p] == dy) return p;
  }
  return -1;
}

int ipow(int base, int exponent) {
  int r = 1;
  for (int k = 0; k < exponent; ++k) r *= base;
  return r;
}

// Room index of lattice cell (i, j), or −1 when the cell is not a room.
int room_of_cell(int i, int j, int depth) {
  const int side = ipow(3, depth);
  if (i < 0 || j < 0 || i >= side || j >= side) return -1;
  int r = 0, weight = 1;
  for (int k = 0; k < depth; ++k) {
    const int p = plus_position(i % 3, j % 3);
    if (p < 0) return -1;
    r += p * weight;
    weight *= 5;
    i /= 3;
    j /= 3;
  }
  return r;
}

Box make_box(double xlo, double ylo, double xhi, double yhi) {
  Box b;
  b.lo = Eigen::Vector2d(xlo, ylo);
  b.hi = Eigen::Vector2d(xhi, yhi);
  return b;
}

void validate(const FractalOptions& o) {
  DWPLAN_REQUIRE(o.depth >= 1 && o.depth <= kMaxDepth,
                 "FractalOptions.depth = " << o.depth << " must be in 1…" << kMaxDepth);
  DWPLAN_REQUIRE(o.samples_per_room >= 1,
                 "FractalOptions.samples_per_room = " << o.samples_per_room << " must be ≥ 1");
  const double states = std::pow(5.0, o.depth) * o.samples_per_room;
  DWPLAN_REQUIRE(states <= double(std::numeric_limits<int>::max()),
                 "FractalOptions: 5^depth · samples_per_room = "
                     << states << " states exceeds the limit 2^31 − 1 (depth = " << o.depth
                     << ", samples_per_room = " << o.samples_per_room << ")");
  DWPLAN_REQUIRE(std::isfinite(o.cell_size) && o.cell_size > 0.0,
                 "FractalOptions.cell_size = " << o.cell_size << " must be finite and > 0");
  DWPLAN_REQUIRE(
      std::isfinite(o.wall_thickness) && o.wall_thickness > 0.0 && o.wall_thickness < o.cell_size,
      "FractalOptions.wall_thickness = " << o.wall_thickness
                                         << " must be > 0 and < cell_size = " << o.cell_size);
  const double inner = o.cell_size - o.wall_thickness;
  DWPLAN_REQUIRE(std::isfinite(o.door_width) && o.door_width > 0.0 && o.door_width < inner,
                 "FractalOptions.door_width = "
                     << o.door_width << " must be > 0 and < cell_size − wall_thickness = " << inner
                     << " (the room's inner width)");
  DWPLAN_REQUIRE(std::isfinite(o.goal_radius) && o.goal_radius > 0.0,
                 "FractalOptions.goal_radius = " << o.goal_radius << " must be finite and > 0");
  DWPLAN_REQUIRE(std::isfinite(o.goal_cost),
                 "FractalOptions.goal_cost = " << o.goal_cost << " must be finite");
  DWPLAN_REQUIRE(std::isfinite(o.free_cost),
                 "FractalOptions.free_cost = " << o.free_cost << " must be finite");
}

}  // namespace

Eigen::Vector2d FractalWorld::room_center(int r) const {
  DWPLAN_REQUIRE(r >= 0 && r < room_count(),
                 "room index " << r << " is outside 0…" << room_count() - 1);
  return 0.5 * (Eigen::Vector2d(rooms[r].lo) + Eigen::Vector2d(rooms[r].hi));
}

int FractalWorld::locate_room(double x, double y) const {
  const double c = options.cell_size;
  const double fi = std::floor(x / c), fj = std::floor(y / c);
  const double side = std::pow(3.0, options.depth);
  if (!(fi >= 0.0 && fj >= 0.0 && fi < side && fj < side)) return -1;
  const int r = room_of_cell(static_cast<int>(fi), static_cast<int>(fj), options.depth);
  if (r < 0) return -1;
  const double p[2] = {x, y};
  return rooms[r].contains(p) ? r : -1;
}

Eigen::VectorXd FractalWorld::cost(const StateSet& s) const {
  DWPLAN_REQUIRE(s.cols() == 2,
                 "FractalWorld::cost: states have dimension " << s.cols() << ", expected 2");
  Eigen::VectorXd q(s.rows());
  const double r2 = options.goal_radius * options.goal_radius;
  for (Eigen::Index n = 0; n < s.rows(); ++n) {
    const double dx = s(n, 0) - goal_center.x(), dy = s(n, 1) - goal_center.y();
    q[n] = dx * dx + dy * dy <= r2 ? options.goal_cost : options.free_cost;
  }
  return q;
}

FractalWorld make_fractal_world(const FractalOptions& options) {
  validate(options);
  const int depth = options.depth;
  const int side = ipow(3, depth);
  const int count = ipow(5, depth);
  const double c = options.cell_size, w = options.wall_thickness, dw = options.door_width;
  const double extent = side * c;

  // Rooms and their cells.
  std::vector<Box> rooms(count);
  std::vector<Eigen::Vector2i> cells(count);
  for (int r = 0; r < count; ++r) {
    int i = 0, j = 0, scale = 1, rest = r;
    for (int k = 0; k < depth; ++k) {
      const int p = rest % 5;
      rest /= 5;
      i += kDx[p] * scale;
      j += kDy[p] * scale;
      scale *= 3;
    }
    cells[r] = Eigen::Vector2i(i, j);
    rooms[r] =
        make_box(i * c + 0.5 * w, j * c + 0.5 * w, (i + 1) * c - 0.5 * w, (j + 1) * c - 0.5 * w);
    DWPLAN_DEMAND(room_of_cell(i, j, depth) == r, "room " << r << " at cell " << i << "," << j);
  }

  // Doorways: at level k, block B's centre sub-block (position 0) meets arm p through the room
  // whose finer digits are all p (centre side) and the room whose finer digits are all
  // opposite(p) (arm side).
  std::vector<FractalDoor> doors;
  doors.reserve(count - 1);
  for (int level = 1; level <= depth; ++level) {
    const int block_size = ipow(5, level), sub_size = ipow(5, level - 1);
    for (int block = 0; block < count / block_size; ++block) {
      for (int p = 1; p <= 4; ++p) {
        int a = block * block_size, b = block * block_size + p * sub_size;
        for (int k = 0, weight = 1; k < level - 1; ++k, weight *= 5) {
          a += p * weight;
          b += kOpposite[p] * weight;
        }
        const Eigen::Vector2i ca = cells[a], cb = cells[b];
        DWPLAN_DEMAND((ca - cb).cwiseAbs().sum() == 1,
                      "door rooms " << a << " and " << b << " are not adjacent");
        FractalDoor door;
        door.room_a = a;
        door.room_b = b;
        door.level = level;
        if (ca.y() == cb.y()) {  // vertical wall at x = max column
          const double x = std::max(ca.x(), cb.x()) * c, yc = (ca.y() + 0.5) * c;
          door.box = make_box(x - 0.5 * w, yc - 0.5 * dw, x + 0.5 * w, yc + 0.5 * dw);
        } else {  // horizontal wall at y = max row
          const double y = std::max(ca.y(), cb.y()) * c, xc = (ca.x() + 0.5) * c;
          door.box = make_box(xc - 0.5 * dw, y - 0.5 * w, xc + 0.5 * dw, y + 0.5 * w);
        }
        doors.push_back(door);
      }
    }
  }
  DWPLAN_DEMAND(static_cast<int>(doors.size()) == count - 1, "doors " << doors.size());

  // Walls: the left and bottom side of every room cell, and the right / top side when the
  // neighbour there is not a room (a side between two rooms is listed once, by the room to its
  // right / above). Every side between two rooms has a door (see the header); such a side is
  // split around the door's centre.
  auto clip = [extent](Box b) {
    for (int i = 0; i < 2; ++i) {
      b.lo[i] = std::max(b.lo[i], 0.0);
      b.hi[i] = std::min(b.hi[i], extent);
    }
    return b;
  };
  std::vector<Box> obstacles;
  obstacles.reserve(6 * count);
  int split_sides = 0;
  for (int r = 0; r < count; ++r) {
    const int i = cells[r].x(), j = cells[r].y();
    const double x0 = i * c, x1 = (i + 1) * c, y0 = j * c, y1 = (j + 1) * c;
    const double h = 0.5 * w;
    // Vertical sides at x = x0 (neighbour i − 1) and x = x1 (neighbour i + 1).
    for (int s = 0; s < 2; ++s) {
      const int ni = s == 0 ? i - 1 : i + 1;
      const bool neighbour_room = room_of_cell(ni, j, depth) >= 0;
      if (s == 1 && neighbour_room) continue;
      const double x = s == 0 ? x0 : x1;
      if (neighbour_room) {
        const double yc = 0.5 * (y0 + y1);
        obstacles.push_back(clip(make_box(x - h, y0 - h, x + h, yc - 0.5 * dw)));
        obstacles.push_back(clip(make_box(x - h, yc + 0.5 * dw, x + h, y1 + h)));
        ++split_sides;
      } else {
        obstacles.push_back(clip(make_box(x - h, y0 - h, x + h, y1 + h)));
      }
    }
    // Horizontal sides at y = y0 (neighbour j − 1) and y = y1 (neighbour j + 1).
    for (int s = 0; s < 2; ++s) {
      const int nj = s == 0 ? j - 1 : j + 1;
      const bool neighbour_room = room_of_cell(i, nj, depth) >= 0;
      if (s == 1 && neighbour_room) continue;
      const double y = s == 0 ? y0 : y1;
      if (neighbour_room) {
        const double xc = 0.5 * (x0 + x1);
        obstacles.push_back(clip(make_box(x0 - h, y - h, xc - 0.5 * dw, y + h)));
        obstacles.push_back(clip(make_box(xc + 0.5 * dw, y - h, x1 + h, y + h)));
        ++split_sides;
      } else {
        obstacles.push_back(clip(make_box(x0 - h, y - h, x1 + h, y + h)));
      }
    }
  }
  DWPLAN_DEMAND(split_sides == count - 1,
                "adjacent room pairs " << split_sides << " != doors " << count - 1);
  // Solid non-room blocks: the 4 corner sub-blocks of every plus at every level.
  for (int level = 1; level <= depth; ++level) {
    const int block_cells = ipow(3, level), sub_cells = ipow(3, level - 1);
    for (int bj = 0; bj < side / block_cells; ++bj) {
      for (int bi = 0; bi < side / block_cells; ++bi) {
        // Only blocks that are part of the room pattern (their own position is a room at
        // every coarser level) hold rooms; the others are already inside a solid block.
        if (level < depth && room_of_cell(bi, bj, depth - level) < 0) continue;
        for (int corner = 0; corner < 4; ++corner) {
          const int ci = bi * block_cells + (corner % 2) * 2 * sub_cells;
          const int cj = bj * block_cells + (corner / 2) * 2 * sub_cells;
          obstacles.push_back(make_box(ci * c, cj * c, (ci + sub_cells) * c, (cj + sub_cells) * c));
        }
      }
    }
  }

  Box bounds = make_box(0.0, 0.0, extent, extent);
  FractalWorld fw{options,
                  World(bounds, {}, std::move(obstacles), {}),
                  StateSet(),
                  {},
                  {},
                  {},
                  {},
                  {},
                  {},
                  0,
                  0,
                  Eigen::Vector2d::Zero(),
                  Eigen::Vector2d::Zero()};
  fw.rooms = std::move(rooms);
  fw.room_cells = std::move(cells);
  fw.doors = std::move(doors);
  fw.room_neighbours.assign(count, {});
  for (const FractalDoor& d : fw.doors) {
    fw.room_neighbours[d.room_a].push_back(d.room_b);
    fw.room_neighbours[d.room_b].push_back(d.room_a);
  }
  for (auto& n : fw.room_neighbours) std::sort(n.begin(), n.end());

  // Start: minimum x-centre, ties by maximum y-centre.
  int start = 0;
  for (int r = 1; r < count; ++r) {
    const Eigen::Vector2i a = fw.room_cells[r], b = fw.room_cells[start];
    if (a.x() < b.x() || (a.x() == b.x() && a.y() > b.y())) start = r;
  }
  // Goal: most hops from the start, ties by Euclidean distance, then by index.
  std::vector<int> hops(count, -1);
  std::deque<int> queue{start};
  hops[start] = 0;
  while (!queue.empty()) {
    const int r = queue.front();
    queue.pop_front();
    for (int n : fw.room_neighbours[r]) {
      if (hops[n] < 0) {
        hops[n] = hops[r] + 1;
        queue.push_back(n);
      }
    }
  }
  int goal = start;
  double goal_dist = 0.0;
  for (int r = 0; r < count; ++r) {
    DWPLAN_DEMAND(hops[r] >= 0, "room " << r << " is not connected to the start room");
    const double dist = (fw.room_cells[r] - fw.room_cells[start]).cast<double>().norm();
    if (hops[r] > hops[goal] || (hops[r] == hops[goal] && dist > goal_dist)) {
      goal = r;
      goal_dist = dist;
    }
  }
  fw.start_room = start;
  fw.goal_room = goal;
  fw.start = fw.room_center(start);
  fw.goal_center = fw.room_center(goal);

  // Samples: rooms in index order, samples_per_room points each (stratified: the m × m jitter
  // cells row-major, lowest row first, then the extra uniform ones). A draw that is not free
  // (only possible on a wall face, probability ~2^-52) is redrawn.
  const int spr = options.samples_per_room;
  const int m = options.stratified ? static_cast<int>(std::floor(std::sqrt(double(spr)))) : 0;
  const std::int64_t n = std::int64_t(count) * spr;
  fw.states.resize(n, 2);
  fw.room.resize(n);
  fw.group.resize(n);
  std::mt19937_64 rng(options.seed);
  auto uniform = [&rng] { return double(rng() >> 11) * 0x1.0p-53; };
  for (int r = 0; r < count; ++r) {
    const Box& box = fw.rooms[r];
    for (int s = 0; s < spr; ++s) {
      double lo[2] = {box.lo[0], box.lo[1]},
             size[2] = {box.hi[0] - box.lo[0], box.hi[1] - box.lo[1]};
      if (s < m * m) {  // jitter cell (s % m, s / m)
        const int cell[2] = {s % m, s / m};
        for (int i = 0; i < 2; ++i) {
          const double a = box.lo[i] + size[i] * (double(cell[i]) / m);
          const double b =
              cell[i] + 1 == m ? box.hi[i] : box.lo[i] + size[i] * (double(cell[i] + 1) / m);
          lo[i] = a;
          size[i] = b - a;
        }
      }
      const std::int64_t k = std::int64_t(r) * spr + s;
      double p[2];
      for (int attempt = 0;; ++attempt) {
        DWPLAN_DEMAND(attempt < 100, "room " << r << " has no free interior");
        p[0] = lo[0] + size[0] * uniform();
        p[1] = lo[1] + size[1] * uniform();
        if (fw.world.is_free(p)) break;
      }
      fw.states(k, 0) = p[0];
      fw.states(k, 1) = p[1];
      fw.room[k] = r;
      fw.group[k] = r / 5;
    }
  }
  return fw;
}

std::vector<int> FractalWorld::rooms_on_the_way() const {
  // Breadth-first search from the start room; parent −2 = not reached, −1 = the root.
  std::vector<int> parent(static_cast<std::size_t>(room_count()), -2);
  std::deque<int> frontier = {start_room};
  parent[static_cast<std::size_t>(start_room)] = -1;
  while (!frontier.empty()) {
    const int r = frontier.front();
    frontier.pop_front();
    for (int n : room_neighbours[static_cast<std::size_t>(r)])
      if (parent[static_cast<std::size_t>(n)] == -2) {
        parent[static_cast<std::size_t>(n)] = r;
        frontier.push_back(n);
      }
  }
  std::vector<int> path;
  for (int r = goal_room; r >= 0; r = parent[static_cast<std::size_t>(r)]) path.push_back(r);
  std::reverse(path.begin(), path.end());
  return path;
}

}  // namespace dwplan
