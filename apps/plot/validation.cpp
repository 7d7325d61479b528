// Validation of a Figure before rendering (validation.hpp).
#include "plot/validation.hpp"

#include <string>

#include "dwplan/error.hpp"
#include "plot/axes.hpp"

namespace dwplan::plot::detail {
namespace {

void validate_panel(const Panel& p, std::size_t index) {
  for (std::size_t k = 0; k < p.layers().size(); ++k) {
    const Layer& l = p.layers()[k];
    const auto where = [&] {
      return "figure panel " + std::to_string(index) + " layer " + std::to_string(k);
    };
    DWPLAN_REQUIRE(l.x.size() == l.y.size(),
                   where() << ": " << l.x.size() << " x values but " << l.y.size() << " y values");
    if (l.kind == Layer::Kind::scatter) {
      DWPLAN_REQUIRE(l.values.size() == l.x.size(), where()
                                                        << ": " << l.values.size() << " values for "
                                                        << l.x.size() << " points");
      DWPLAN_REQUIRE(l.size > 0 && finite(l.size),
                     where() << ": marker size " << l.size << " must be finite and > 0");
    }
    if (l.kind == Layer::Kind::scatter || l.kind == Layer::Kind::points) {
      for (std::size_t i = 0; i < l.x.size(); ++i)
        DWPLAN_REQUIRE(finite(l.x[i]) && finite(l.y[i]), where() << ": point " << i << " ("
                                                                 << l.x[i] << ", " << l.y[i]
                                                                 << ") is not finite");
    }
    for (const Rect& r : l.rects)
      DWPLAN_REQUIRE(finite(r.x0) && finite(r.x1) && finite(r.y0) && finite(r.y1),
                     where() << ": rectangle with a non-finite corner");
    for (const auto& poly : l.polygons) {
      DWPLAN_REQUIRE(poly.size() >= 3,
                     where() << ": polygon with " << poly.size() << " vertices (at least 3)");
      for (const Eigen::Vector2d& v : poly)
        DWPLAN_REQUIRE(v.allFinite(), where() << ": polygon with a non-finite vertex");
    }
  }
  const auto check_range = [&](const std::optional<std::pair<double, double>>& r,
                               const char* name) {
    if (r)
      DWPLAN_REQUIRE(finite(r->first) && finite(r->second) && r->first < r->second,
                     "figure panel " << index << ": " << name << " [" << r->first << ", "
                                     << r->second << "] must be finite with lo < hi");
  };
  check_range(p.x_range, "x_range");
  check_range(p.y_range, "y_range");
  if (p.log_y && p.y_range)
    DWPLAN_REQUIRE(p.y_range->first > 0, "figure panel " << index << ": log y_range starts at "
                                                         << p.y_range->first << " (must be > 0)");
  if (!p.color_scale.automatic)
    DWPLAN_REQUIRE(
        finite(p.color_scale.lo) && finite(p.color_scale.hi) && p.color_scale.lo < p.color_scale.hi,
        "figure panel " << index << ": colour scale [" << p.color_scale.lo << ", "
                        << p.color_scale.hi << "] must be finite with lo < hi");
}

}  // namespace

void validate_figure(const Figure& f) {
  DWPLAN_REQUIRE(!f.panels.empty(), "figure '" << f.title << "' has no panel");
  DWPLAN_REQUIRE(f.width >= 64 && f.width <= 10000 && f.height >= 64 && f.height <= 10000,
                 "figure size " << f.width << " x " << f.height << " outside 64 … 10000");
  DWPLAN_REQUIRE(f.columns >= 1, "figure columns = " << f.columns << " (must be ≥ 1)");
  for (std::size_t i = 0; i < f.panels.size(); ++i) validate_panel(f.panels[i], i);
}

}  // namespace dwplan::plot::detail
