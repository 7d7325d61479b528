// World's uniform acceleration grid: the cell size (about 8 cells per object, at most 2^22
// cells) and, per cell, the compressed lists of the obstacles and free regions whose bounding box
// meets it, with their boxes copied in cell order for the hot loops.
#include <algorithm>
#include <cmath>

#include "dwplan/error.hpp"
#include "dwplan/world/world.hpp"
#include "world_grid.hpp"

namespace dwplan {
namespace {

using detail::for_each_cell;
using detail::kMaxWorldDim;

// Grid size: about kCellsPerObject cells per object, at most kMaxGridCells in all.
constexpr double kCellsPerObject = 8.0;
constexpr double kMaxGridCells = double(1 << 22);

}  // namespace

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

}  // namespace dwplan
