#include "plot_canvas.hpp"

#include <cairo-pdf.h>
#include <cairo-svg.h>
#include <cairo.h>
#include <fontconfig/fontconfig.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <memory>
#include <mutex>
#include <ostream>
#include <stdexcept>

#include "dwplan/error.hpp"

namespace dwplan::plot {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
const char* const kFont = "DejaVu Sans";

// ---------------------------------------------------------------------------------------------
// Cairo handles.
struct SurfaceDeleter {
  void operator()(cairo_surface_t* s) const { cairo_surface_destroy(s); }
};
struct ContextDeleter {
  void operator()(cairo_t* c) const { cairo_destroy(c); }
};
using SurfacePtr = std::unique_ptr<cairo_surface_t, SurfaceDeleter>;
using ContextPtr = std::unique_ptr<cairo_t, ContextDeleter>;

void require_cairo(cairo_status_t status, const char* what) {
  if (status != CAIRO_STATUS_SUCCESS)
    throw std::runtime_error(std::string("cairo: ") + what + ": " + cairo_status_to_string(status));
}

extern "C" cairo_status_t write_to_ostream(void* closure, const unsigned char* data,
                                           unsigned int length) {
  auto* out = static_cast<std::ostream*>(closure);
  out->write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(length));
  return out->good() ? CAIRO_STATUS_SUCCESS : CAIRO_STATUS_WRITE_ERROR;
}

// ---------------------------------------------------------------------------------------------
// Axes.
struct Range {
  double lo = 0, hi = 1;
};

struct Axis {
  Range range;  // in data space (log10 space when log)
  bool log = false;
  double px0 = 0, px1 = 1;  // device coordinates of range.lo and range.hi
  double map(double v) const {
    const double t = log ? std::log10(v) : v;
    return px0 + (t - range.lo) / (range.hi - range.lo) * (px1 - px0);
  }
};

bool finite(double v) { return std::isfinite(v); }

Range widen(Range r) {
  if (!(r.hi > r.lo)) {
    const double half = r.lo == 0 ? 0.5 : 0.05 * std::abs(r.lo) + 1e-12;
    r.lo -= half;
    r.hi += half;
  }
  return r;
}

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

struct Tick {
  double value;  // data value (not log)
  std::string label;
};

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

// ---------------------------------------------------------------------------------------------
// Text.
void set_font(cairo_t* cr, double size, bool bold) {
  cairo_select_font_face(cr, kFont, CAIRO_FONT_SLANT_NORMAL,
                         bold ? CAIRO_FONT_WEIGHT_BOLD : CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, size);
}

double text_width(cairo_t* cr, const std::string& s) {
  cairo_text_extents_t e;
  cairo_text_extents(cr, s.c_str(), &e);
  return e.x_advance;
}

// Draws `s` with its anchor at (x, y): ax, ay ∈ {0, 0.5, 1} = left/centre/right, top/middle/
// baseline-ish bottom. `angle` rotates around the anchor (radians, counter-clockwise on screen is
// negative in Cairo's y-down space).
void draw_text(cairo_t* cr, const std::string& s, double x, double y, double ax, double ay,
               double angle = 0) {
  if (s.empty()) return;
  cairo_font_extents_t fe;
  cairo_font_extents(cr, &fe);
  const double w = text_width(cr, s);
  const double h = fe.ascent * 0.8;  // cap height, roughly
  cairo_save(cr);
  cairo_translate(cr, x, y);
  cairo_rotate(cr, angle);
  cairo_move_to(cr, -ax * w, ay * h);
  cairo_show_text(cr, s.c_str());
  cairo_restore(cr);
}

void set_color(cairo_t* cr, const Color& c) { cairo_set_source_rgba(cr, c.r, c.g, c.b, c.a); }

