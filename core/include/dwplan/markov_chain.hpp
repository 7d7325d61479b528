#pragma once
// Phase (i): the sampled Markov chain P of the passive dynamics (paper Section III-A,
// eq. approx_Gaussian):
//   P_nm ∝ N(x_m; μ_n, Σ_n) / Ψ(x_m)
// over the states within Mahalanobis radius r of μ_n whose segment x_n → x_m is collision-free,
// rows normalized. Ψ is the kernel density estimate of the samples (importance weights).
#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <string>

#include "dwplan/dynamics.hpp"
#include "dwplan/kernels/kernel_density.hpp"
#include "dwplan/state_set.hpp"
#include "dwplan/world.hpp"

namespace dwplan {

/// Row-stochastic transition matrix; P(n, m) = probability of moving from state n to state m.
using TransitionMatrix = Eigen::SparseMatrix<double, Eigen::RowMajor>;

struct ChainOptions {
  double h = 0.01;                   ///< time step (> 0)
  double mahalanobis_radius = 3.0;   ///< truncation radius r of the Gaussian, in std (> 0)
  bool importance_weights = true;    ///< divide by the density Ψ(x_m) (eq. approx_Gaussian)
  bool allow_self_loops = false;     ///< isolated states get P_nn = 1 instead of an error
  kernels::KdeOptions kde;           ///< density estimate options
  int threads = 0;                   ///< 0 = all cores
  /// Throws InputError naming the field, its value and the bound.
  void validate() const;
};

/// Median, 95th percentile and max of a per-state error.
struct ErrorStats {
  double median = 0, p95 = 0, max = 0;
  std::int64_t count = 0;
};

/// Local-consistency diagnostics: per state n, with ȳ_n = Σ_m P_nm x_m and
/// C_n = Σ_m P_nm (x_m − ȳ_n)(x_m − ȳ_n)ᵀ,
///   mean error       = ‖ȳ_n − μ_n‖_{Σ_n⁻¹}   (Mahalanobis, in std of one step)
///   covariance error = ‖C_n − Σ_n‖_F / ‖Σ_n‖_F
///   diffusion ratio  = trace C_n / trace Σ_n  (< 1: the chain diffuses slower than the SDE)
/// for all states and for interior ones (clearance ≥ r · sqrt(λ_max(Σ_n))).
struct ConsistencyReport {
  ErrorStats mean_error_all, cov_error_all, diffusion_ratio_all;
  ErrorStats mean_error_interior, cov_error_interior, diffusion_ratio_interior;
};

struct ChainSummary {
  std::int64_t states = 0, dim = 0, nnz = 0;
  std::int64_t nnz_row_min = 0, nnz_row_median = 0, nnz_row_max = 0;
  std::int64_t removed_by_obstacles = 0;  ///< candidate transitions dropped by segment tests
  double kde_bandwidth = 0;
  double kde_seconds = 0, moments_seconds = 0, assembly_seconds = 0, consistency_seconds = 0;
  int threads = 0;
  ConsistencyReport consistency;
};

struct MarkovChain {
  StateSet states;
  Eigen::VectorXd density;   ///< Ψ(x_m), the kernel density estimate at each state
  TransitionMatrix P;
  ChainSummary summary;
};

/// Builds the chain. `world` may be null (no obstacles, no segment tests). Throws InputError for
/// bad options or states, and for states left with no admissible neighbour but themselves (the
/// message gives their count and the first 10 indices) unless options.allow_self_loops.
MarkovChain build_markov_chain(const StateSet& states, const Dynamics& dynamics,
                               const World* world, const ChainOptions& options);

/// Recomputes the local-consistency diagnostics of a chain (used by the builder and tests).
ConsistencyReport consistency_report(const MarkovChain& chain, const Dynamics& dynamics,
                                     const World* world, const ChainOptions& options);

}  // namespace dwplan
