#pragma once
// The fractal rooms world of the paper (Ha & Choi 2017, Section VI-A), generalized by depth.
//
// Depth L has 5^L square rooms on a 3^L × 3^L lattice of cells: a "plus" of 5 cells (centre and
// its four neighbours) repeated self-similarly, so depth 2 is the paper's 5 groups of 5 rooms.
// Rooms are separated by walls (box obstacles); neighbouring rooms of the plus pattern are joined
// by doorways on the axes of every level. See datasets/fractal/README.md for the numbers.
#include <Eigen/Core>

#include <cstdint>
#include <vector>

#include "dwplan/world/state_set.hpp"
#include "dwplan/world/world.hpp"

namespace dwplan {

/// Options of make_fractal_world. Validated: depth in 1…7, samples_per_room ≥ 1 (and at most
/// 2^31 − 1 states in all), sizes finite and positive, wall_thickness < cell_size,
/// door_width < cell_size − wall_thickness (the room's inner width), costs finite.
struct FractalOptions {
  int depth = 2;               ///< 1 … 7; 5^depth rooms
  int samples_per_room = 100;  ///< uniform samples per room interior
  std::uint64_t seed = 1;      ///< sampling seed
  /// Jittered (stratified) sampling: with m = floor(sqrt(samples_per_room)), the room interior
  /// is cut into m × m equal cells and one uniform sample is drawn in each; the remaining
  /// samples_per_room − m² are uniform in the whole interior. Each sample is still uniformly
  /// distributed over the room, but every doorway is guaranteed samples next to it on both
  /// sides (see datasets/fractal/README.md: with the defaults, for every seed, each door has a
  /// pair of samples at distance ≤ 0.295 whose segment is free; the guarantee needs
  /// samples_per_room ≥ 100 with the default sizes). false = i.i.d. uniform samples, for which a
  /// few doors of a large world have no such pair (0.3 % of them at depth 5).
  bool stratified = true;
  double cell_size = 1.0;       ///< lattice pitch (room + wall)
  double wall_thickness = 0.1;  ///< thickness of every wall
  double door_width = 0.3;      ///< opening of every doorway
  double goal_radius = 0.3;     ///< goal disk radius (centre of the goal room)
  double goal_cost = 0.0;       ///< q inside the goal disk
  double free_cost = 1.0;       ///< q elsewhere
};

/// A doorway: the gap left in the wall between two adjacent rooms.
struct FractalDoor {
  Box box;         ///< the gap: wall_thickness across the wall, door_width along it
  int room_a = 0;  ///< room on the centre side of the plus it belongs to
  int room_b = 0;  ///< room on the arm side
  int level = 1;   ///< 1 … depth: level of the plus (1 = inside a group of 5 rooms)
};

/// The generated world and its samples.
///
/// Lattice: cell (i, j) (column i, row j, 0 … 3^depth − 1) is [i c, (i+1) c] × [j c, (j+1) c]
/// with c = cell_size; x grows with the column, y with the row ("up"). The world's bounds are
/// [0, 3^depth c]². A cell is a room when every base-3 digit pair (i_k, j_k) is a position of the
/// plus {(1,1), (0,1), (2,1), (1,0), (1,2)}.
///
/// Room numbering: room r has base-5 digits p_0 (finest) … p_{depth−1} (coarsest), each a plus
/// position 0 = centre, 1 = left, 2 = right, 3 = down, 4 = up, and sits at column
/// Σ dx(p_k) 3^k, row Σ dy(p_k) 3^k. So r / 5 is its group (level-1 block of 5 rooms), r / 25
/// its level-2 block, and so on.
///
/// Free space: the world has no free regions; its obstacles are (a) the walls: boxes of
/// thickness wall_thickness centred on every side of every room cell, clipped to the bounds,
/// each side split around its doorway when it has one; and (b) the non-room parts of the
/// lattice as solid boxes (the 4 corner sub-blocks of every plus, 5^depth − 1 boxes). So
/// free space = room interiors ∪ doorway gaps, and is_free is false outside the rooms.
///
/// Doorways: every level-k plus joins its centre sub-block to each of its 4 arm sub-blocks through
/// the one pair of rooms that touch across their shared side (on the sub-blocks' middle row or
/// column); the door is centred on that side. These are all the pairs of adjacent rooms, there
/// are 5^depth − 1 of them, and the room graph they form is a tree (so it is connected).
struct FractalWorld {
  FractalOptions options;
  World world;
  StateSet states;         ///< N × 2, N = 5^depth · samples_per_room, room-major order
  std::vector<int> room;   ///< room index of each state (0 … 5^depth − 1)
  std::vector<int> group;  ///< group (block of 5 rooms) of each state (0 … 5^(depth−1) − 1)
  std::vector<Box> rooms;  ///< room interiors (cell minus half a wall per side)
  std::vector<Eigen::Vector2i> room_cells;        ///< lattice cell (column, row) of each room
  std::vector<FractalDoor> doors;                 ///< 5^depth − 1 doorways, by level then block
  std::vector<std::vector<int>> room_neighbours;  ///< rooms joined to each room by a door, sorted
  /// The start room: minimum x-centre, ties broken by maximum y-centre (at depth ≥ 1 it is the
  /// left arm's left arm … of the whole plus, on the middle row).
  int start_room = 0;
  /// The goal room: maximal door hops from start_room, ties broken by the largest Euclidean
  /// distance between room centres, then by the smallest room index.
  int goal_room = 0;
  Eigen::Vector2d goal_center;  ///< centre of the goal room (and of the goal disk)
  Eigen::Vector2d start;        ///< centre of start_room
  int room_count() const { return static_cast<int>(rooms.size()); }
  int group_count() const { return room_count() / 5; }
  Eigen::Vector2d room_center(int r) const;
  /// The rooms on the door path from start_room to goal_room, both included, in walking order
  /// (the room graph is a tree, so the path is unique): "the rooms on the way to the goal" of
  /// the paper's Fig. 5.
  std::vector<int> rooms_on_the_way() const;
  /// Room whose closed interior contains (x, y), or −1 (walls, doorways, outside rooms).
  int locate_room(double x, double y) const;
  /// State cost q(x): goal_cost within goal_radius of goal_center (closed disk), free_cost
  /// elsewhere. Throws InputError unless states has 2 columns.
  Eigen::VectorXd cost(const StateSet& states) const;
};

/// Builds the world and samples its states (deterministic for given options: mt19937_64 seeded
/// with options.seed, rooms in index order, samples_per_room uniform draws per room).
/// Throws InputError naming the option when the options are invalid.
FractalWorld make_fractal_world(const FractalOptions& options);

}  // namespace dwplan
