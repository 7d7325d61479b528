#pragma once
// How far a local plan's values are from a reference where the robot goes: the mean |v − v̂|
// weighted by the occupancy (eq. opt_tran2) or a region indicator, with and without the constant
// offset v = −log z leaves free (paper Section IV-C; the measure of the known limitation in
// augmented_wavelets.hpp and of the stationary refinement).
#include <Eigen/Core>

namespace dwplan {

/// Mean |v − v̂| weighted by `weights` (≥ 0, positive sum; e.g. the occupancy max(d, 0), or an
/// indicator of a region): raw (as given; both v = −log z with max z = 1) and after removing
/// the weighted-median offset (v is defined up to a constant; the median minimizes the weighted
/// L1 error). Sizes must match, values finite (InputError otherwise).
struct WeightedValueError {
  double mean_abs = 0;         ///< Σ w |v − v̂| / Σ w
  double mean_abs_offset = 0;  ///< Σ w |v − v̂ − c| / Σ w, c = weighted median of v − v̂
  double offset = 0;           ///< c
};
WeightedValueError weighted_value_error(const Eigen::VectorXd& v, const Eigen::VectorXd& v_hat,
                                        const Eigen::VectorXd& weights);

}  // namespace dwplan
