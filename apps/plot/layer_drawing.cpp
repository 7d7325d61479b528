// Drawing a panel's layers: rectangles, polygons, scatters, points, polylines and series
// (layer_drawing.hpp).
#include "plot/layer_drawing.hpp"

#include <algorithm>
#include <cmath>

#include "plot/cairo_handles.hpp"
#include "plot/color_bar.hpp"

namespace dwplan::plot::detail {
namespace {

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

}  // namespace

void draw_marker(cairo_t* cr, Marker m, double x, double y, double d) {
  if (m == Marker::square) {
    cairo_rectangle(cr, x - d / 2, y - d / 2, d, d);
  } else {
    cairo_new_sub_path(cr);
    cairo_arc(cr, x, y, d / 2, 0, 2 * M_PI);
  }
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

}  // namespace dwplan::plot::detail
