// World: construction and validation (bounds, free regions, box and polygon obstacles: closed
// sets, dimension 1…12, polygons convex and 2-D only), and the flat copies the queries read.
// The queries live beside it: the grid (world_grid.cpp), points and clearance
// (world_point_queries.cpp), segments (world_segment.cpp); the sampler in free_state_sampler.cpp.
#include "dwplan/world/world.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "dwplan/error.hpp"
#include "world_geometry.hpp"
#include "world_grid.hpp"

namespace dwplan {
namespace {

using detail::box_contains;
using detail::kMaxWorldDim;
constexpr double kPi = 3.14159265358979323846;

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

}  // namespace dwplan
