// A panel's legend: placement and entries (legend.hpp).
#include "plot/legend.hpp"

#include <algorithm>
#include <utility>
#include <vector>

#include "plot/cairo_handles.hpp"
#include "plot/layer_drawing.hpp"
#include "plot/text.hpp"

namespace dwplan::plot::detail {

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

}  // namespace dwplan::plot::detail
