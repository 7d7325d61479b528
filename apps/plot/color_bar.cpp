// Colour scales and colour bars of panels (color_bar.hpp).
#include "plot/color_bar.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "plot/text.hpp"

namespace dwplan::plot::detail {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

}  // namespace

bool has_scatter(const Panel& p) {
  for (const Layer& l : p.layers())
    if (l.kind == Layer::Kind::scatter && !l.x.empty()) return true;
  return false;
}

Range color_range(const Panel& p) {
  if (!p.color_scale.automatic) return {p.color_scale.lo, p.color_scale.hi};
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const Layer& l : p.layers()) {
    if (l.kind != Layer::Kind::scatter) continue;
    for (double v : l.values)
      if (finite(v)) {
        lo = std::min(lo, v);
        hi = std::max(hi, v);
      }
  }
  if (!(lo <= hi)) return {0, 1};
  return widen({lo, hi});
}

Color map_color(double v, Range r) {
  if (!finite(v)) return viridis(kNaN);
  return viridis((v - r.lo) / (r.hi - r.lo));
}

void draw_color_bar(cairo_t* cr, Range r, const std::string& label, double x, double top,
                    double bottom) {
  const double w = 14;
  cairo_pattern_t* pattern = cairo_pattern_create_linear(0, bottom, 0, top);
  for (const auto& [t, c] : viridis_stops())
    cairo_pattern_add_color_stop_rgb(pattern, t, c.r, c.g, c.b);
  cairo_rectangle(cr, x, top, w, bottom - top);
  cairo_set_source(cr, pattern);
  cairo_fill_preserve(cr);
  cairo_pattern_destroy(pattern);
  cairo_set_source_rgb(cr, 0.2, 0.2, 0.2);
  cairo_set_line_width(cr, 0.8);
  cairo_stroke(cr);
  set_font(cr, 10, false);
  double label_w = 0;
  for (const Tick& t : linear_ticks(r, 5)) {
    const double y = bottom + (t.value - r.lo) / (r.hi - r.lo) * (top - bottom);
    cairo_move_to(cr, x + w, y);
    cairo_line_to(cr, x + w + 4, y);
    cairo_stroke(cr);
    draw_text(cr, t.label, x + w + 6, y, 0, 0.5);
    label_w = std::max(label_w, text_width(cr, t.label));
  }
  set_font(cr, 11, false);
  draw_text(cr, label, x + w + 12 + label_w + 4, (top + bottom) / 2, 0.5, 1, -M_PI / 2);
}

}  // namespace dwplan::plot::detail
