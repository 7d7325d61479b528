#pragma once
// Internal to the Kronecker planners (core/quadrotor/kronecker_*planner.cpp): the checks of the
// option fields that KroneckerPlannerOptions and KroneckerGalerkinOptions share, in one place,
// with the messages naming the caller's type ("KroneckerPlannerOptions.tolerance = ...").
#include <cmath>
#include <cstdint>

#include "dwplan/error.hpp"

namespace dwplan::detail {

/// Largest |X_j| whose M_j is formed explicitly (dense, |X_j|² doubles).
inline constexpr std::int64_t kKroneckerExplicitMax = 20000;

/// The shared fields of a Kronecker sweep's options; `levels` = the trees' common number of
/// levels. Throws InputError naming `type`.field, its value and the bound.
template <class Options>
void validate_sweep_options(const Options& o, int levels, const char* type) {
  const int last = o.coarsest < 0 ? levels : o.coarsest;
  DWPLAN_REQUIRE(o.coarsest >= -1 && o.coarsest <= levels,
                 type << ".coarsest = " << o.coarsest << " must be -1 or in [0, " << levels
                      << "] (the trees' common levels)");
  DWPLAN_REQUIRE(o.level >= 0 && o.level <= last,
                 type << ".level = " << o.level << " must be in [0, coarsest = " << last << "]");
  DWPLAN_REQUIRE(o.dense_max_size >= 0 && o.dense_max_size <= 3000,
                 type << ".dense_max_size = " << o.dense_max_size << " must be in [0, 3000]");
  DWPLAN_REQUIRE(o.explicit_max_size >= 0 && o.explicit_max_size <= kKroneckerExplicitMax,
                 type << ".explicit_max_size = " << o.explicit_max_size << " must be in [0, "
                      << kKroneckerExplicitMax << "]");
  DWPLAN_REQUIRE(std::isfinite(o.tolerance) && o.tolerance > 0,
                 type << ".tolerance = " << o.tolerance << " must be > 0");
  DWPLAN_REQUIRE(o.max_iterations >= 1,
                 type << ".max_iterations = " << o.max_iterations << " must be >= 1");
  DWPLAN_REQUIRE(o.krylov_dimension >= 0,
                 type << ".krylov_dimension = " << o.krylov_dimension << " must be >= 0");
  DWPLAN_REQUIRE(o.z_floor > 0 && o.z_floor < 1,
                 type << ".z_floor = " << o.z_floor << " must be in (0, 1)");
  DWPLAN_REQUIRE(o.threads >= 0, type << ".threads = " << o.threads << " must be >= 0");
}

}  // namespace dwplan::detail
