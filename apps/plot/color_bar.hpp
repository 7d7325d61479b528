#pragma once
// Internal to the renderer: a panel's colour scale — the value range its scatters are coloured
// over, the value → viridis colour map, and the colour bar beside the plot area.
#include <cairo.h>

#include <string>

#include "plot/axes.hpp"
#include "plot/figure.hpp"

namespace dwplan::plot::detail {

/// Whether `p` has a non-empty scatter layer (only then a colour bar is drawn).
bool has_scatter(const Panel& p);

/// The colour range of `p`: the fixed one, else the finite scatter values' range (widened when
/// constant; [0, 1] without any).
Range color_range(const Panel& p);

/// viridis of v's position in r; NaN/±inf → the NaN grey.
Color map_color(double v, Range r);

/// A vertical viridis bar of `r` between `top` and `bottom` at x, ticks and the rotated `label`
/// to its right.
void draw_color_bar(cairo_t* cr, Range r, const std::string& label, double x, double top,
                    double bottom);

}  // namespace dwplan::plot::detail
