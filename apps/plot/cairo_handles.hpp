#pragma once
// Internal to the renderer: owning handles of Cairo surfaces and contexts, the status check
// that turns a Cairo failure into an exception, and the source colour.
#include <cairo.h>

#include <memory>
#include <stdexcept>
#include <string>

#include "plot/color.hpp"

namespace dwplan::plot::detail {

struct SurfaceDeleter {
  void operator()(cairo_surface_t* s) const { cairo_surface_destroy(s); }
};
struct ContextDeleter {
  void operator()(cairo_t* c) const { cairo_destroy(c); }
};
using SurfacePtr = std::unique_ptr<cairo_surface_t, SurfaceDeleter>;
using ContextPtr = std::unique_ptr<cairo_t, ContextDeleter>;

/// std::runtime_error "cairo: WHAT: STATUS" unless `status` is success.
inline void require_cairo(cairo_status_t status, const char* what) {
  if (status != CAIRO_STATUS_SUCCESS)
    throw std::runtime_error(std::string("cairo: ") + what + ": " + cairo_status_to_string(status));
}

inline void set_color(cairo_t* cr, const Color& c) {
  cairo_set_source_rgba(cr, c.r, c.g, c.b, c.a);
}

}  // namespace dwplan::plot::detail
