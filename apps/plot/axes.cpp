// A panel's axes: ranges and ticks (axes.hpp).
#include "plot/axes.hpp"

#include <algorithm>
#include <cstdio>
#include <limits>

namespace dwplan::plot::detail {
namespace {

double nice_step(double span, int target) {
  const double raw = span / target;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  const double norm = raw / mag;
  const double step = norm < 1.5 ? 1 : norm < 3 ? 2 : norm < 7 ? 5 : 10;
  return step * mag;
}

std::string format_number(double v, double step) {
  char buffer[64];
  if (std::abs(v) < step * 1e-9) return "0";
  const double a = std::abs(v);
  if (a >= 1e5 || a < 1e-3) {
    std::snprintf(buffer, sizeof buffer, "%.2g", v);
  } else {
    const int decimals = std::max(0, static_cast<int>(-std::floor(std::log10(step) + 1e-9)));
    std::snprintf(buffer, sizeof buffer, "%.*f", std::min(decimals, 6), v);
  }
  return buffer;
}

std::string format_decade(int k) {
  char buffer[32];
  if (k >= -3 && k <= 4)
    std::snprintf(buffer, sizeof buffer, "%g", std::pow(10.0, k));
  else
    std::snprintf(buffer, sizeof buffer, "1e%d", k);
  return buffer;
}

// Data extent of the layers along one axis (y in log10 space when log_y).
Range data_extent(const Panel& p, bool y_axis) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  const auto add = [&](double v) {
    if (y_axis && p.log_y) {
      if (!(v > 0)) return;
      v = std::log10(v);
    }
    if (!finite(v)) return;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  };
  for (const Layer& l : p.layers()) {
    const std::vector<double>& c = y_axis ? l.y : l.x;
    for (double v : c) add(v);
    for (const Rect& r : l.rects) {
      add(y_axis ? r.y0 : r.x0);
      add(y_axis ? r.y1 : r.x1);
    }
    for (const auto& poly : l.polygons)
      for (const Eigen::Vector2d& v : poly) add(y_axis ? v.y() : v.x());
  }
  if (!(lo <= hi)) return {0, 1};
  Range r = widen({lo, hi});
  const double padding = p.pad * (r.hi - r.lo);
  return {r.lo - padding, r.hi + padding};
}

}  // namespace

Range widen(Range r) {
  if (!(r.hi > r.lo)) {
    const double half = r.lo == 0 ? 0.5 : 0.05 * std::abs(r.lo) + 1e-12;
    r.lo -= half;
    r.hi += half;
  }
  return r;
}

std::vector<Tick> linear_ticks(Range r, int target) {
  std::vector<Tick> ticks;
  const double step = nice_step(r.hi - r.lo, target);
  const double first = std::ceil(r.lo / step - 1e-9) * step;
  for (int i = 0; i < 100; ++i) {
    const double v = first + i * step;
    if (v > r.hi + step * 1e-9) break;
    ticks.push_back({v, format_number(v, step)});
  }
  return ticks;
}

std::vector<Tick> log_ticks(Range r) {  // r in log10 space
  std::vector<Tick> ticks;
  const double span = r.hi - r.lo;
  if (span < 0.6) return linear_ticks({std::pow(10.0, r.lo), std::pow(10.0, r.hi)}, 4);
  const int k0 = static_cast<int>(std::floor(r.lo)), k1 = static_cast<int>(std::ceil(r.hi));
  // Up to 2.5 decades: 1, 2, 5 per decade; beyond: decades, thinned to at most ~7 labels.
  const std::vector<double> mantissas =
      span <= 2.5 ? std::vector<double>{1, 2, 5} : std::vector<double>{1};
  const int every = span <= 2.5 ? 1 : std::max(1, static_cast<int>(std::ceil((k1 - k0) / 7.0)));
  for (int k = k0; k <= k1; ++k) {
    if (mantissas.size() == 1 && (k - k0) % every != 0) continue;
    for (double m : mantissas) {
      const double v = m * std::pow(10.0, k);
      const double t = std::log10(v);
      if (t < r.lo - 1e-9 || t > r.hi + 1e-9) continue;
      char buffer[32];
      if (m == 1)
        ticks.push_back({v, format_decade(k)});
      else {
        std::snprintf(buffer, sizeof buffer, "%g", v);
        ticks.push_back({v, buffer});
      }
    }
  }
  return ticks;
}

Range axis_range(const Panel& p, bool y_axis) {
  const auto& given = y_axis ? p.y_range : p.x_range;
  if (given) {
    if (y_axis && p.log_y) return {std::log10(given->first), std::log10(given->second)};
    return {given->first, given->second};
  }
  return data_extent(p, y_axis);
}

}  // namespace dwplan::plot::detail
