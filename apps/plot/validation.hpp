#pragma once
// Internal to the renderer: the checks a Figure passes before anything is drawn or written.
#include "plot/figure.hpp"

namespace dwplan::plot::detail {

/// InputError naming the panel and layer: no panel, a size outside 64 … 10000 or columns < 1,
/// mismatched layer sizes, non-finite coordinates or marker sizes, polygons of < 3 vertices,
/// invalid axis ranges (lo < hi, finite; > 0 on a log axis) or a fixed colour scale with hi ≤ lo.
void validate_figure(const Figure& f);

}  // namespace dwplan::plot::detail
