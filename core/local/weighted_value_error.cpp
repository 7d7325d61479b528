// The weighted |v − v̂| (and the weighted-median offset) the local planner's measurements report
// (dwplan/local/weighted_value_error.hpp; Section IV-C).
#include "dwplan/local/weighted_value_error.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#include "dwplan/error.hpp"

namespace dwplan {

WeightedValueError weighted_value_error(const Eigen::VectorXd& v, const Eigen::VectorXd& v_hat,
                                        const Eigen::VectorXd& weights) {
  DWPLAN_REQUIRE(v.size() == v_hat.size() && v.size() == weights.size() && v.size() > 0,
                 "weighted_value_error: sizes " << v.size() << ", " << v_hat.size() << ", "
                                                << weights.size() << " must match and be > 0");
  DWPLAN_REQUIRE(v.allFinite() && v_hat.allFinite(), "weighted_value_error: v or v̂ not finite");
  double total = 0;
  for (Eigen::Index n = 0; n < weights.size(); ++n) {
    DWPLAN_REQUIRE(std::isfinite(weights[n]) && weights[n] >= 0, "weighted_value_error: weight["
                                                                     << n << "] = " << weights[n]
                                                                     << " must be finite and >= 0");
    total += weights[n];
  }
  DWPLAN_REQUIRE(total > 0,
                 "weighted_value_error: the weights sum to " << total << ", must be > 0");
  const Eigen::VectorXd diff = v - v_hat;
  WeightedValueError out;
  // Weighted median of diff (the first value where the cumulative weight reaches half).
  std::vector<Eigen::Index> order;
  for (Eigen::Index n = 0; n < diff.size(); ++n)
    if (weights[n] > 0) order.push_back(n);
  std::sort(order.begin(), order.end(), [&](Eigen::Index a, Eigen::Index b) {
    return diff[a] < diff[b] || (diff[a] == diff[b] && a < b);
  });
  double cumulative = 0;
  for (const Eigen::Index n : order) {
    cumulative += weights[n];
    if (cumulative >= 0.5 * total) {
      out.offset = diff[n];
      break;
    }
  }
  double raw = 0, shifted = 0;
  for (Eigen::Index n = 0; n < diff.size(); ++n) {
    raw += weights[n] * std::abs(diff[n]);
    shifted += weights[n] * std::abs(diff[n] - out.offset);
  }
  out.mean_abs = raw / total;
  out.mean_abs_offset = shifted / total;
  return out;
}

}  // namespace dwplan
