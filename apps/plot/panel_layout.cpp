// The layout of a figure and of its panels (panel_layout.hpp).
#include "plot/panel_layout.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#include "plot/axes.hpp"
#include "plot/color_bar.hpp"
#include "plot/layer_drawing.hpp"
#include "plot/legend.hpp"
#include "plot/text.hpp"

namespace dwplan::plot::detail {
namespace {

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

}  // namespace

void draw_figure(cairo_t* cr, const Figure& f) {
  release_font_caches_at_exit();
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

}  // namespace dwplan::plot::detail
