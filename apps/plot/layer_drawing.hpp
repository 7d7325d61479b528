#pragma once
// Internal to the renderer: drawing one layer of a panel (figure.hpp's Layer) through the
// panel's axes, and the markers it and the legend use.
#include <cairo.h>

#include "plot/axes.hpp"
#include "plot/figure.hpp"

namespace dwplan::plot::detail {

/// Adds a square of side d or a disc of diameter d centred at (x, y), device units, to the
/// current path (the caller fills it).
void draw_marker(cairo_t* cr, Marker m, double x, double y, double d);

/// Draws `l` mapped through (ax, ay); scatter values are coloured over `colors`. Points with
/// y ≤ 0 on a log axis are left out, and non-finite points break lines.
void draw_layer(cairo_t* cr, const Axis& ax, const Axis& ay, const Layer& l, Range colors);

}  // namespace dwplan::plot::detail
