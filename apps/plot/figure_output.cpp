// Rendering a figure to a Cairo surface and writing it: PNG, SVG or PDF by the extension,
// atomically through OutputDirectory (figure_output.hpp).
#include "plot/figure_output.hpp"

#include <cairo-pdf.h>
#include <cairo-svg.h>
#include <cairo.h>

#include <filesystem>
#include <ostream>

#include "dwplan/error.hpp"
#include "plot/cairo_handles.hpp"
#include "plot/image_format.hpp"
#include "plot/panel_layout.hpp"
#include "plot/validation.hpp"

namespace dwplan::plot {
namespace {

using detail::ContextPtr;
using detail::draw_figure;
using detail::require_cairo;
using detail::SurfacePtr;
using detail::validate_figure;

extern "C" cairo_status_t write_to_ostream(void* closure, const unsigned char* data,
                                           unsigned int length) {
  auto* out = static_cast<std::ostream*>(closure);
  out->write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(length));
  return out->good() ? CAIRO_STATUS_SUCCESS : CAIRO_STATUS_WRITE_ERROR;
}

SurfacePtr render_image(const Figure& figure) {
  validate_figure(figure);
  SurfacePtr surface(cairo_image_surface_create(CAIRO_FORMAT_ARGB32, figure.width, figure.height));
  require_cairo(cairo_surface_status(surface.get()), "image surface");
  ContextPtr cr(cairo_create(surface.get()));
  draw_figure(cr.get(), figure);
  require_cairo(cairo_status(cr.get()), "drawing");
  cairo_surface_flush(surface.get());
  return surface;
}

void write_figure(const Figure& figure, ImageFormat format, std::ostream& out) {
  if (format == ImageFormat::png) {
    SurfacePtr surface = render_image(figure);
    require_cairo(cairo_surface_write_to_png_stream(surface.get(), write_to_ostream, &out),
                  "writing PNG");
    return;
  }
  validate_figure(figure);
  SurfacePtr surface(
      format == ImageFormat::svg
          ? cairo_svg_surface_create_for_stream(write_to_ostream, &out, figure.width, figure.height)
          : cairo_pdf_surface_create_for_stream(write_to_ostream, &out, figure.width,
                                                figure.height));
  require_cairo(cairo_surface_status(surface.get()), "vector surface");
  {
    ContextPtr cr(cairo_create(surface.get()));
    draw_figure(cr.get(), figure);
    require_cairo(cairo_status(cr.get()), "drawing");
  }
  cairo_surface_finish(surface.get());
  require_cairo(cairo_surface_status(surface.get()),
                format == ImageFormat::svg ? "writing SVG" : "writing PDF");
}

}  // namespace

void save_figure(const Figure& figure, const OutputDirectory& directory, const std::string& name) {
  const ImageFormat format = image_format_of(name);
  validate_figure(figure);
  directory.write(name, [&](std::ostream& out) { write_figure(figure, format, out); });
}

void save_figure(const Figure& figure, const std::string& path) {
  const std::filesystem::path p(path);
  DWPLAN_REQUIRE(!p.filename().empty(), "figure path '" << path << "' has no file name");
  const std::string dir = p.has_parent_path() ? p.parent_path().string() : std::string(".");
  image_format_of(path);  // fail before creating the directory
  validate_figure(figure);
  save_figure(figure, OutputDirectory(dir), p.filename().string());
}

std::vector<unsigned char> render_pixels(const Figure& figure, int& stride) {
  SurfacePtr surface = render_image(figure);
  stride = cairo_image_surface_get_stride(surface.get());
  const unsigned char* data = cairo_image_surface_get_data(surface.get());
  return std::vector<unsigned char>(data, data + static_cast<std::size_t>(stride) * figure.height);
}

}  // namespace dwplan::plot
