#pragma once
// A small plotting layer over Cairo for dwplan's figures (paper Figs. 2–5, 7); include this
// header for all of it. The parts, one concept each:
//   color.hpp          Color, the qualitative palette, the viridis colour map
//   image_format.hpp   PNG / SVG / PDF by name and by file extension
//   figure.hpp         Figure, Panel and its layers: what is drawn (retained mode)
//   figure_output.hpp  save_figure (atomic file output) and render_pixels (in memory)
// The renderer's internals (not for callers): axes.hpp (ranges and ticks), text.hpp,
// color_bar.hpp (colour scales and bars), layer_drawing.hpp, legend.hpp, panel_layout.hpp,
// validation.hpp and cairo_handles.hpp.
#include "plot/color.hpp"
#include "plot/figure.hpp"
#include "plot/figure_output.hpp"
#include "plot/image_format.hpp"
