#pragma once
// The parallel kernel that assembles the sampled Markov chain (paper eq. approx_Gaussian):
//   P_nm ∝ N(x_m; μ_n, Σ_n) / Ψ(x_m)
// over the candidates m within Mahalanobis radius r of μ_n, minus those whose segment x_n → x_m
// is not collision-free, each row normalized to sum 1.
//
// Per row n: Σ_n = L Lᵀ (Cholesky); the k-d tree returns every state within the Euclidean
// radius r·sqrt(λ_max(Σ_n)) of μ_n (the smallest ball holding the Mahalanobis ellipsoid); a
// candidate is kept when q = ‖L⁻¹(x_m − μ_n)‖² ≤ r² (the whitened metric, so anisotropic Σ_n is
// exact), then tested with FreeSpace::segment_free (m = n, the self transition, is a candidate like
// any other but needs no segment test; pairs with ‖x_n − x_m‖ < clearance(x_n) + clearance(x_m)
// are free without a test, since the two clearance balls cover the segment). Weights are exp(−(q −
// q_min)/2)/Ψ(x_m): the Gaussian's normalization and the shift by the row's smallest q cancel in
// the row normalization and keep the weights from underflowing for any r.
//
// Determinism and memory: rows are cut into fixed chunks; a oneTBB ordered pipeline computes
// chunks in parallel (each row in ascending column order) into a few reusable token buffers
// and appends them to P's arrays strictly in chunk order. So the arrays of P are bit-identical
// for any thread count, no per-row containers exist, and the peak is P plus 2·threads chunk
// buffers. P's arrays are sized from the candidate counts of a sample of rows (+5 %) and grow
// if that falls short; the untouched tail of the allocation is never resident.
#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <cstdint>

#include "dwplan/kernels/free_space.hpp"
#include "dwplan/kernels/neighbour_index.hpp"
#include "dwplan/kernels/state_matrix.hpp"

namespace dwplan::kernels {

/// Per-state covariances: row n holds Σ_n (d × d) flattened row-major, so N × d² in all.
using CovarianceSet = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct AssemblyOptions {
  double mahalanobis_radius = 3.0;     ///< truncation radius r (> 0), in standard deviations
  bool allow_self_loops = false;       ///< isolated states get P_nn = 1 instead of an error
  int threads = 0;                     ///< 0 = all cores
  std::int64_t rows_per_chunk = 1024;  ///< work unit (≥ 1); results do not depend on it
};

struct AssemblyResult {
  Eigen::SparseMatrix<double, Eigen::RowMajor> P;  ///< N × N, compressed, columns ascending
  std::int64_t candidates = 0;                     ///< pairs within the Mahalanobis radius
  std::int64_t removed_by_obstacles = 0;           ///< of those, dropped by FreeSpace::segment_free
  std::int64_t self_loops_added = 0;  ///< isolated states given P_nn = 1 (allow_self_loops)
};

/// Assembles P. `index` is built over the states x_n; `means` (N × d) and `covariances`
/// (N × d², see CovarianceSet) are μ_n and Σ_n; `density` is Ψ(x_m) (N positive values) or null
/// for no importance weights; `world` may be null (no segment tests).
/// Throws InputError when sizes disagree, r ≤ 0 or non-finite, some Σ_n is not positive
/// definite (the message names the first such state), a density value is not positive and
/// finite, or states are left with no admissible neighbour but themselves — the message gives
/// their count and the first 10 indices — unless allow_self_loops.
AssemblyResult assemble_transitions(const NeighbourIndex& index, const StateSet& means,
                                    const CovarianceSet& covariances,
                                    const Eigen::VectorXd* density, const FreeSpace* world,
                                    const AssemblyOptions& options);

/// Largest eigenvalue of the symmetric d × d matrix s (row-major), d ≤ 12; closed form for
/// d ≤ 2. Shared by the assembly and the consistency diagnostics.
double max_eigenvalue_symmetric(const double* s, int d);

}  // namespace dwplan::kernels
