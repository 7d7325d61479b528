#pragma once
// Gaussian kernel density estimate of a state set (paper footnote, eq. KDE):
//   Ψ(x_m) = 1 / (N h_K^d) Σ_m' K((x_m − x_m') / h_K),  K(d) = (2π)^{-d/2} exp(−|d|²/2)
// truncated at |x_m − x_m'| ≤ truncation · h_K with a k-d tree.
#include <Eigen/Core>

#include "dwplan/kernels/neighbour_index.hpp"
#include "dwplan/kernels/state_matrix.hpp"

namespace dwplan::kernels {

struct KdeOptions {
  /// Bandwidth h_K; 0 selects the default rule: the median over states of the distance to the
  /// `bandwidth_neighbours`-th nearest other state (a local rule, so worlds of every size with
  /// the same sampling density get the same bandwidth). For N > 20,000 the median is taken over
  /// 20,000 evenly strided states (rows 0, s, 2s, …), which keeps the rule O(N^0) in cost.
  double bandwidth = 0.0;
  int bandwidth_neighbours = 8;
  /// Truncation radius R in bandwidths. Each dropped term is below exp(−R²/2) of the kernel's
  /// peak; in locally uniform density the dropped fraction of Ψ is P(χ²_d > R²): for the default
  /// R = 6, 1.5e-8 (d = 2), 2.9e-7 (d = 4), 2.8e-6 (d = 6), so raise R in high dimension when
  /// 1e-6 accuracy matters (the tests check d = 2 and 3 against the exact sum).
  double truncation = 6.0;
  int threads = 0;  ///< 0 = all cores
  /// Throws InputError naming the field: bandwidth < 0 or non-finite, bandwidth_neighbours < 1,
  /// truncation ≤ 0 or non-finite, threads < 0.
  void validate() const;
};

struct KdeResult {
  Eigen::VectorXd density;
  double bandwidth = 0;
};

/// Truncated KDE at every state (parallel, bit-identical for any thread count: each state's sum
/// runs in the k-d tree's traversal order for that state, which no thread affects).
/// Throws InputError for invalid options or states (validate_states), a default bandwidth of 0
/// (more than bandwidth_neighbours duplicates of most states) or a density that overflows.
KdeResult kernel_density(const StateSet& states, const KdeOptions& options);

/// Same, reusing a k-d tree built over the states (index.points() are the states).
KdeResult kernel_density(const NeighbourIndex& index, const KdeOptions& options);

/// The bandwidth the default rule picks for these states (needs N ≥ 2; with N ≤
/// bandwidth_neighbours the (N−1)-th neighbour is used).
double default_bandwidth(const StateSet& states, const KdeOptions& options);
double default_bandwidth(const NeighbourIndex& index, const KdeOptions& options);

/// Exact O(N²) KDE, the reference for tests.
Eigen::VectorXd kernel_density_exact(const StateSet& states, double bandwidth);

}  // namespace dwplan::kernels
