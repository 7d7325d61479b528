#pragma once
// The primitives every World query shares (private to core/world): the cell coordinate of the
// uniform acceleration grid, the walk over a block of cells, and the closed-box test.
//
// All tests treat boxes, polygons, free regions and bounds as closed sets: a segment that touches
// an obstacle's face is blocked, a point on a free region's face is free. The grid lists, per
// cell, every object whose bounding box meets the (closed) cell. Cell coordinates are computed by
// the same monotone formula, (x − lo)·inv_cell rounded down, for objects and queries, so an object
// that contains a point is always listed in the point's cell, and an object that meets a segment
// is listed in some cell of the segment's bounding box.
#include <cstdint>

#include "dwplan/world/world.hpp"

namespace dwplan {
namespace detail {

constexpr int kMaxWorldDim = kMaxStateDim;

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

inline bool box_contains(int dim, const double* lo, const double* hi, const double* x) {
  for (int i = 0; i < dim; ++i) {
    if (!(x[i] >= lo[i] && x[i] <= hi[i])) return false;
  }
  return true;
}

}  // namespace detail

inline int World::cell_coord(int axis, double x) const {
  // floor((x − lo)·inv), clamped to the grid; truncation is floor for c ≥ 0 (and avoids a libm
  // call). Monotone in x, which the grid's correctness relies on.
  const double c = (x - bounds_.lo.data()[axis]) * grid_inv_cell_.data()[axis];
  if (!(c >= 0.0)) return 0;  // also NaN
  const int n = grid_counts_.data()[axis];
  return c >= double(n) ? n - 1 : static_cast<int>(c);
}

}  // namespace dwplan