// ---------------------------------------------------------------------------------------------
// Validation.
void validate_panel(const Panel& p, std::size_t index) {
  for (std::size_t k = 0; k < p.layers().size(); ++k) {
    const Layer& l = p.layers()[k];
    const auto where = [&] {
      return "figure panel " + std::to_string(index) + " layer " + std::to_string(k);
    };
    DWPLAN_REQUIRE(l.x.size() == l.y.size(),
                   where() << ": " << l.x.size() << " x values but " << l.y.size() << " y values");
    if (l.kind == Layer::Kind::scatter) {
      DWPLAN_REQUIRE(l.values.size() == l.x.size(), where()
                                                        << ": " << l.values.size() << " values for "
                                                        << l.x.size() << " points");
      DWPLAN_REQUIRE(l.size > 0 && finite(l.size),
                     where() << ": marker size " << l.size << " must be finite and > 0");
    }
    if (l.kind == Layer::Kind::scatter || l.kind == Layer::Kind::points) {
      for (std::size_t i = 0; i < l.x.size(); ++i)
        DWPLAN_REQUIRE(finite(l.x[i]) && finite(l.y[i]), where() << ": point " << i << " ("
                                                                 << l.x[i] << ", " << l.y[i]
                                                                 << ") is not finite");
    }
    for (const Rect& r : l.rects)
      DWPLAN_REQUIRE(finite(r.x0) && finite(r.x1) && finite(r.y0) && finite(r.y1),
                     where() << ": rectangle with a non-finite corner");
    for (const auto& poly : l.polygons) {
      DWPLAN_REQUIRE(poly.size() >= 3,
                     where() << ": polygon with " << poly.size() << " vertices (at least 3)");
      for (const Eigen::Vector2d& v : poly)
        DWPLAN_REQUIRE(v.allFinite(), where() << ": polygon with a non-finite vertex");
    }
  }
  const auto check_range = [&](const std::optional<std::pair<double, double>>& r,
                               const char* name) {
    if (r)
      DWPLAN_REQUIRE(finite(r->first) && finite(r->second) && r->first < r->second,
                     "figure panel " << index << ": " << name << " [" << r->first << ", "
                                     << r->second << "] must be finite with lo < hi");
  };
  check_range(p.x_range, "x_range");
  check_range(p.y_range, "y_range");
  if (p.log_y && p.y_range)
    DWPLAN_REQUIRE(p.y_range->first > 0, "figure panel " << index << ": log y_range starts at "
                                                         << p.y_range->first << " (must be > 0)");
  if (!p.color_scale.automatic)
    DWPLAN_REQUIRE(
        finite(p.color_scale.lo) && finite(p.color_scale.hi) && p.color_scale.lo < p.color_scale.hi,
        "figure panel " << index << ": colour scale [" << p.color_scale.lo << ", "
                        << p.color_scale.hi << "] must be finite with lo < hi");
}

void validate_figure(const Figure& f) {
  DWPLAN_REQUIRE(!f.panels.empty(), "figure '" << f.title << "' has no panel");
  DWPLAN_REQUIRE(f.width >= 64 && f.width <= 10000 && f.height >= 64 && f.height <= 10000,
                 "figure size " << f.width << " x " << f.height << " outside 64 … 10000");
  DWPLAN_REQUIRE(f.columns >= 1, "figure columns = " << f.columns << " (must be ≥ 1)");
  for (std::size_t i = 0; i < f.panels.size(); ++i) validate_panel(f.panels[i], i);
}

// ---------------------------------------------------------------------------------------------
// Panel rendering.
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

Range axis_range(const Panel& p, bool y_axis) {
  const auto& given = y_axis ? p.y_range : p.x_range;
  if (given) {
    if (y_axis && p.log_y) return {std::log10(given->first), std::log10(given->second)};
    return {given->first, given->second};
  }
  return data_extent(p, y_axis);
}

void draw_marker(cairo_t* cr, Marker m, double x, double y, double d) {
  if (m == Marker::square) {
    cairo_rectangle(cr, x - d / 2, y - d / 2, d, d);
  } else {
    cairo_new_sub_path(cr);
    cairo_arc(cr, x, y, d / 2, 0, 2 * M_PI);
  }
}

// Strokes a polyline through the mapped points, breaking at invalid ones.
void stroke_path(cairo_t* cr, const Axis& ax, const Axis& ay, const Layer& l) {
  bool pen_down = false;
  for (std::size_t i = 0; i < l.x.size(); ++i) {
    const bool ok = finite(l.x[i]) && finite(l.y[i]) && (!ay.log || l.y[i] > 0);
    if (!ok) {
      pen_down = false;
      continue;
    }
    const double px = ax.map(l.x[i]), py = ay.map(l.y[i]);
    if (pen_down)
      cairo_line_to(cr, px, py);
    else
      cairo_move_to(cr, px, py);
    pen_down = true;
  }
  cairo_set_line_width(cr, l.width);
  cairo_set_line_join(cr, CAIRO_LINE_JOIN_ROUND);
  cairo_set_line_cap(cr, CAIRO_LINE_CAP_ROUND);
  if (l.dashed) {
    const double dashes[] = {6.0, 4.0};
    cairo_set_dash(cr, dashes, 2, 0);
  }
  set_color(cr, l.color);
  cairo_stroke(cr);
  cairo_set_dash(cr, nullptr, 0, 0);
}

