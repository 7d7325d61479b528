#pragma once
// Gaussian kernel density estimate of a state set (paper footnote, eq. KDE):
//   Ψ(x_m) = 1 / (N h_K^d) Σ_m' K((x_m − x_m') / h_K),  K(d) = (2π)^{-d/2} exp(−|d|²/2)
// truncated at |x_m − x_m'| ≤ truncation · h_K with a k-d tree.
#include <Eigen/Core>

#include "dwplan/state_set.hpp"

namespace dwplan::kernels {

struct KdeOptions {
  /// Bandwidth h_K; 0 selects the default rule: the median over states of the distance to the
  /// `bandwidth_neighbours`-th nearest other state (a local rule, so worlds of every size with
  /// the same sampling density get the same bandwidth).
  double bandwidth = 0.0;
  int bandwidth_neighbours = 8;
  /// Truncation radius in bandwidths. The default 6 drops kernel values below exp(−18) ≈ 1.5e-8
  /// of the peak, well within the 1e-6 relative accuracy the tests demand.
  double truncation = 6.0;
  int threads = 0;
};

struct KdeResult {
  Eigen::VectorXd density;
  double bandwidth = 0;
};

/// Truncated KDE at every state (parallel, bit-identical for any thread count).
KdeResult kernel_density(const StateSet& states, const KdeOptions& options);

/// The bandwidth the default rule picks for these states.
double default_bandwidth(const StateSet& states, const KdeOptions& options);

/// Exact O(N²) KDE, the reference for tests.
Eigen::VectorXd kernel_density_exact(const StateSet& states, double bandwidth);

}  // namespace dwplan::kernels
