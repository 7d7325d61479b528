// World's point queries: is_free (one grid cell's boxes, polygons and free regions) and clearance
// (a lower bound on the distance to the nearest non-free point, by rings of grid cells).
#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Core>

#include "dwplan/world/world.hpp"
#include "world_grid.hpp"

namespace dwplan {
namespace {

using detail::box_contains;
using detail::for_each_cell;
using detail::kMaxWorldDim;

inline double squared_distance_to_box(int dim, const double* lo, const double* hi,
                                      const double* x) {
  double s = 0.0;
  for (int i = 0; i < dim; ++i) {
    const double e = x[i] < lo[i] ? lo[i] - x[i] : (x[i] > hi[i] ? x[i] - hi[i] : 0.0);
    s += e * e;
  }
  return s;
}

// Distance from x to the complement of the closed box (0 when x is outside or on its face).
inline double depth_in_box(int dim, const double* lo, const double* hi, const double* x) {
  double m = std::numeric_limits<double>::infinity();
  for (int i = 0; i < dim; ++i) {
    m = std::min(m, std::min(x[i] - lo[i], hi[i] - x[i]));
  }
  return std::max(m, 0.0);
}

double point_segment_distance(const Eigen::Vector2d& p, const Eigen::Vector2d& a,
                              const Eigen::Vector2d& b) {
  const Eigen::Vector2d ab = b - a;
  const double len2 = ab.squaredNorm();
  double t = len2 > 0.0 ? (p - a).dot(ab) / len2 : 0.0;
  t = std::clamp(t, 0.0, 1.0);
  return (a + t * ab - p).norm();
}

}  // namespace

bool World::is_free(const double* x) const {
  const int d = dim();
  if (!box_contains(d, bounds_.lo.data(), bounds_.hi.data(), x)) return false;
  std::int64_t cell = 0;
  for (int i = 0; i < d; ++i) cell += std::int64_t(cell_coord(i, x[i])) * grid_strides_[i];
  for (std::int64_t k = grid_box_begin_[cell]; k < grid_box_begin_[cell + 1]; ++k) {
    const double* lo = &grid_box_coords_[2 * d * k];
    if (box_contains(d, lo, lo + d, x)) return false;
  }
  for (std::int64_t k = grid_polygon_begin_[cell]; k < grid_polygon_begin_[cell + 1]; ++k) {
    const int p = grid_polygon_items_[k];
    bool inside = true;
    for (int e = halfplane_begin_[p]; e < halfplane_begin_[p + 1] && inside; ++e) {
      const double* h = &halfplanes_[3 * e];
      inside = h[0] * x[0] + h[1] * x[1] <= h[2];
    }
    if (inside) return false;
  }
  if (free_regions_.empty()) return true;
  for (std::int64_t k = grid_free_begin_[cell]; k < grid_free_begin_[cell + 1]; ++k) {
    const double* lo = &grid_free_coords_[2 * d * k];
    if (box_contains(d, lo, lo + d, x)) return true;
  }
  return false;
}

double World::clearance(const double* x) const {
  if (!is_free(x)) return 0.0;
  const int d = dim();
  // The bounds, and the deepest free region containing x (a lower bound on the distance to the
  // edge of the union).
  double best = depth_in_box(d, bounds_.lo.data(), bounds_.hi.data(), x);
  if (!free_regions_.empty()) {
    double inner = 0.0;
    for (std::size_t k = 0; k < free_regions_.size(); ++k) {
      const double* lo = &free_flat_[2 * d * k];
      if (box_contains(d, lo, lo + d, x)) inner = std::max(inner, depth_in_box(d, lo, lo + d, x));
    }
    best = std::min(best, inner);
  }
  if (box_obstacles_.empty() && polygon_obstacles_.empty()) return best;
  // Obstacles: search rings of grid cells around x's cell until no unseen obstacle can be
  // closer than `best`. After ring r, every object not yet listed lies outside the union of
  // cells within Chebyshev distance r of x's cell, i.e. at distance ≥ `reach`.
  int centre[kMaxWorldDim], lo[kMaxWorldDim], hi[kMaxWorldDim];
  int max_ring = 0;
  for (int i = 0; i < d; ++i) {
    centre[i] = cell_coord(i, x[i]);
    max_ring = std::max(max_ring, std::max(centre[i], grid_counts_[i] - 1 - centre[i]));
  }
  double best2 = best * best;
  for (int ring = 0; ring <= max_ring; ++ring) {
    for (int i = 0; i < d; ++i) {
      lo[i] = std::max(centre[i] - ring, 0);
      hi[i] = std::min(centre[i] + ring, grid_counts_[i] - 1);
    }
    for_each_cell(d, lo, hi, grid_strides_.data(), [&](std::int64_t cell) {
      // Only the cells on the ring's shell are new.
      std::int64_t rest = cell;
      bool on_shell = ring == 0;
      for (int i = 0; i < d && !on_shell; ++i) {
        const int c = static_cast<int>(rest / grid_strides_[i]);
        rest -= std::int64_t(c) * grid_strides_[i];
        on_shell = c == centre[i] - ring || c == centre[i] + ring;
      }
      if (!on_shell) return true;
      for (std::int64_t k = grid_box_begin_[cell]; k < grid_box_begin_[cell + 1]; ++k) {
        const double* blo = &grid_box_coords_[2 * d * k];
        best2 = std::min(best2, squared_distance_to_box(d, blo, blo + d, x));
      }
      for (std::int64_t k = grid_polygon_begin_[cell]; k < grid_polygon_begin_[cell + 1]; ++k) {
        const auto& v = polygon_obstacles_[grid_polygon_items_[k]].vertices;
        const Eigen::Vector2d p(x[0], x[1]);
        for (std::size_t e = 0; e < v.size(); ++e) {
          const double dist = point_segment_distance(p, v[e], v[(e + 1) % v.size()]);
          best2 = std::min(best2, dist * dist);
        }
      }
      return true;
    });
    // Distance from x to the outside of the searched cell block.
    double reach = std::numeric_limits<double>::infinity();
    for (int i = 0; i < d; ++i) {
      if (grid_inv_cell_[i] == 0.0) continue;
      const double cell = 1.0 / grid_inv_cell_[i];
      if (lo[i] > 0) reach = std::min(reach, x[i] - (bounds_.lo[i] + lo[i] * cell));
      if (hi[i] < grid_counts_[i] - 1)
        reach = std::min(reach, bounds_.lo[i] + (hi[i] + 1) * cell - x[i]);
    }
    if (reach * reach >= best2) break;
  }
  return std::sqrt(best2);
}

}  // namespace dwplan