void draw_layer(cairo_t* cr, const Axis& ax, const Axis& ay, const Layer& l, Range colors) {
  switch (l.kind) {
    case Layer::Kind::rectangles:
    case Layer::Kind::rectangle_outlines:
      for (const Rect& r : l.rects) {
        const double x0 = ax.map(std::min(r.x0, r.x1)), x1 = ax.map(std::max(r.x0, r.x1));
        const double y0 = ay.map(std::max(r.y0, r.y1)), y1 = ay.map(std::min(r.y0, r.y1));
        cairo_rectangle(cr, x0, y0, x1 - x0, y1 - y0);
      }
      set_color(cr, l.color);
      if (l.kind == Layer::Kind::rectangles) {
        cairo_fill(cr);
      } else {
        cairo_set_line_width(cr, l.width);
        cairo_stroke(cr);
      }
      break;
    case Layer::Kind::polygons:
      for (const auto& poly : l.polygons) {
        cairo_move_to(cr, ax.map(poly[0].x()), ay.map(poly[0].y()));
        for (std::size_t i = 1; i < poly.size(); ++i)
          cairo_line_to(cr, ax.map(poly[i].x()), ay.map(poly[i].y()));
        cairo_close_path(cr);
      }
      set_color(cr, l.color);
      cairo_fill(cr);
      break;
    case Layer::Kind::scatter: {
      const double d =
          std::max(1.0, l.size * std::abs(ax.px1 - ax.px0) / (ax.range.hi - ax.range.lo));
      for (std::size_t i = 0; i < l.x.size(); ++i) {
        draw_marker(cr, l.marker, ax.map(l.x[i]), ay.map(l.y[i]), d);
        set_color(cr, map_color(l.values[i], colors));
        cairo_fill(cr);
      }
      break;
    }
    case Layer::Kind::points:
      for (std::size_t i = 0; i < l.x.size(); ++i) {
        if (ay.log && !(l.y[i] > 0)) continue;
        draw_marker(cr, l.marker, ax.map(l.x[i]), ay.map(l.y[i]), l.size);
      }
      set_color(cr, l.color);
      cairo_fill(cr);
      break;
    case Layer::Kind::polyline:
      stroke_path(cr, ax, ay, l);
      break;
    case Layer::Kind::series:
      stroke_path(cr, ax, ay, l);
      for (std::size_t i = 0; i < l.x.size(); ++i) {
        if (!finite(l.x[i]) || !finite(l.y[i]) || (ay.log && !(l.y[i] > 0))) continue;
        draw_marker(cr, Marker::disc, ax.map(l.x[i]), ay.map(l.y[i]), 3 + 1.5 * l.width);
      }
      set_color(cr, l.color);
      cairo_fill(cr);
      break;
  }
}

