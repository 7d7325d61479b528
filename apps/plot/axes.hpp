#pragma once
// Internal to the renderer: a panel's axes — data ranges (log10 space on a log axis), the map
// from data to device coordinates, and the tick values and labels.
#include <cmath>
#include <string>
#include <vector>

#include "plot/figure.hpp"

namespace dwplan::plot::detail {

/// A data interval (log10 space on a log axis).
struct Range {
  double lo = 0, hi = 1;
};

/// One axis of a panel: its data range and the device coordinates of the range's ends.
struct Axis {
  Range range;  // in data space (log10 space when log)
  bool log = false;
  double px0 = 0, px1 = 1;  // device coordinates of range.lo and range.hi
  double map(double v) const {
    const double t = log ? std::log10(v) : v;
    return px0 + (t - range.lo) / (range.hi - range.lo) * (px1 - px0);
  }
};

inline bool finite(double v) { return std::isfinite(v); }

/// A range with hi ≤ lo widened around lo (by ±0.5 at 0, else by ±5 % of lo).
Range widen(Range r);

struct Tick {
  double value;  // data value (not log)
  std::string label;
};

/// About `target` ticks at a 1-2-5 step on r.
std::vector<Tick> linear_ticks(Range r, int target);
/// Ticks of a log axis, r in log10 space: 1, 2, 5 per decade up to 2.5 decades, decades beyond
/// (thinned to ~7 labels), linear ticks below 0.6 decades.
std::vector<Tick> log_ticks(Range r);

/// The range of the x (y_axis = false) or y axis of `p`: the given one, else the extent of the
/// layers' coordinates padded by p.pad (log10 space when p.log_y).
Range axis_range(const Panel& p, bool y_axis);

}  // namespace dwplan::plot::detail
