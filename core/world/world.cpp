// World: validation, point and segment tests, clearance, the uniform grid and the free-space
// sampler.
//
// All tests treat boxes, polygons, free regions and bounds as closed sets: a segment that touches
// an obstacle's face is blocked, a point on a free region's face is free. The grid lists, per
// cell, every object whose bounding box meets the (closed) cell. Cell coordinates are computed by
// the same monotone formula, (x − lo)·inv_cell rounded down, for objects and queries, so an object
// that contains a point is always listed in the point's cell, and an object that meets a segment
// is listed in some cell of the segment's bounding box.
#include "dwplan/world/world.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <sstream>

#include "dwplan/error.hpp"
#include "world_geometry.hpp"

namespace dwplan {
namespace {

constexpr int kMaxWorldDim = kMaxStateDim;
constexpr double kPi = 3.14159265358979323846;

// Grid size: about kCellsPerObject cells per object, at most kMaxGridCells in all.
constexpr double kCellsPerObject = 8.0;
constexpr double kMaxGridCells = double(1 << 22);

// Calls f(flat_cell_index) for every cell of the integer box [lo, hi] (inclusive) until f
// returns false; returns false if it was stopped.
template <class F>
bool for_each_cell(int dim, const int* lo, const int* hi, const std::int64_t* strides, F&& f) {
  int idx[kMaxWorldDim];
  std::int64_t flat = 0;
  for (int i = 0; i < dim; ++i) {
    idx[i] = lo[i];
    flat += std::int64_t(lo[i]) * strides[i];
  }
  while (true) {
    if (!f(flat)) return false;
    int axis = dim - 1;
    while (axis >= 0) {
      if (idx[axis] < hi[axis]) {
        ++idx[axis];
        flat += strides[axis];
        break;
      }
      flat -= std::int64_t(idx[axis] - lo[axis]) * strides[axis];
      idx[axis] = lo[axis];
      --axis;
    }
    if (axis < 0) return true;
  }
}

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

inline bool box_contains(int dim, const double* lo, const double* hi, const double* x) {
  for (int i = 0; i < dim; ++i) {
    if (!(x[i] >= lo[i] && x[i] <= hi[i])) return false;
  }
  return true;
}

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

std::string format_vector(const Eigen::VectorXd& v) {
  std::ostringstream out;
  out.precision(17);
  out << "[";
  for (Eigen::Index i = 0; i < v.size(); ++i) out << (i ? ", " : "") << v[i];
  out << "]";
  return out.str();
}

}  // namespace

namespace detail {

std::string box_problem(const Box& box, int dim) {
  std::ostringstream out;
  if (box.lo.size() != dim || box.hi.size() != dim) {
    out << "lo has " << box.lo.size() << " and hi has " << box.hi.size()
        << " values but the world has dimension " << dim;
    return out.str();
  }
  for (int i = 0; i < dim; ++i) {
    if (!std::isfinite(box.lo[i]) || !std::isfinite(box.hi[i])) {
      out.precision(17);
      out << "coordinate " << i << " is not finite (lo = " << box.lo[i] << ", hi = " << box.hi[i]
          << ")";
      return out.str();
    }
    if (box.lo[i] > box.hi[i]) {
      out.precision(17);
      out << "lo[" << i << "] = " << box.lo[i] << " is greater than hi[" << i
          << "] = " << box.hi[i];
      return out.str();
    }
  }
  return "";
}

std::string normalize_convex_polygon(ConvexPolygon& polygon) {
  std::ostringstream out;
  out.precision(17);
  auto& v = polygon.vertices;
  const std::size_t n = v.size();
  if (n < 3) {
    out << "a polygon needs at least 3 vertices, got " << n;
    return out.str();
  }
  double scale = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    if (!v[k].allFinite()) {
      out << "vertex " << k << " = (" << v[k].x() << ", " << v[k].y() << ") is not finite";
      return out.str();
    }
    scale = std::max(scale, v[k].cwiseAbs().maxCoeff());
  }
  double area2 = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    const auto& p = v[k];
    const auto& q = v[(k + 1) % n];
    area2 += p.x() * q.y() - q.x() * p.y();
  }
  if (!(std::abs(area2) > 1e-12 * scale * scale)) {
    out << "the polygon has zero area (degenerate or collinear vertices)";
    return out.str();
  }
  if (area2 < 0.0) std::reverse(v.begin(), v.end());
  double turning = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    const Eigen::Vector2d e0 = v[(k + 1) % n] - v[k];
    const Eigen::Vector2d e1 = v[(k + 2) % n] - v[(k + 1) % n];
    const double cross = e0.x() * e1.y() - e0.y() * e1.x();
    if (cross < -1e-12 * e0.norm() * e1.norm()) {
      out << "the polygon is not convex: it turns the wrong way at vertex " << (k + 1) % n << " = ("
          << v[(k + 1) % n].x() << ", " << v[(k + 1) % n].y() << ")";
      return out.str();
    }
    turning += std::atan2(cross, e0.dot(e1));
  }
  if (turning > 2.0 * kPi * (1.0 + 1e-9)) {
    out << "the polygon is not simple: its boundary winds " << turning / (2.0 * kPi)
        << " times around";
    return out.str();
  }
  return "";
}

}  // namespace detail

