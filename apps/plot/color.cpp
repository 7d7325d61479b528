// The palette (Okabe–Ito), the viridis table and its interpolation, and WCAG 2 luminance
// (color.hpp).
#include "plot/color.hpp"

#include <algorithm>
#include <cmath>

namespace dwplan::plot {

Color palette(int i) {
  static const Color colors[] = {
      {0.000, 0.447, 0.698}, {0.835, 0.369, 0.000}, {0.000, 0.620, 0.451}, {0.800, 0.475, 0.655},
      {0.902, 0.624, 0.000}, {0.337, 0.706, 0.914}, {0.941, 0.894, 0.259}, {0.0, 0.0, 0.0}};
  const int n = static_cast<int>(sizeof colors / sizeof colors[0]);
  return colors[((i % n) + n) % n];
}

const std::vector<std::pair<double, Color>>& viridis_stops() {
  // Entries 0, 16, …, 240 and 255 of the 256-entry viridis table.
  static const std::vector<std::pair<double, Color>> stops = [] {
    const int index[] = {0,   16,  32,  48,  64,  80,  96,  112, 128,
                         144, 160, 176, 192, 208, 224, 240, 255};
    const double rgb[][3] = {{0.267004, 0.004874, 0.329415}, {0.282327, 0.094955, 0.417331},
                             {0.278826, 0.175490, 0.483397}, {0.258965, 0.251537, 0.524736},
                             {0.229739, 0.322361, 0.545706}, {0.199430, 0.387607, 0.554642},
                             {0.172719, 0.448791, 0.557885}, {0.149039, 0.508051, 0.557250},
                             {0.127568, 0.566949, 0.550556}, {0.120638, 0.625828, 0.533488},
                             {0.157851, 0.683765, 0.501686}, {0.246070, 0.738910, 0.452024},
                             {0.369214, 0.788888, 0.382914}, {0.515992, 0.831158, 0.294279},
                             {0.678489, 0.863742, 0.189503}, {0.845561, 0.887322, 0.099702},
                             {0.993248, 0.906157, 0.143936}};
    std::vector<std::pair<double, Color>> s;
    for (int k = 0; k < 17; ++k)
      s.push_back({index[k] / 255.0, Color{rgb[k][0], rgb[k][1], rgb[k][2], 1}});
    return s;
  }();
  return stops;
}

Color viridis(double t) {
  if (std::isnan(t)) return {0.6, 0.6, 0.6, 1};
  t = std::clamp(t, 0.0, 1.0);
  const auto& s = viridis_stops();
  std::size_t k = 1;
  while (k + 1 < s.size() && s[k].first < t) ++k;
  const double u = (t - s[k - 1].first) / (s[k].first - s[k - 1].first);
  const Color& a = s[k - 1].second;
  const Color& b = s[k].second;
  return {a.r + u * (b.r - a.r), a.g + u * (b.g - a.g), a.b + u * (b.b - a.b), 1};
}

double relative_luminance(const Color& c) {
  const auto linear = [](double v) {
    return v <= 0.04045 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4);
  };
  return 0.2126 * linear(c.r) + 0.7152 * linear(c.g) + 0.0722 * linear(c.b);
}

}  // namespace dwplan::plot
