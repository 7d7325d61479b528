#pragma once
// Internal geometry helpers shared by world.cpp and world_json.cpp (not part of the public API).
#include <string>

#include "dwplan/world/world.hpp"

namespace dwplan::detail {

/// Checks that `polygon` is a convex, simple polygon of non-zero area with finite vertices and
/// reorders a clockwise polygon to counter-clockwise. Returns "" when it is usable, otherwise a
/// sentence saying what is wrong (the caller prefixes where the polygon came from).
std::string normalize_convex_polygon(ConvexPolygon& polygon);

/// Checks a box of dimension `dim`: sizes agree, values are finite and lo ≤ hi. Returns "" when
/// usable, otherwise what is wrong.
std::string box_problem(const Box& box, int dim);

}  // namespace dwplan::detail
