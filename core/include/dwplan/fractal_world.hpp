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

#include "dwplan/state_set.hpp"
#include "dwplan/world.hpp"

namespace dwplan {

struct FractalOptions {
  int depth = 2;                 ///< 1 … 7; 5^depth rooms
  int samples_per_room = 100;    ///< uniform samples per room interior
  std::uint64_t seed = 1;        ///< sampling seed
  double cell_size = 1.0;        ///< lattice pitch (room + wall)
  double wall_thickness = 0.1;   ///< thickness of every wall
  double door_width = 0.3;       ///< opening of every doorway
  double goal_radius = 0.3;      ///< goal disk radius (centre of the goal room)
  double goal_cost = 0.0;        ///< q inside the goal disk
  double free_cost = 1.0;        ///< q elsewhere
};

struct FractalWorld {
  FractalOptions options;
  World world;
  StateSet states;                 ///< N × 2, N = 5^depth · samples_per_room
  std::vector<int> room;           ///< room index of each state (0 … 5^depth − 1)
  std::vector<int> group;          ///< group (block of 5 rooms) of each state (0 … 5^(depth−1) − 1)
  std::vector<Box> rooms;          ///< room interiors, indexed like `room`
  Eigen::Vector2d goal_center;     ///< centre of the goal disk
  Eigen::Vector2d start;           ///< centre of the furthest-left, uppermost room
  /// State cost q(x): goal_cost within goal_radius of goal_center, free_cost elsewhere.
  Eigen::VectorXd cost(const StateSet& states) const;
};

/// Builds the world and samples its states (deterministic for given options).
FractalWorld make_fractal_world(const FractalOptions& options);

}  // namespace dwplan