void draw_legend(cairo_t* cr, const Panel& p, const Axis& ax, const Axis& ay, double left,
                 double top, double right, double bottom) {
  std::vector<const Layer*> entries;
  for (const Layer& l : p.layers())
    if (!l.label.empty()) entries.push_back(&l);
  if (entries.empty() || !p.show_legend) return;
  set_font(cr, 11, false);
  double text_w = 0;
  for (const Layer* l : entries) text_w = std::max(text_w, text_width(cr, l->label));
  const double row = 16, sample = 24, padding = 6;
  const double w = padding * 3 + sample + text_w, h = padding * 2 + row * entries.size();
  // The preferred corner unless another one covers fewer line/series points (charts).
  const auto origin = [&](Corner c) {
    const bool at_right = c == Corner::top_right || c == Corner::bottom_right;
    const bool at_top = c == Corner::top_right || c == Corner::top_left;
    return std::make_pair(at_right ? right - w - 8 : left + 8, at_top ? top + 8 : bottom - h - 8);
  };
  const auto covered = [&](Corner c) {
    const auto [bx, by] = origin(c);
    int n = 0;
    for (const Layer& l : p.layers()) {
      if (l.kind != Layer::Kind::series && l.kind != Layer::Kind::polyline) continue;
      for (std::size_t i = 0; i < l.x.size(); ++i) {
        if (!finite(l.x[i]) || !finite(l.y[i]) || (ay.log && !(l.y[i] > 0))) continue;
        const double px = ax.map(l.x[i]), py = ay.map(l.y[i]);
        n += px >= bx - 4 && px <= bx + w + 4 && py >= by - 4 && py <= by + h + 4;
      }
    }
    return n;
  };
  Corner best = p.legend_corner;
  int best_count = covered(best);
  for (Corner c : {Corner::top_right, Corner::top_left, Corner::bottom_right, Corner::bottom_left})
    if (best_count > 0 && covered(c) < best_count) {
      best = c;
      best_count = covered(c);
    }
  const auto [x, y] = origin(best);
  cairo_rectangle(cr, x, y, w, h);
  cairo_set_source_rgba(cr, 1, 1, 1, 0.88);
  cairo_fill_preserve(cr);
  cairo_set_source_rgb(cr, 0.6, 0.6, 0.6);
  cairo_set_line_width(cr, 0.8);
  cairo_stroke(cr);
  for (std::size_t i = 0; i < entries.size(); ++i) {
    const Layer& l = *entries[i];
    const double cy = y + padding + row * (i + 0.5), sx = x + padding;
    set_color(cr, l.color);
    switch (l.kind) {
      case Layer::Kind::polyline:
      case Layer::Kind::series:
        cairo_move_to(cr, sx, cy);
        cairo_line_to(cr, sx + sample, cy);
        cairo_set_line_width(cr, std::max(1.5, l.width));
        if (l.dashed) {
          const double dashes[] = {5.0, 3.0};
          cairo_set_dash(cr, dashes, 2, 0);
        }
        cairo_stroke(cr);
        cairo_set_dash(cr, nullptr, 0, 0);
        if (l.kind == Layer::Kind::series) {
          draw_marker(cr, Marker::disc, sx + sample / 2, cy, 3 + 1.5 * l.width);
          cairo_fill(cr);
        }
        break;
      case Layer::Kind::rectangle_outlines:
        cairo_rectangle(cr, sx + 4, cy - 5, sample - 8, 10);
        cairo_set_line_width(cr, std::max(1.0, l.width));
        cairo_stroke(cr);
        break;
      case Layer::Kind::points:
        draw_marker(cr, l.marker, sx + sample / 2, cy, std::min(12.0, std::max(5.0, l.size)));
        cairo_fill(cr);
        break;
      default:
        cairo_rectangle(cr, sx + 4, cy - 5, sample - 8, 10);
        cairo_fill(cr);
        break;
    }
    cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
    draw_text(cr, l.label, sx + sample + padding, cy, 0, 0.5);
  }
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

void draw_panel(cairo_t* cr, const Panel& p, double x0, double y0, double w, double h) {
  const bool bar = has_scatter(p) && p.color_scale.show_bar;
  const double title_h = p.title.empty() ? 6 : 26;
  double left = x0 + 52 + (p.y_label.empty() ? 0 : 18);
  double right = x0 + w - 14 - (bar ? 78 : 0);
  double top = y0 + title_h + 4;
  double bottom = y0 + h - 26 - (p.x_label.empty() ? 0 : 18);
  if (right - left < 10) right = left + 10;
  if (bottom - top < 10) bottom = top + 10;

  Axis ax, ay;
  ax.range = axis_range(p, false);
  ay.range = axis_range(p, true);
  ay.log = p.log_y;
  if (p.equal_aspect) {
    const double sx = (right - left) / (ax.range.hi - ax.range.lo);
    const double sy = (bottom - top) / (ay.range.hi - ay.range.lo);
    const double s = std::min(sx, sy);
    const double pw = s * (ax.range.hi - ax.range.lo), ph = s * (ay.range.hi - ay.range.lo);
    const double cx = (left + right) / 2, cy = (top + bottom) / 2;
    left = cx - pw / 2;
    right = cx + pw / 2;
    top = cy - ph / 2;
    bottom = cy + ph / 2;
  }
  ax.px0 = left;
  ax.px1 = right;
  ay.px0 = bottom;
  ay.px1 = top;

  // Title.
  if (!p.title.empty()) {
    cairo_set_source_rgb(cr, 0.05, 0.05, 0.05);
    set_font(cr, 13, true);
    draw_text(cr, p.title, (left + right) / 2, y0 + 17, 0.5, 0.5);
  }

  // Layers, clipped to the plot area.
  const Range colors = color_range(p);
  cairo_save(cr);
  cairo_rectangle(cr, left, top, right - left, bottom - top);
  cairo_clip(cr);
  for (const Layer& l : p.layers()) draw_layer(cr, ax, ay, l, colors);
  cairo_restore(cr);

  // Frame and ticks.
  cairo_set_source_rgb(cr, 0.15, 0.15, 0.15);
  cairo_set_line_width(cr, 1);
  cairo_rectangle(cr, left, top, right - left, bottom - top);
  cairo_stroke(cr);
  set_font(cr, 10, false);
  for (const Tick& t : linear_ticks(ax.range, std::max(2, static_cast<int>((right - left) / 80)))) {
    const double px = ax.map(t.value);
    cairo_move_to(cr, px, bottom);
    cairo_line_to(cr, px, bottom + 4);
    cairo_stroke(cr);
    draw_text(cr, t.label, px, bottom + 15, 0.5, 0.5);
  }
  const std::vector<Tick> yticks =
      p.log_y ? log_ticks(ay.range)
              : linear_ticks(ay.range, std::max(2, static_cast<int>((bottom - top) / 50)));
  double ytick_w = 0;
  for (const Tick& t : yticks) {
    if (p.log_y && !(t.value > 0)) continue;
    const double py = ay.map(t.value);
    if (py < top - 0.5 || py > bottom + 0.5) continue;
    cairo_move_to(cr, left - 4, py);
    cairo_line_to(cr, left, py);
    cairo_stroke(cr);
    draw_text(cr, t.label, left - 6, py, 1, 0.5);
    ytick_w = std::max(ytick_w, text_width(cr, t.label));
  }
  set_font(cr, 11, false);
  if (!p.x_label.empty()) draw_text(cr, p.x_label, (left + right) / 2, bottom + 34, 0.5, 0.5);
  if (!p.y_label.empty())
    draw_text(cr, p.y_label, std::max(x0 + 12, left - 12 - ytick_w), (top + bottom) / 2, 0.5, 0,
              -M_PI / 2);

  draw_legend(cr, p, ax, ay, left, top, right, bottom);
  if (bar) draw_color_bar(cr, colors, p.color_scale.label, right + 12, top, bottom);
}

// Cairo and fontconfig keep process-wide font caches; free them at exit so that leak checkers
// (the ASan/LSan CI build) see a clean process. Registered on the first drawing.
extern "C" void release_font_caches() {
  cairo_debug_reset_static_data();
  FcFini();
}

void draw_figure(cairo_t* cr, const Figure& f) {
  static std::once_flag once;
  std::call_once(once, [] { std::atexit(release_font_caches); });
  cairo_set_source_rgb(cr, 1, 1, 1);
  cairo_paint(cr);
  const double title_h = f.title.empty() ? 0 : 34;
  if (!f.title.empty()) {
    cairo_set_source_rgb(cr, 0, 0, 0);
    set_font(cr, 16, true);
    draw_text(cr, f.title, f.width / 2.0, 19, 0.5, 0.5);
  }
  const int n = static_cast<int>(f.panels.size());
  const int columns = std::min(f.columns, n);
  const int rows = (n + columns - 1) / columns;
  const double cw = static_cast<double>(f.width) / columns;
  const double ch = (f.height - title_h) / rows;
  for (int i = 0; i < n; ++i) {
    const int r = i / columns, c = i % columns;
    draw_panel(cr, f.panels[i], c * cw, title_h + r * ch, cw, ch);
  }
}

SurfacePtr render_image(const Figure& figure) {
  validate_figure(figure);
  SurfacePtr surface(cairo_image_surface_create(CAIRO_FORMAT_ARGB32, figure.width, figure.height));
  require_cairo(cairo_surface_status(surface.get()), "image surface");
  ContextPtr cr(cairo_create(surface.get()));
  draw_figure(cr.get(), figure);
  require_cairo(cairo_status(cr.get()), "drawing");
  cairo_surface_flush(surface.get());
  return surface;
}

void write_figure(const Figure& figure, ImageFormat format, std::ostream& out) {
  if (format == ImageFormat::png) {
    SurfacePtr surface = render_image(figure);
    require_cairo(cairo_surface_write_to_png_stream(surface.get(), write_to_ostream, &out),
                  "writing PNG");
    return;
  }
  validate_figure(figure);
  SurfacePtr surface(
      format == ImageFormat::svg
          ? cairo_svg_surface_create_for_stream(write_to_ostream, &out, figure.width, figure.height)
          : cairo_pdf_surface_create_for_stream(write_to_ostream, &out, figure.width,
                                                figure.height));
  require_cairo(cairo_surface_status(surface.get()), "vector surface");
  {
    ContextPtr cr(cairo_create(surface.get()));
    draw_figure(cr.get(), figure);
    require_cairo(cairo_status(cr.get()), "drawing");
  }
  cairo_surface_finish(surface.get());
  require_cairo(cairo_surface_status(surface.get()),
                format == ImageFormat::svg ? "writing SVG" : "writing PDF");
}

Layer make_layer(Layer::Kind kind, std::vector<double> x, std::vector<double> y, Color color,
                 const std::string& label) {
  Layer l;
  l.kind = kind;
  l.x = std::move(x);
  l.y = std::move(y);
  l.color = color;
  l.label = label;
  return l;
}

}  // namespace