bool Box::contains(const double* x) const {
  return box_contains(static_cast<int>(lo.size()), lo.data(), hi.data(), x);
}

World::World(Box bounds, std::vector<Box> free_regions, std::vector<Box> box_obstacles,
             std::vector<ConvexPolygon> polygon_obstacles)
    : bounds_(std::move(bounds)),
      free_regions_(std::move(free_regions)),
      box_obstacles_(std::move(box_obstacles)),
      polygon_obstacles_(std::move(polygon_obstacles)) {
  const Eigen::Index d = bounds_.lo.size();
  DWPLAN_REQUIRE(d >= 1 && d <= kMaxWorldDim && bounds_.hi.size() == d,
                 "world bounds: lo has " << bounds_.lo.size() << " and hi has " << bounds_.hi.size()
                                         << " values; they must agree and lie in 1…"
                                         << kMaxWorldDim);
  const int dim = static_cast<int>(d);
  {
    const std::string problem = detail::box_problem(bounds_, dim);
    DWPLAN_REQUIRE(problem.empty(), "world bounds: " << problem);
    for (int i = 0; i < dim; ++i) {
      DWPLAN_REQUIRE(std::isfinite(bounds_.hi[i] - bounds_.lo[i]),
                     "world bounds: the extent along axis "
                         << i << " (hi − lo = " << bounds_.hi[i] - bounds_.lo[i]
                         << ") is not finite");
    }
  }
  for (std::size_t k = 0; k < free_regions_.size(); ++k) {
    const std::string problem = detail::box_problem(free_regions_[k], dim);
    DWPLAN_REQUIRE(problem.empty(), "free region " << k << ": " << problem);
  }
  for (std::size_t k = 0; k < box_obstacles_.size(); ++k) {
    const std::string problem = detail::box_problem(box_obstacles_[k], dim);
    DWPLAN_REQUIRE(problem.empty(), "box obstacle " << k << ": " << problem);
  }
  DWPLAN_REQUIRE(polygon_obstacles_.empty() || dim == 2,
                 "polygon obstacles need a 2-D world, but the world has dimension " << dim);
  for (std::size_t k = 0; k < polygon_obstacles_.size(); ++k) {
    const std::string problem = detail::normalize_convex_polygon(polygon_obstacles_[k]);
    DWPLAN_REQUIRE(problem.empty(), "polygon obstacle " << k << ": " << problem);
  }

  auto flatten = [dim](const std::vector<Box>& boxes, std::vector<double>& flat) {
    flat.resize(boxes.size() * 2 * dim);
    for (std::size_t k = 0; k < boxes.size(); ++k) {
      for (int i = 0; i < dim; ++i) {
        flat[2 * dim * k + i] = boxes[k].lo[i];
        flat[2 * dim * k + dim + i] = boxes[k].hi[i];
      }
    }
  };
  flatten(box_obstacles_, box_flat_);
  flatten(free_regions_, free_flat_);

  halfplane_begin_.assign(1, 0);
  for (const ConvexPolygon& polygon : polygon_obstacles_) {
    const auto& v = polygon.vertices;
    double xlo = v[0].x(), xhi = v[0].x(), ylo = v[0].y(), yhi = v[0].y();
    for (std::size_t k = 0; k < v.size(); ++k) {
      const Eigen::Vector2d& p = v[k];
      const Eigen::Vector2d& q = v[(k + 1) % v.size()];
      const double nx = q.y() - p.y(), ny = p.x() - q.x();  // outward for counter-clockwise
      halfplanes_.push_back(nx);
      halfplanes_.push_back(ny);
      halfplanes_.push_back(nx * p.x() + ny * p.y());
      xlo = std::min(xlo, p.x());
      xhi = std::max(xhi, p.x());
      ylo = std::min(ylo, p.y());
      yhi = std::max(yhi, p.y());
    }
    halfplane_begin_.push_back(static_cast<int>(halfplanes_.size() / 3));
    polygon_bbox_.insert(polygon_bbox_.end(), {xlo, ylo, xhi, yhi});
  }
  build_grid();
}

