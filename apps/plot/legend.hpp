#pragma once
// Internal to the renderer: a panel's legend — one entry per labelled layer, in the corner that
// hides the fewest line points.
#include <cairo.h>

#include "plot/axes.hpp"
#include "plot/figure.hpp"

namespace dwplan::plot::detail {

/// The legend of `p` inside the plot area [left, right] × [top, bottom] (device units); nothing
/// when no layer has a label or p.show_legend is false.
void draw_legend(cairo_t* cr, const Panel& p, const Axis& ax, const Axis& ay, double left,
                 double top, double right, double bottom);

}  // namespace dwplan::plot::detail
