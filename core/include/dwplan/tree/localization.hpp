#pragma once
// Localization of scaling functions against state labels (rooms, groups): paper Fig. 2, where at
// the first level with |X_j| ≤ 2 × (number of rooms) the scaling functions represent rooms, and at
// the first level with |X_j| ≤ 2 × (number of groups) groups.
#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <cstdint>
#include <vector>

#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/tree/diffusion_wavelet_tree.hpp"

namespace dwplan {

struct LocalizationReport {
  int level = -1;
  std::int64_t functions = 0;  ///< |X_j|
  std::int64_t labels = 0;     ///< number of distinct labels
  /// Share of Φ_j's squared Frobenius norm inside span{u_r}, u_r = π·1[label = r] / ‖π·1[label =
  /// r]‖ (stationary-weighted, normalized indicators): Σ_r ‖u_rᵀΦ_j‖² / ‖Φ_j‖_F².
  double in_span = 0;
  /// Per function φ: max_r Σ_{n: label n = r} φ(n)² / ‖φ‖²; median (and minimum) over functions.
  double median_concentration = 0;
  double min_concentration = 0;
};

/// Labels: one per state, 0 … L−1. `stationary`: π (|X|), entries ≥ 0, not all 0. InputError on
/// mismatched sizes or negative labels.
LocalizationReport localization(const SparseMatrixD& Phi, const std::vector<int>& labels,
                                const Eigen::VectorXd& stationary);

/// Stationary distribution π of a row-stochastic P (πP = π, Σπ = 1), by a sparse LU solve of
/// (I − Pᵀ)π = 0 with π_0 = 1 replacing one equation, then normalized. Requires an irreducible
/// chain (InputError if the solve fails or yields negative mass beyond 1e-10).
Eigen::VectorXd stationary_distribution(const TransitionMatrix& P);

/// The first level j with dim(j) ≤ max_dim, or −1 if none.
int first_level_at_most(const DiffusionWaveletTree& tree, std::int64_t max_dim);

}  // namespace dwplan
