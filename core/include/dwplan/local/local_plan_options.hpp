#pragma once
// The options of the local planner (paper Section IV-C, Algorithm 3): how Ψ_LP is chosen
// (Alg. 3 line 12), which method computes the detailed plan, k_LP (eq. opt_tran2), the
// stationary refinement's share and the eigen-solver's limits. Validated in one place
// (LocalPlanOptions::validate), each error naming the field, its value and the bound.
#include <cstdint>
#include <string>

#include "dwplan/planning/desirability_policy.hpp"

namespace dwplan {

/// How Ψ_LP is chosen from the scored wavelets (Alg. 3 line 12).
enum class WaveletSelection {
  top_k,     ///< the top_k highest scores (ties: lower level, then lower column first)
  threshold  ///< every wavelet with s ≥ score_threshold · max s (and s > 0)
};
const char* to_string(WaveletSelection selection);  ///< "top_k" or "threshold"
/// Parses "top_k" / "threshold"; InputError listing both otherwise.
WaveletSelection parse_wavelet_selection(const std::string& name);

/// How the detailed local plan is computed once the occupancy d^{π*} is known.
enum class LocalMethod {
  /// The paper's Algorithm 3, lines 11–14: wavelets scored by d, the augmented eigenproblem on
  /// [Φ_l, Ψ_LP]. See the known limitation in dwplan/local/augmented_wavelets.hpp.
  augmented_wavelets,
  /// Beyond the paper: the states carrying region_mass of the occupancy (at most
  /// max_region_share · |X| of them) are re-solved at full resolution from the linear Bellman
  /// equation with the global ẑ_l (or the stationary refinement's ẑ, λ̂) as boundary values
  /// everywhere else
  /// (complete_desirability_on in dwplan/planning/desirability_policy.hpp; one sparse LU of the
  /// region's
  /// size, an M-matrix, so ẑ stays positive). Same occupancy, no wavelets.
  bellman_region,
};
const char* to_string(LocalMethod method);  ///< "augmented_wavelets" or "bellman_region"
/// Parses the names above; InputError listing them otherwise.
LocalMethod parse_local_method(const std::string& name);

struct LocalPlanOptions {
  LocalMethod method = LocalMethod::augmented_wavelets;
  /// bellman_region: share of the occupancy mass Σ max(d, 0) the region covers, in (0, 1].
  double region_mass = 0.9;
  /// bellman_region: the region holds at most this share of the states, in (0, 1].
  double max_region_share = 0.1;
  /// Stationary refinement (dwplan/local/stationary_refinement.hpp), in [0, 1): 0 = off (the
  /// paper's Algorithm 3 as specified). Otherwise the LocalPlanner first re-solves the global plan
  /// with the ⌊stationary_share · |X|⌋ states of largest stationary mass of P̄* (μ = Φ_l μ̄, μ̄ P̄* =
  /// μ̄, entries ≤ 0 never taken) at full resolution (solve_region_galerkin) and uses the refined ẑ,
  /// λ̂ for everything after: P*, the occupancy, and bellman_region's boundary values and λ̂
  /// (augmented_wavelets still warm-starts from w_l). The added states count towards the local
  /// plan's budget: keep stationary_share + max_region_share ≤ 0.1 for "≤ 10 % of |X|".
  /// If the refinement does not converge, the given plan is kept (LocalPlanner::refinement()
  /// has the status and message).
  double stationary_share = 0;
  /// k_LP, the occupancy horizon in fine steps: a positive multiple of 2^l (l = the plan's
  /// level). 0 = the default 4 · 2^l (4 compressed steps; at the paper's l = 8, h = 0.01 that is
  /// 1024 steps = 10.24 s, about the time the controlled robot needs to leave its room).
  int k_lp = 0;
  WaveletSelection selection = WaveletSelection::top_k;
  /// K for top_k (≥ 1; capped at |X| − |X_l|, the number of wavelets). 0 = the default
  /// ⌈5 % · (|X| − |X_l|)⌉ (120 wavelets of 2,400 on the fractal at l = 8).
  std::int64_t top_k = 0;
  /// For threshold: keep s ≥ score_threshold · max s; in (0, 1].
  double score_threshold = 0.05;
  /// For threshold: at most this many wavelets (≥ 1); 0 = no cap.
  std::int64_t max_wavelets = 0;
  double tolerance = 1e-8;  ///< residual ‖M w − λ̂ w‖/‖w‖ of the augmented eigenproblem, > 0
  int max_iterations = 100000;  ///< power steps, ≥ 1
  /// Augmented problems with |X_l| + |Ψ_LP| ≤ this are solved densely (Eigen::EigenSolver,
  /// like the planner); larger ones by power iteration from [w_l; 0]. In [0, 3000].
  std::int64_t dense_max_size = 400;
  /// Also run the power iteration from the cold start 1 (reported, not used), and, when the
  /// problem is solved densely, also run the warm and cold power iterations for the report.
  bool cold_start_reference = false;
  double z_floor = 1e-12;  ///< floor of ẑ relative to max ẑ, in (0, 1)
  /// Entries of ẑ below z_floor (dwplan/planning/desirability_policy.hpp): by default re-solved
  /// from the Bellman equation with the others fixed, as the global planner does.
  NonpositivePolicy nonpositive_policy = NonpositivePolicy::bellman_completion;
  int threads = 0;  ///< 0 = all cores; results do not depend on it
  /// Throws InputError naming the field, its value and the bound.
  void validate() const;
  /// k_LP for level l (the default 4 · 2^l when k_lp = 0); InputError unless a positive multiple
  /// of 2^l (the message names k_lp and 2^l).
  int resolved_k_lp(int level) const;
  /// K for `wavelets` candidates (the default when top_k = 0), in [1, wavelets].
  std::int64_t resolved_top_k(std::int64_t wavelets) const;
};

}  // namespace dwplan
