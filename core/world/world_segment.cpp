// World::segment_free: is the closed segment [a, b] free? Slab clipping for boxes and free
// regions, Cyrus–Beck clipping for polygons, over the grid cells the segment's bounding box
// covers; the coverage walk along the segment for worlds with free regions.
#include <algorithm>
#include <utility>

#include "dwplan/world/world.hpp"
#include "world_grid.hpp"

namespace dwplan {
namespace {

using detail::box_contains;
using detail::for_each_cell;
using detail::kMaxWorldDim;

// Parameter interval [t0, t1] ⊂ [0, 1] of the segment a + t·dir inside the closed box
// [lo, hi]; false when empty (slab test).
inline bool clip_segment_to_box(int dim, const double* a, const double* dir, const double* lo,
                                const double* hi, double& t0, double& t1) {
  double tmin = 0.0, tmax = 1.0;
  for (int i = 0; i < dim; ++i) {
    if (dir[i] == 0.0) {
      if (a[i] < lo[i] || a[i] > hi[i]) return false;
      continue;
    }
    // Division, not multiplication by 1/dir: it is monotone and exact at the endpoints
    // ((b − a) / (b − a) = 1), so a segment ending on a face touches it.
    double ta = (lo[i] - a[i]) / dir[i];
    double tb = (hi[i] - a[i]) / dir[i];
    if (ta > tb) std::swap(ta, tb);
    if (ta > tmin) tmin = ta;
    if (tb < tmax) tmax = tb;
    if (tmin > tmax) return false;
  }
  t0 = tmin;
  t1 = tmax;
  return true;
}

}  // namespace

bool World::segment_covered_by_free_regions(const double* a, const double* dir, const int* cell_lo,
                                            const int* cell_hi) const {
  // Walk along the segment: t is covered up to `t`; each sweep over the candidate regions
  // extends it by the furthest interval that starts at or before t. Terminates because t takes
  // strictly increasing values among the regions' exit parameters.
  const int d = dim();
  double t = 0.0;
  while (true) {
    double best = t;
    bool touches = false;
    for_each_cell(d, cell_lo, cell_hi, grid_strides_.data(), [&](std::int64_t cell) {
      for (std::int64_t k = grid_free_begin_[cell]; k < grid_free_begin_[cell + 1]; ++k) {
        const double* lo = &grid_free_coords_[2 * d * k];
        double t0, t1;
        if (clip_segment_to_box(d, a, dir, lo, lo + d, t0, t1) && t0 <= t) {
          touches = true;
          if (t1 > best) best = t1;
          if (best >= 1.0) return false;  // covered: stop the sweep
        }
      }
      return true;
    });
    if (best >= 1.0) return true;
    if (!touches || best <= t) return false;
    t = best;
  }
}

bool World::segment_free(const double* a, const double* b) const {
  switch (dim()) {  // fixed-size loops for the common dimensions
    case 2:
      return segment_free_impl<2>(a, b);
    case 3:
      return segment_free_impl<3>(a, b);
    default:
      return segment_free_impl<0>(a, b);
  }
}

template <int D>
bool World::segment_free_impl(const double* a, const double* b) const {
  const int d = D > 0 ? D : dim();
  const double* blo = bounds_.lo.data();
  const double* bhi = bounds_.hi.data();
  // The bounds are convex: the segment is inside iff both ends are (also rejects NaN).
  if (!box_contains(d, blo, bhi, a) || !box_contains(d, blo, bhi, b)) return false;
  double dir[kMaxWorldDim], seg_lo[kMaxWorldDim], seg_hi[kMaxWorldDim];
  int cell_lo[kMaxWorldDim], cell_hi[kMaxWorldDim];
  for (int i = 0; i < d; ++i) {
    dir[i] = b[i] - a[i];
    seg_lo[i] = std::min(a[i], b[i]);
    seg_hi[i] = std::max(a[i], b[i]);
    cell_lo[i] = cell_coord(i, seg_lo[i]);
    cell_hi[i] = cell_coord(i, seg_hi[i]);
  }
  // Most candidates of a cell are far from a short segment: a bounding-box test (no division)
  // rejects them before the slab test.
  auto bbox_overlaps = [&](const double* lo, const double* hi, int n) {
    for (int i = 0; i < n; ++i) {
      if (lo[i] > seg_hi[i] || hi[i] < seg_lo[i]) return false;
    }
    return true;
  };
  const bool clear =
      for_each_cell(d, cell_lo, cell_hi, grid_strides_.data(), [&](std::int64_t cell) {
        for (std::int64_t k = grid_box_begin_[cell]; k < grid_box_begin_[cell + 1]; ++k) {
          const double* lo = &grid_box_coords_[2 * d * k];
          double t0, t1;
          if (bbox_overlaps(lo, lo + d, d) && clip_segment_to_box(d, a, dir, lo, lo + d, t0, t1))
            return false;
        }
        for (std::int64_t k = grid_polygon_begin_[cell]; k < grid_polygon_begin_[cell + 1]; ++k) {
          const int p = grid_polygon_items_[k];
          const double* bb = &polygon_bbox_[4 * p];
          double t0, t1;
          if (!bbox_overlaps(bb, bb + 2, 2) || !clip_segment_to_box(2, a, dir, bb, bb + 2, t0, t1))
            continue;
          // Cyrus–Beck clipping against the polygon's half-planes n·x ≤ c.
          bool hit = true;
          for (int e = halfplane_begin_[p]; e < halfplane_begin_[p + 1]; ++e) {
            const double* h = &halfplanes_[3 * e];
            const double num = h[2] - (h[0] * a[0] + h[1] * a[1]);
            const double den = h[0] * dir[0] + h[1] * dir[1];
            if (den == 0.0) {
              if (num < 0.0) {
                hit = false;
                break;
              }
            } else if (den > 0.0) {
              t1 = std::min(t1, num / den);
            } else {
              t0 = std::max(t0, num / den);
            }
            if (t0 > t1) {
              hit = false;
              break;
            }
          }
          if (hit) return false;
        }
        return true;
      });
  if (!clear) return false;
  if (free_regions_.empty()) return true;
  return segment_covered_by_free_regions(a, dir, cell_lo, cell_hi);
}

}  // namespace dwplan
