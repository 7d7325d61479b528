#pragma once
// Phase (i): the sampled Markov chain P of the passive dynamics (paper Section III-A,
// eq. approx_Gaussian):
//   P_nm ∝ N(x_m; μ_n, Σ_n) / Ψ(x_m)
// over the states within Mahalanobis radius r of μ_n whose segment x_n → x_m is collision-free,
// rows normalized. Ψ is the kernel density estimate of the samples (importance weights).
// The assembly kernel is kernels/transition_assembly.hpp; μ_n, Σ_n are one_step_moments.
#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "dwplan/chain/dynamics.hpp"
#include "dwplan/kernels/kernel_density.hpp"
#include "dwplan/world/state_set.hpp"
#include "dwplan/world/world.hpp"

namespace dwplan {

/// Row-stochastic transition matrix; P(n, m) = probability of moving from state n to state m.
/// Compressed, column indices ascending in every row, each row sums to 1 within 1e-12.
using TransitionMatrix = Eigen::SparseMatrix<double, Eigen::RowMajor>;

/// Throws InputError unless P is square, non-empty, finite, ≥ 0 and every row sums to 1 within
/// 1e-8 (the message names the first offending entry or row). The trees' input check.
void validate_transition_matrix(const TransitionMatrix& P);

struct ChainOptions {
  double h = 0.01;                  ///< time step (> 0)
  double mahalanobis_radius = 3.0;  ///< truncation radius r of the Gaussian, in std (> 0)
  bool importance_weights = true;   ///< divide by the density Ψ(x_m) (eq. approx_Gaussian)
  bool allow_self_loops = false;    ///< isolated states get P_nn = 1 instead of an error
  kernels::KdeOptions kde;          ///< density estimate options (its `threads` is ignored)
  int threads = 0;                  ///< 0 = all cores; applies to every stage
  /// Throws InputError naming the field, its value and the bound: h and mahalanobis_radius
  /// must be finite and > 0, threads ≥ 0, and kde as KdeOptions::validate.
  void validate() const;
};

/// Median, 95th percentile and max of a per-state error (nearest-rank percentiles; all 0 when
/// count = 0).
struct ErrorStats {
  double median = 0, p95 = 0, max = 0;
  std::int64_t count = 0;
};

/// Local-consistency diagnostics: per state n, with ȳ_n = Σ_m P_nm x_m and
/// C_n = Σ_m P_nm (x_m − ȳ_n)(x_m − ȳ_n)ᵀ,
///   mean error       = ‖ȳ_n − μ_n‖_{Σ_n⁻¹}   (Mahalanobis, in std of one step)
///   covariance error = ‖C_n − Σ_n‖_F / ‖Σ_n‖_F
///   diffusion ratio  = trace C_n / trace Σ_n  (< 1: the chain diffuses slower than the SDE)
/// for all states and for interior ones: with a world, clearance(x_n) ≥ r · sqrt(λ_max(Σ_n)) +
/// ‖μ_n − x_n‖, i.e. the whole truncation ball around μ_n is free; without a world, the
/// truncation ellipsoid's bounding box μ_n ± r · sqrt(diag Σ_n) lies inside the bounding box of
/// the states (so anisotropic Σ_n on a grid is judged by its real extent).
struct ConsistencyReport {
  ErrorStats mean_error_all, cov_error_all, diffusion_ratio_all;
  ErrorStats mean_error_interior, cov_error_interior, diffusion_ratio_interior;
};

/// The per-state figures behind a ConsistencyReport.
struct LocalConsistency {
  Eigen::VectorXd mean_error, cov_error, diffusion_ratio;
  std::vector<std::uint8_t> interior;  ///< 1 for interior states
};

struct ChainSummary {
  std::int64_t states = 0, dim = 0, nnz = 0;
  std::int64_t nnz_row_min = 0, nnz_row_median = 0, nnz_row_max = 0;
  std::int64_t candidate_transitions = 0;  ///< pairs within the Mahalanobis radius
  std::int64_t removed_by_obstacles = 0;   ///< candidate transitions dropped by segment tests
  std::int64_t self_loops_added = 0;       ///< isolated states given P_nn = 1
  double kde_bandwidth = 0;                ///< 0 when importance weights are off
  double kde_seconds = 0, moments_seconds = 0, assembly_seconds = 0, consistency_seconds = 0;
  int threads = 0;  ///< threads actually used
  ConsistencyReport consistency;
};

struct MarkovChain {
  StateSet states;
  Eigen::VectorXd density;  ///< Ψ(x_m), the kernel density estimate (empty without weights)
  TransitionMatrix P;
  ChainSummary summary;

  MarkovChain() = default;
  MarkovChain(const MarkovChain&) = default;
  MarkovChain& operator=(const MarkovChain&) = default;
  /// Moves really move: Eigen 3.4's SparseMatrix has no move operations (an std::move'd P
  /// would be deep-copied, briefly doubling the memory of a million-state chain), so P is
  /// swapped.
  MarkovChain(MarkovChain&& other) noexcept
      : states(std::move(other.states)), density(std::move(other.density)), summary(other.summary) {
    P.swap(other.P);
  }
  MarkovChain& operator=(MarkovChain&& other) noexcept {
    states = std::move(other.states);
    density = std::move(other.density);
    P.swap(other.P);
    summary = other.summary;
    return *this;
  }
};

/// Builds the chain: validates (options, validate_states, dynamics.state_dim() == d, world
/// dimension == d), computes one_step_moments per state in parallel, the KDE (unless
/// importance_weights is false), assembles P (kernels::assemble_transitions), and fills the
/// summary including the consistency report. `world` may be null (no obstacles, no segment
/// tests). Bit-identical for any thread count. Throws InputError for bad options or states,
/// and for states left with no admissible neighbour but themselves (the message gives their
/// count and the first 10 indices) unless options.allow_self_loops.
MarkovChain build_markov_chain(const StateSet& states, const Dynamics& dynamics, const World* world,
                               const ChainOptions& options);

/// Per-state local-consistency figures of a chain (parallel, deterministic); μ_n, Σ_n are
/// recomputed with one_step_moments(dynamics, x_n, options.h).
LocalConsistency local_consistency(const MarkovChain& chain, const Dynamics& dynamics,
                                   const World* world, const ChainOptions& options);

/// Recomputes the local-consistency diagnostics of a chain (used by the builder and tests).
ConsistencyReport consistency_report(const MarkovChain& chain, const Dynamics& dynamics,
                                     const World* world, const ChainOptions& options);

/// Summary statistics of the values whose mask entry is nonzero (all when mask is null).
ErrorStats error_stats(const Eigen::VectorXd& values, const std::vector<std::uint8_t>* mask);

}  // namespace dwplan
