#pragma once
// Worlds: the free space a robot's states live in, and the collision tests the Markov chain needs.
//
// Free space = (union of the free regions, or the bounds when there are none) minus the obstacles.
// Obstacles are axis-aligned boxes (any dimension) and convex polygons (2-D only). Queries are
// accelerated by a uniform grid over the bounds that lists the obstacles overlapping each cell.
#include <Eigen/Core>

#include <cstdint>
#include <string>
#include <vector>

#include "dwplan/state_set.hpp"

namespace dwplan {

/// Axis-aligned box [lo, hi] (lo ≤ hi componentwise).
struct Box {
  Eigen::VectorXd lo;
  Eigen::VectorXd hi;
  bool contains(const double* x) const;
};

/// Convex polygon in 2-D; vertices in counter-clockwise order (clockwise input is reordered).
struct ConvexPolygon {
  std::vector<Eigen::Vector2d> vertices;
};

class World {
 public:
  /// Throws InputError when dimensions disagree, a box is inverted, a polygon is not convex or
  /// polygons appear in a world that is not 2-D.
  World(Box bounds, std::vector<Box> free_regions, std::vector<Box> box_obstacles,
        std::vector<ConvexPolygon> polygon_obstacles = {});

  int dim() const { return static_cast<int>(bounds_.lo.size()); }
  const Box& bounds() const { return bounds_; }
  const std::vector<Box>& free_regions() const { return free_regions_; }
  const std::vector<Box>& box_obstacles() const { return box_obstacles_; }
  const std::vector<ConvexPolygon>& polygon_obstacles() const { return polygon_obstacles_; }

  /// True when x (dim() values) is inside the bounds, inside some free region (if any) and in no
  /// obstacle. Thread-safe.
  bool is_free(const double* x) const;

  /// True when the closed segment [a, b] meets no obstacle and stays within the bounds. Used to
  /// remove transitions that would cross a wall. Thread-safe.
  bool segment_free(const double* a, const double* b) const;

  /// A lower bound on the distance from x to the nearest point that is not free (obstacle, bounds
  /// or the edge of the free regions); 0 when x is not free. Used to tell interior states.
  double clearance(const double* x) const;

 private:
  Box bounds_;
  std::vector<Box> free_regions_;
  std::vector<Box> box_obstacles_;
  std::vector<ConvexPolygon> polygon_obstacles_;

  // Flat copies for the hot loops (implementation detail, see world.cpp).
  std::vector<double> box_flat_;       // obstacle k: lo at [2dk, 2dk+d), hi at [2dk+d, 2dk+2d)
  std::vector<double> free_flat_;      // free regions, same layout
  std::vector<double> halfplanes_;     // (nx, ny, c) per polygon edge: inside is nx x + ny y <= c
  std::vector<int> halfplane_begin_;   // polygon p's edges are [begin[p], begin[p + 1])
  std::vector<double> polygon_bbox_;   // (xlo, ylo, xhi, yhi) per polygon

  // Uniform acceleration grid over the bounds; each list is compressed-row (begin/items).
  std::vector<int> grid_counts_;            // cells per axis
  std::vector<std::int64_t> grid_strides_;  // row-major strides, the last axis varies fastest
  std::vector<double> grid_inv_cell_;       // cells per unit length along each axis
  std::vector<std::int64_t> grid_box_begin_, grid_polygon_begin_, grid_free_begin_;
  std::vector<int> grid_box_items_, grid_polygon_items_, grid_free_items_;

  void build_grid();
  int cell_coord(int axis, double x) const;
  bool segment_covered_by_free_regions(const double* a, const double* dir, const int* cell_lo,
                                       const int* cell_hi) const;
};

/// Loads a world from JSON:
///   {"bounds": {"lo": [..], "hi": [..]},
///    "free_regions": [{"lo": [..], "hi": [..]}, ...],            (optional)
///    "obstacles": [{"type": "box", "lo": [..], "hi": [..]},
///                  {"type": "polygon", "vertices": [[x, y], ...]}, ...]}
/// Errors name the file, the key path (e.g. obstacles[3].hi) and the offending value.
World load_world(const std::string& path);

/// Parses the same format from a string; `source` names it in error messages.
World parse_world(const std::string& json_text, const std::string& source);

/// Serializes to the JSON format above (load_world(save) reproduces the world exactly).
std::string world_to_json(const World& world);

/// Seeded rejection sampling of n states uniformly in the world's free space (within `region`
/// if given, which must lie inside the bounds). Throws InputError after too many rejections.
StateSet sample_free_states(const World& world, std::int64_t n, std::uint64_t seed,
                           const Box* region = nullptr);

}  // namespace dwplan