// -------------------------------------------------------------------------------------------------
Color palette(int i) {
  static const Color colors[] = {
      {0.000, 0.447, 0.698}, {0.835, 0.369, 0.000}, {0.000, 0.620, 0.451}, {0.800, 0.475, 0.655},
      {0.902, 0.624, 0.000}, {0.337, 0.706, 0.914}, {0.941, 0.894, 0.259}, {0.0, 0.0, 0.0}};
  const int n = static_cast<int>(sizeof colors / sizeof colors[0]);
  return colors[((i % n) + n) % n];
}

const std::vector<std::pair<double, Color>>& viridis_stops() {
  // Entries 0, 16, …, 240 and 255 of the 256-entry viridis table.
  static const std::vector<std::pair<double, Color>> stops = [] {
    const int index[] = {0,   16,  32,  48,  64,  80,  96,  112, 128,
                         144, 160, 176, 192, 208, 224, 240, 255};
    const double rgb[][3] = {{0.267004, 0.004874, 0.329415}, {0.282327, 0.094955, 0.417331},
                             {0.278826, 0.175490, 0.483397}, {0.258965, 0.251537, 0.524736},
                             {0.229739, 0.322361, 0.545706}, {0.199430, 0.387607, 0.554642},
                             {0.172719, 0.448791, 0.557885}, {0.149039, 0.508051, 0.557250},
                             {0.127568, 0.566949, 0.550556}, {0.120638, 0.625828, 0.533488},
                             {0.157851, 0.683765, 0.501686}, {0.246070, 0.738910, 0.452024},
                             {0.369214, 0.788888, 0.382914}, {0.515992, 0.831158, 0.294279},
                             {0.678489, 0.863742, 0.189503}, {0.845561, 0.887322, 0.099702},
                             {0.993248, 0.906157, 0.143936}};
    std::vector<std::pair<double, Color>> s;
    for (int k = 0; k < 17; ++k)
      s.push_back({index[k] / 255.0, Color{rgb[k][0], rgb[k][1], rgb[k][2], 1}});
    return s;
  }();
  return stops;
}

