#pragma once
// Phase (iv)/(v): the passive transition p(·|x_cur) from a continuous state to the samples
// (paper Section IV-C, "the passive transition probability, p(y|x_cur), ∀y ∈ X, is computed using
// the Gaussian approximation as in (approx_Gaussian)"):
//   p(x_m | x_cur) ∝ N(x_m; μ, Σ) / Ψ(x_m),   μ, Σ = one_step_moments(dynamics, x_cur, h),
// over the samples x_m within Mahalanobis radius r of μ whose segment x_cur → x_m is
// collision-free, normalized to sum 1 — exactly the rule that built row n of the chain
// (kernels/transition_assembly.hpp: whitened metric q = ‖L⁻¹(x_m − μ)‖², q ≤ r², weights
// exp(−(q − q_min)/2)/Ψ(x_m) summed in ascending column order), but from any x_cur, not only a
// sample. So for x_cur = x_n it reproduces row n of P (to rounding; the tests ask for 1e-12).
#include <Eigen/Core>
#include <Eigen/SparseCore>

#include "dwplan/chain/dynamics.hpp"
#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/kernels/neighbour_index.hpp"
#include "dwplan/world/world.hpp"

namespace dwplan {

/// p(·|x_cur) over the chain's |X| samples (a sparse vector of size |X|, indices ascending,
/// entries > 0 summing to 1 within 1e-12).
///  - `index` must be built over chain.states (same points, any leaf size);
///  - `options` must be the ChainOptions the chain was built with (h, mahalanobis_radius,
///    importance_weights; with weights on, chain.density is Ψ);
///  - `world` may be null (no segment tests); the segment tested is x_cur → x_m, so a sample
///    behind a wall gets no mass.
/// Throws InputError when x_cur has the wrong size or non-finite entries, options are invalid,
/// the index or density do not match the chain, Σ(h) at x_cur is not positive definite, or x_cur
/// has no admissible sample at all (the message gives x_cur and the radius) — e.g. x_cur inside
/// an obstacle. Thread-safe (const inputs only).
Eigen::SparseVector<double> passive_transition_from(const MarkovChain& chain,
                                                    const kernels::NeighbourIndex& index,
                                                    const Dynamics& dynamics, const World* world,
                                                    const ChainOptions& options,
                                                    const Eigen::VectorXd& x_cur);

/// The same, holding its own k-d tree over the chain's states and references to the chain,
/// dynamics and world (all must outlive the model). Construction validates the options and
/// sizes once; operator() is const and thread-safe.
class PassiveTransitionModel {
 public:
  /// Throws InputError for invalid options, a dynamics/world whose dimension differs from the
  /// states', or (with importance weights) a density of the wrong size.
  PassiveTransitionModel(const MarkovChain& chain, const Dynamics& dynamics, const World* world,
                         const ChainOptions& options);

  /// p(·|x_cur), see passive_transition_from.
  Eigen::SparseVector<double> operator()(const Eigen::VectorXd& x_cur) const;

  const MarkovChain& chain() const { return chain_; }
  const Dynamics& dynamics() const { return dynamics_; }
  const World* world() const { return world_; }
  const ChainOptions& options() const { return options_; }
  const kernels::NeighbourIndex& index() const { return index_; }

 private:
  const MarkovChain& chain_;
  const Dynamics& dynamics_;
  const World* world_;
  ChainOptions options_;
  kernels::NeighbourIndex index_;
};

}  // namespace dwplan
