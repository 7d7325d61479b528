#pragma once
// Internal to the renderer: text on a Cairo context — the font (DejaVu Sans), widths, anchored
// and rotated labels — and the release of the process-wide font caches at exit.
#include <cairo.h>

#include <string>

namespace dwplan::plot::detail {

void set_font(cairo_t* cr, double size, bool bold);

/// The advance width of `s` in the current font, device units.
double text_width(cairo_t* cr, const std::string& s);

/// Draws `s` with its anchor at (x, y): ax, ay ∈ {0, 0.5, 1} = left/centre/right, top/middle/
/// baseline-ish bottom. `angle` rotates around the anchor (radians, counter-clockwise on screen is
/// negative in Cairo's y-down space). Nothing for an empty `s`.
void draw_text(cairo_t* cr, const std::string& s, double x, double y, double ax, double ay,
               double angle = 0);

/// Cairo and fontconfig keep process-wide font caches; this registers (once per process) their
/// release at exit, so that leak checkers (the ASan/LSan CI build) see a clean process. Called
/// on the first drawing.
void release_font_caches_at_exit();

}  // namespace dwplan::plot::detail
