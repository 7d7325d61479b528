// Text: font, widths, anchored labels and the font caches' release at exit (text.hpp).
#include "plot/text.hpp"

#include <fontconfig/fontconfig.h>

#include <cstdlib>
#include <mutex>

namespace dwplan::plot::detail {
namespace {

const char* const kFont = "DejaVu Sans";

extern "C" void release_font_caches() {
  cairo_debug_reset_static_data();
  FcFini();
}

}  // namespace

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

void draw_text(cairo_t* cr, const std::string& s, double x, double y, double ax, double ay,
               double angle) {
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

void release_font_caches_at_exit() {
  static std::once_flag once;
  std::call_once(once, [] { std::atexit(release_font_caches); });
}

}  // namespace dwplan::plot::detail
