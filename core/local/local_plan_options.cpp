// LocalPlanOptions: validation and the resolved defaults (k_LP = 4 · 2^l, K = ⌈5 %⌉ of the
// wavelets), and the names of WaveletSelection and LocalMethod (Algorithm 3, Section IV-C).
#include "dwplan/local/local_plan_options.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "dwplan/error.hpp"
#include "local_internal.hpp"

namespace dwplan {

using detail::kMaxLevel;

const char* to_string(WaveletSelection selection) {
  return selection == WaveletSelection::top_k ? "top_k" : "threshold";
}

WaveletSelection parse_wavelet_selection(const std::string& name) {
  if (name == "top_k") return WaveletSelection::top_k;
  if (name == "threshold") return WaveletSelection::threshold;
  std::ostringstream message;
  message << "wavelet selection '" << name << "' is not one of: top_k, threshold";
  throw InputError(message.str());
}

void LocalPlanOptions::validate() const {
  DWPLAN_REQUIRE(region_mass > 0 && region_mass <= 1,
                 "LocalPlanOptions.region_mass = " << region_mass << " must be in (0, 1]");
  DWPLAN_REQUIRE(
      max_region_share > 0 && max_region_share <= 1,
      "LocalPlanOptions.max_region_share = " << max_region_share << " must be in (0, 1]");
  DWPLAN_REQUIRE(
      stationary_share >= 0 && stationary_share < 1,
      "LocalPlanOptions.stationary_share = " << stationary_share << " must be in [0, 1) (0 = off)");
  DWPLAN_REQUIRE(k_lp >= 0,
                 "LocalPlanOptions.k_lp = " << k_lp << " must be >= 0 (0 = the default 4 * 2^l)");
  DWPLAN_REQUIRE(selection == WaveletSelection::top_k || selection == WaveletSelection::threshold,
                 "LocalPlanOptions.selection = " << static_cast<int>(selection)
                                                 << " is not top_k or threshold");
  DWPLAN_REQUIRE(top_k >= 0,
                 "LocalPlanOptions.top_k = " << top_k << " must be >= 0 (0 = the default)");
  DWPLAN_REQUIRE(std::isfinite(score_threshold) && score_threshold > 0 && score_threshold <= 1,
                 "LocalPlanOptions.score_threshold = " << score_threshold << " must be in (0, 1]");
  DWPLAN_REQUIRE(max_wavelets >= 0,
                 "LocalPlanOptions.max_wavelets = " << max_wavelets << " must be >= 0");
  DWPLAN_REQUIRE(std::isfinite(tolerance) && tolerance > 0,
                 "LocalPlanOptions.tolerance = " << tolerance << " must be > 0");
  DWPLAN_REQUIRE(max_iterations >= 1,
                 "LocalPlanOptions.max_iterations = " << max_iterations << " must be >= 1");
  DWPLAN_REQUIRE(dense_max_size >= 0 && dense_max_size <= 3000,
                 "LocalPlanOptions.dense_max_size = " << dense_max_size << " must be in [0, 3000]");
  DWPLAN_REQUIRE(z_floor > 0 && z_floor < 1,
                 "LocalPlanOptions.z_floor = " << z_floor << " must be in (0, 1)");
  DWPLAN_REQUIRE(threads >= 0, "LocalPlanOptions.threads = " << threads << " must be >= 0");
}

int LocalPlanOptions::resolved_k_lp(int level) const {
  DWPLAN_REQUIRE(level >= 0 && level <= kMaxLevel,
                 "local planning level l = " << level << " must be in [0, " << kMaxLevel << "]");
  const int steps = 1 << level;
  if (k_lp == 0) return 4 * steps;
  DWPLAN_REQUIRE(k_lp > 0 && k_lp % steps == 0,
                 "LocalPlanOptions.k_lp = " << k_lp << " must be a positive multiple of 2^l = "
                                            << steps << " (l = " << level << ")");
  return k_lp;
}

std::int64_t LocalPlanOptions::resolved_top_k(std::int64_t wavelets) const {
  if (wavelets <= 0) return 0;
  std::int64_t k = top_k > 0
                       ? top_k
                       : static_cast<std::int64_t>(std::ceil(0.05 * static_cast<double>(wavelets)));
  return std::clamp<std::int64_t>(k, 1, wavelets);
}

const char* to_string(LocalMethod method) {
  return method == LocalMethod::augmented_wavelets ? "augmented_wavelets" : "bellman_region";
}

LocalMethod parse_local_method(const std::string& name) {
  if (name == "augmented_wavelets") return LocalMethod::augmented_wavelets;
  if (name == "bellman_region") return LocalMethod::bellman_region;
  DWPLAN_REQUIRE(false,
                 "local method '" << name << "' is not one of augmented_wavelets, bellman_region");
  return LocalMethod::augmented_wavelets;
}

}  // namespace dwplan
