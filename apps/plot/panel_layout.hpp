#pragma once
// Internal to the renderer: the layout of a figure — its title, the grid of panels and, in each
// panel, the plot area (equal aspect for maps), title, clipped layers, frame, ticks, axis
// labels, legend and colour bar.
#include <cairo.h>

#include "plot/figure.hpp"

namespace dwplan::plot::detail {

/// Draws a validated `f` on `cr` (white background, device units f.width × f.height).
void draw_figure(cairo_t* cr, const Figure& f);

}  // namespace dwplan::plot::detail
