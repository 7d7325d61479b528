#pragma once
// Figures of `dwplan quadrotor` (paper Fig. 7): per task and level, the position cost map
// q_pos(x, y) as a colour map (viridis, with a colour bar), obstacles and the goal region
// outlined, sampled closed-loop trajectories of the 12-D quadrotor and the start marked; axes in m.
#include <Eigen/Core>

#include <string>
#include <vector>

#include "plot/plot.hpp"

namespace dwplan::cli {

/// An outline in the (x, y) plane: a box (lo, hi) or a disk (centre, radius).
struct PlanarOutline {
  bool disk = false;
  Eigen::Vector2d lo = Eigen::Vector2d::Zero(), hi = Eigen::Vector2d::Zero();
  Eigen::Vector2d center = Eigen::Vector2d::Zero();
  double radius = 0;
};

/// One trajectory: its (x, y) points and how the run ended ("goal", "obstacle", ...).
struct PlanarTrajectory {
  std::vector<Eigen::Vector2d> points;
  std::string outcome;
};

/// What one Fig. 7 panel shows.
struct QuadrotorFigureData {
  std::string title;
  std::vector<double> grid_x, grid_y;  ///< the position grid (each of the nx ny points)
  std::vector<double> cost;            ///< q_pos at those points
  double cell = 0.2;                   ///< marker side (the grid spacing), m
  double half_width = 2;               ///< the arena [−w, w]², m
  std::vector<PlanarOutline> obstacles;
  PlanarOutline goal;
  Eigen::Vector2d start = Eigen::Vector2d::Zero();
  std::vector<PlanarTrajectory> trajectories;
};

/// The figure (one panel, equal aspect). Throws InputError for mismatched grid sizes, a
/// trajectory without points or a non-positive cell.
plot::Figure plot_quadrotor_trajectories(const QuadrotorFigureData& data);

}  // namespace dwplan::cli