Color viridis(double t) {
  if (std::isnan(t)) return {0.6, 0.6, 0.6, 1};
  t = std::clamp(t, 0.0, 1.0);
  const auto& s = viridis_stops();
  std::size_t k = 1;
  while (k + 1 < s.size() && s[k].first < t) ++k;
  const double u = (t - s[k - 1].first) / (s[k].first - s[k - 1].first);
  const Color& a = s[k - 1].second;
  const Color& b = s[k].second;
  return {a.r + u * (b.r - a.r), a.g + u * (b.g - a.g), a.b + u * (b.b - a.b), 1};
}

double relative_luminance(const Color& c) {
  const auto linear = [](double v) {
    return v <= 0.04045 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4);
  };
  return 0.2126 * linear(c.r) + 0.7152 * linear(c.g) + 0.0722 * linear(c.b);
}

ImageFormat parse_image_format(const std::string& name) {
  if (name == "png") return ImageFormat::png;
  if (name == "svg") return ImageFormat::svg;
  if (name == "pdf") return ImageFormat::pdf;
  DWPLAN_REQUIRE(false, "image format '" << name << "' is not one of png, svg, pdf");
  return ImageFormat::png;
}

ImageFormat image_format_of(const std::string& file_name) {
  std::string ext = std::filesystem::path(file_name).extension().string();
  for (char& ch : ext) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  DWPLAN_REQUIRE(ext == ".png" || ext == ".svg" || ext == ".pdf",
                 "figure file '" << file_name << "': extension must be .png, .svg or .pdf");
  return parse_image_format(ext.substr(1));
}