inline int World::cell_coord(int axis, double x) const {
  // floor((x − lo)·inv), clamped to the grid; truncation is floor for c ≥ 0 (and avoids a libm
  // call). Monotone in x, which the grid's correctness relies on.
  const double c = (x - bounds_.lo.data()[axis]) * grid_inv_cell_.data()[axis];
  if (!(c >= 0.0)) return 0;  // also NaN
  const int n = grid_counts_.data()[axis];
  return c >= double(n) ? n - 1 : static_cast<int>(c);
}

void World::build_grid() {
  const int d = dim();
  grid_counts_.assign(d, 1);
  grid_inv_cell_.assign(d, 0.0);
  grid_strides_.assign(d, 1);
  const double objects =
      double(box_obstacles_.size() + polygon_obstacles_.size() + free_regions_.size());
  const double target = std::clamp(kCellsPerObject * objects, 1.0, kMaxGridCells);
  // Choose a cubic cell side s so that prod ceil(extent/s) ≈ target; axes thinner than s get
  // one cell and the budget is recomputed over the others.
  std::vector<bool> fixed(d, false);
  for (int i = 0; i < d; ++i) fixed[i] = !(bounds_.hi[i] > bounds_.lo[i]);
  for (int round = 0; round < d; ++round) {
    double log_volume = 0.0, budget = target;
    int free_axes = 0;
    for (int i = 0; i < d; ++i) {
      if (fixed[i]) {
        budget /= grid_counts_[i];
      } else {
        log_volume += std::log(bounds_.hi[i] - bounds_.lo[i]);
        ++free_axes;
      }
    }
    if (free_axes == 0) break;
    const double log_side = (log_volume - std::log(std::max(budget, 1.0))) / free_axes;
    bool changed = false;
    for (int i = 0; i < d; ++i) {
      if (fixed[i]) continue;
      const double cells = std::exp(std::log(bounds_.hi[i] - bounds_.lo[i]) - log_side);
      if (cells < 1.0) {
        grid_counts_[i] = 1;
        fixed[i] = true;
        changed = true;
      } else {
        grid_counts_[i] = static_cast<int>(std::min(std::floor(cells), kMaxGridCells));
      }
    }
    if (!changed) break;
  }
  std::int64_t total = 1;
  for (int i = d - 1; i >= 0; --i) {
    grid_strides_[i] = total;
    total *= grid_counts_[i];
    const double extent = bounds_.hi[i] - bounds_.lo[i];
    grid_inv_cell_[i] = extent > 0.0 ? grid_counts_[i] / extent : 0.0;
  }
  DWPLAN_DEMAND(total >= 1 && double(total) <= 2.0 * kMaxGridCells, "grid cells " << total);

  int lo[kMaxWorldDim], hi[kMaxWorldDim];
  auto fill = [&](std::size_t count, auto&& bbox, std::vector<std::int64_t>& begin,
                  std::vector<int>& items) {
    begin.assign(total + 1, 0);
    for (int pass = 0; pass < 2; ++pass) {
      for (std::size_t k = 0; k < count; ++k) {
        const double *blo, *bhi;
        bbox(k, blo, bhi);
        bool outside = false;
        for (int i = 0; i < d; ++i) {
          if (bhi[i] < bounds_.lo[i] || blo[i] > bounds_.hi[i]) outside = true;
          lo[i] = cell_coord(i, blo[i]);
          hi[i] = cell_coord(i, bhi[i]);
        }
        if (outside) continue;  // can never meet a point or segment inside the bounds
        for_each_cell(d, lo, hi, grid_strides_.data(), [&](std::int64_t cell) {
          if (pass == 0) {
            ++begin[cell + 1];
          } else {
            items[begin[cell]++] = static_cast<int>(k);
          }
          return true;
        });
      }
      if (pass == 0) {
        for (std::int64_t c = 0; c < total; ++c) begin[c + 1] += begin[c];
        items.resize(begin[total]);
      } else {
        // begin[c] now holds the end of cell c; shift back.
        for (std::int64_t c = total; c > 0; --c) begin[c] = begin[c - 1];
        begin[0] = 0;
      }
    }
  };
  fill(
      box_obstacles_.size(),
      [&](std::size_t k, const double*& blo, const double*& bhi) {
        blo = &box_flat_[2 * d * k];
        bhi = blo + d;
      },
      grid_box_begin_, grid_box_items_);
  fill(
      free_regions_.size(),
      [&](std::size_t k, const double*& blo, const double*& bhi) {
        blo = &free_flat_[2 * d * k];
        bhi = blo + d;
      },
      grid_free_begin_, grid_free_items_);
  fill(
      polygon_obstacles_.size(),
      [&](std::size_t k, const double*& blo, const double*& bhi) {
        blo = &polygon_bbox_[4 * k];
        bhi = blo + 2;
      },
      grid_polygon_begin_, grid_polygon_items_);
  // Copies of the boxes in cell order, so the hot loops read one contiguous run per cell.
  auto copy_coords = [d](const std::vector<int>& items, const std::vector<double>& flat,
                         std::vector<double>& coords) {
    coords.resize(items.size() * 2 * d);
    for (std::size_t k = 0; k < items.size(); ++k) {
      std::copy_n(&flat[2 * d * std::size_t(items[k])], 2 * d, &coords[2 * d * k]);
    }
  };
  copy_coords(grid_box_items_, box_flat_, grid_box_coords_);
  copy_coords(grid_free_items_, free_flat_, grid_free_coords_);
}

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

