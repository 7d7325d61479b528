#pragma once
// Colours of dwplan's figures: the Color type, the qualitative palette of series and labels, the
// viridis colour map of state values and the luminance used to check it.
#include <utility>
#include <vector>

namespace dwplan::plot {

/// An sRGB colour with alpha, each channel in [0, 1].
struct Color {
  double r = 0, g = 0, b = 0, a = 1;
};

/// The i-th colour (i ≥ 0, cycling) of a qualitative palette for series and labels
/// (Okabe–Ito, distinguishable with the common colour-vision deficiencies).
Color palette(int i);

/// The viridis colour map (van der Walt & Smith, CC0; matplotlib's default): 17 entries of its
/// 256-entry table (indices 0, 16, …, 240, 255) interpolated linearly in sRGB. t is clamped to
/// [0, 1]; NaN gives mid grey. viridis(0) = (0.267, 0.005, 0.329) (dark purple), viridis(1) =
/// (0.993, 0.906, 0.144) (yellow); relative luminance strictly increases with t.
Color viridis(double t);

/// The colour map's table: (position in [0, 1], colour) pairs, ascending, first 0 and last 1.
const std::vector<std::pair<double, Color>>& viridis_stops();

/// WCAG 2 relative luminance Y of an sRGB colour (alpha ignored): 0 for black, 1 for white.
double relative_luminance(const Color& c);

}  // namespace dwplan::plot
