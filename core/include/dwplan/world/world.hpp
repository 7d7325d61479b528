#pragma once
// Worlds: the free space a robot's states live in, and the collision tests the Markov chain needs.
//
// Free space = (union of the free regions, or the bounds when there are none) minus the obstacles.
// Obstacles are axis-aligned boxes (any dimension 1…12) and convex polygons (2-D only). All sets
// are closed: a point on an obstacle's face is not free, a point on a free region's face is.
//
// Queries are accelerated by a uniform grid over the bounds (about 8 cells per object, at most
// 2^22 cells) that lists, per cell, the objects whose bounding box meets the cell. A segment query
// visits only the cells its bounding box covers and allocates nothing; all queries are const and
// safe to call from many threads at once. Measured on the fractal worlds (bench/world_benchmark,
// CPU time per call, segments of one 0.1-std step): segment_free 12 ns at depth 2 (124 boxes),
// 39 ns at depth 6 (78,124 boxes; memory-bound); is_free 12–37 ns; clearance 140–170 ns.
#include <Eigen/Core>

#include <cstdint>
#include <string>
#include <vector>

#include "dwplan/kernels/free_space.hpp"
#include "dwplan/world/state_set.hpp"

namespace dwplan {

/// Axis-aligned closed box [lo, hi] (lo ≤ hi componentwise).
struct Box {
  Eigen::VectorXd lo;
  Eigen::VectorXd hi;
  /// lo ≤ x ≤ hi componentwise (x has lo.size() values; false for NaN).
  bool contains(const double* x) const;
};

/// Convex polygon in 2-D; vertices in counter-clockwise order (clockwise input is reordered).
/// Must be simple, of non-zero area, with every turn to the same side (collinear vertices are
/// allowed).
struct ConvexPolygon {
  std::vector<Eigen::Vector2d> vertices;
};

/// A world is the kernels' FreeSpace (final: its own calls are not virtual).
class World final : public kernels::FreeSpace {
 public:
  /// Throws InputError (naming e.g. "box obstacle 3" or "polygon obstacle 0", the value and the
  /// bound) when the dimension is outside 1…12, dimensions disagree, a value is not finite, a box
  /// is inverted, a polygon is not convex, or polygons appear in a world that is not 2-D.
  World(Box bounds, std::vector<Box> free_regions, std::vector<Box> box_obstacles,
        std::vector<ConvexPolygon> polygon_obstacles = {});

  int dim() const override { return static_cast<int>(bounds_.lo.size()); }
  const Box& bounds() const { return bounds_; }
  const std::vector<Box>& free_regions() const { return free_regions_; }
  const std::vector<Box>& box_obstacles() const { return box_obstacles_; }
  const std::vector<ConvexPolygon>& polygon_obstacles() const { return polygon_obstacles_; }

  /// True when x (dim() values) is inside the bounds, inside some free region (if any) and in no
  /// obstacle. Thread-safe.
  bool is_free(const double* x) const;

  /// True when the closed segment [a, b] meets no obstacle, stays within the bounds and, if there
  /// are free regions, is covered by their union. Used to remove transitions that would cross a
  /// wall. Exact up to rounding: slab clipping for boxes and free regions, Cyrus–Beck clipping
  /// for polygons (a segment ending on or grazing an obstacle's face is blocked). So
  /// segment_free(a, b) implies is_free(a) and is_free(b); a == b is allowed. Thread-safe.
  bool segment_free(const double* a, const double* b) const override;

  /// A lower bound on the distance from x to the nearest point that is not free (obstacle, bounds
  /// or the edge of the free regions); 0 when x is not free. Used to tell interior states.
  /// Exact (Euclidean distance to the nearest obstacle or bounds face) when the world has no free
  /// regions; with free regions, the distance to the edge of the deepest free region containing x
  /// stands in for the distance to the edge of their union. Searches grid rings outwards from x.
  double clearance(const double* x) const override;

 private:
  Box bounds_;
  std::vector<Box> free_regions_;
  std::vector<Box> box_obstacles_;
  std::vector<ConvexPolygon> polygon_obstacles_;

  // Flat copies for the hot loops (implementation detail, see world.cpp).
  std::vector<double> box_flat_;      // obstacle k: lo at [2dk, 2dk+d), hi at [2dk+d, 2dk+2d)
  std::vector<double> free_flat_;     // free regions, same layout
  std::vector<double> halfplanes_;    // (nx, ny, c) per polygon edge: inside is nx x + ny y <= c
  std::vector<int> halfplane_begin_;  // polygon p's edges are [begin[p], begin[p + 1])
  std::vector<double> polygon_bbox_;  // (xlo, ylo, xhi, yhi) per polygon

  // Uniform acceleration grid over the bounds; each list is compressed-row (begin/items).
  std::vector<int> grid_counts_;            // cells per axis
  std::vector<std::int64_t> grid_strides_;  // row-major strides, the last axis varies fastest
  std::vector<double> grid_inv_cell_;       // cells per unit length along each axis
  std::vector<std::int64_t> grid_box_begin_, grid_polygon_begin_, grid_free_begin_;
  std::vector<int> grid_box_items_, grid_polygon_items_, grid_free_items_;
  std::vector<double> grid_box_coords_, grid_free_coords_;  // the items' boxes, in item order

  void build_grid();
  template <int D>
  bool segment_free_impl(const double* a, const double* b) const;  // D = 0: any dimension
  int cell_coord(int axis, double x) const;
  bool segment_covered_by_free_regions(const double* a, const double* dir, const int* cell_lo,
                                       const int* cell_hi) const;
};

/// Loads a world from JSON:
///   {"bounds": {"lo": [..], "hi": [..]},
///    "free_regions": [{"lo": [..], "hi": [..]}, ...],            (optional)
///    "obstacles": [{"type": "box", "lo": [..], "hi": [..]},
///                  {"type": "polygon", "vertices": [[x, y], ...]}, ...]}
/// Optional "name" and "description" strings are ignored; any other unknown key is an error.
/// Errors name the file, the key path (e.g. obstacles[3].hi) and the offending value; JSON syntax
/// errors name file:line:column.
World load_world(const std::string& path);

/// Parses the same format from a string; `source` names it in error messages.
World parse_world(const std::string& json_text, const std::string& source);

/// Serializes to the JSON format above, one object per line (load_world(save) reproduces the
/// world exactly: numbers are written as the shortest decimal that round-trips). Boxes come
/// before polygons in "obstacles"; polygons are written counter-clockwise.
std::string world_to_json(const World& world);

/// Seeded rejection sampling of n ≥ 1 states uniformly in the world's free space (within
/// `region` if given, which must lie inside the bounds). Deterministic and platform-stable: a
/// std::mt19937_64 seeded with `seed` and a 53-bit mapping to [0, 1), dim() draws per candidate.
/// Throws InputError after max(10^6, 1000 n) draws without n free states.
StateSet sample_free_states(const World& world, std::int64_t n, std::uint64_t seed,
                            const Box* region = nullptr);

}  // namespace dwplan