StateSet sample_free_states(const World& world, std::int64_t n, std::uint64_t seed,
                            const Box* region) {
  const int d = world.dim();
  DWPLAN_REQUIRE(n >= 1, "sample_free_states: the number of states must be positive, got " << n);
  Box box = region ? *region : world.bounds();
  if (region) {
    const std::string problem = detail::box_problem(box, d);
    DWPLAN_REQUIRE(problem.empty(), "sample_free_states: sampling region: " << problem);
    for (int i = 0; i < d; ++i) {
      DWPLAN_REQUIRE(box.lo[i] >= world.bounds().lo[i] && box.hi[i] <= world.bounds().hi[i],
                     "sample_free_states: sampling region "
                         << format_vector(box.lo) << " … " << format_vector(box.hi)
                         << " is not inside the world bounds " << format_vector(world.bounds().lo)
                         << " … " << format_vector(world.bounds().hi));
    }
  }
  // Rejection sampling with a 53-bit uniform mapping of mt19937_64 (same bits on every
  // platform; std::uniform_real_distribution is not specified bit for bit).
  std::mt19937_64 rng(seed);
  StateSet states(n, d);
  const std::int64_t max_tries = std::max<std::int64_t>(1000000, 1000 * n);
  std::int64_t tries = 0, accepted = 0;
  double x[kMaxWorldDim];
  while (accepted < n) {
    DWPLAN_REQUIRE(tries < max_tries, "sample_free_states: only "
                                          << accepted << " of " << n << " states found free in "
                                          << tries
                                          << " draws; the free space is empty or too small");
    ++tries;
    for (int i = 0; i < d; ++i) {
      const double u = double(rng() >> 11) * 0x1.0p-53;
      x[i] = box.lo[i] + (box.hi[i] - box.lo[i]) * u;
    }
    if (!world.is_free(x)) continue;
    for (int i = 0; i < d; ++i) states(accepted, i) = x[i];
    ++accepted;
  }
  return states;
}

}  // namespace dwplan