const char* extension(ImageFormat format) {
  switch (format) {
    case ImageFormat::png:
      return "png";
    case ImageFormat::svg:
      return "svg";
    case ImageFormat::pdf:
      return "pdf";
  }
  return "png";
}

Panel& Panel::add_rectangles(std::vector<Rect> rects, Color fill, const std::string& label) {
  Layer l = make_layer(Layer::Kind::rectangles, {}, {}, fill, label);
  l.rects = std::move(rects);
  layers_.push_back(std::move(l));
  return *this;
}

Panel& Panel::add_rectangle_outlines(std::vector<Rect> rects, Color stroke, double width,
                                     const std::string& label) {
  Layer l = make_layer(Layer::Kind::rectangle_outlines, {}, {}, stroke, label);
  l.rects = std::move(rects);
  l.width = width;
  layers_.push_back(std::move(l));
  return *this;
}

Panel& Panel::add_polygons(std::vector<std::vector<Eigen::Vector2d>> polygons, Color fill) {
  Layer l = make_layer(Layer::Kind::polygons, {}, {}, fill, "");
  l.polygons = std::move(polygons);
  layers_.push_back(std::move(l));
  return *this;
}

Panel& Panel::add_scatter(std::vector<double> x, std::vector<double> y, std::vector<double> values,
                          Marker marker, double size) {
  Layer l = make_layer(Layer::Kind::scatter, std::move(x), std::move(y), {}, "");
  l.values = std::move(values);
  l.marker = marker;
  l.size = size;
  layers_.push_back(std::move(l));
  return *this;
}

Panel& Panel::add_points(std::vector<double> x, std::vector<double> y, Color color, Marker marker,
                         double diameter_px, const std::string& label) {
  Layer l = make_layer(Layer::Kind::points, std::move(x), std::move(y), color, label);
  l.marker = marker;
  l.size = diameter_px;
  layers_.push_back(std::move(l));
  return *this;
}

Panel& Panel::add_polyline(std::vector<double> x, std::vector<double> y, Color color,
                           double width_px, const std::string& label, bool dashed) {
  Layer l = make_layer(Layer::Kind::polyline, std::move(x), std::move(y), color, label);
  l.width = width_px;
  l.dashed = dashed;
  layers_.push_back(std::move(l));
  return *this;
}

Panel& Panel::add_series(std::vector<double> x, std::vector<double> y, const std::string& label,
                         Color color, bool dashed) {
  Layer l = make_layer(Layer::Kind::series, std::move(x), std::move(y), color, label);
  l.width = 1.8;
  l.dashed = dashed;
  l.markers = true;
  layers_.push_back(std::move(l));
  return *this;
}

void save_figure(const Figure& figure, const OutputDirectory& directory, const std::string& name) {
  const ImageFormat format = image_format_of(name);
  validate_figure(figure);
  directory.write(name, [&](std::ostream& out) { write_figure(figure, format, out); });
}

void save_figure(const Figure& figure, const std::string& path) {
  const std::filesystem::path p(path);
  DWPLAN_REQUIRE(!p.filename().empty(), "figure path '" << path << "' has no file name");
  const std::string dir = p.has_parent_path() ? p.parent_path().string() : std::string(".");
  image_format_of(path);  // fail before creating the directory
  validate_figure(figure);
  save_figure(figure, OutputDirectory(dir), p.filename().string());
}

std::vector<unsigned char> render_pixels(const Figure& figure, int& stride) {
  SurfacePtr surface = render_image(figure);
  stride = cairo_image_surface_get_stride(surface.get());
  const unsigned char* data = cairo_image_surface_get_data(surface.get());
  return std::vector<unsigned char>(data, data + static_cast<std::size_t>(stride) * figure.height);
}

}  // namespace dwplan::plot
