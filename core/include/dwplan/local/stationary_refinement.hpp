#pragma once
// Stationary refinement (beyond the paper, LocalPlanOptions::stationary_share; measured on the
// fractal, 2,500 states, l = 8): the level-l plan's error is mostly a compressed value scale
// (v̂_l ≈ 0.89 v + c: λ̂_l is 4.8e-4 too low, so the per-step cost −log λ̂ / h is 6 % too high
// and the urgency q − c̄ 25 % too low), caused by the goal, a 0-cost disk V_l cannot resolve.
// Refining ẑ at full resolution where the optimal chain settles — the states of largest
// stationary mass of P̄* (the goal room: 100 states, 4 % of |X|, 94 % of the mass) — in one
// augmented eigenproblem on [Φ_l, e_R] (solve_region_galerkin) gives λ to 1e-9 and cuts the RMS
// v error 0.40 → 0.18 everywhere (rooms on the way 0.34 → 0.12). The robot's region
// (LocalMethod::bellman_region) is then re-solved with these boundary values; without the
// refinement it inherits the scale error and the closed loop does not improve on the global plan
// (closed-loop cost vs full resolution, 100 runs of `dwplan fractal`: 1.25 without, 1.095 with it;
// std of a run's cost ≈ 30 %).
//
// Both pieces live here: where the optimal chain settles (compressed_stationary_law) and the
// Galerkin eigenproblem on [Φ_l, unit vectors] (solve_region_galerkin, a variant of Alg. 3
// line 13). The LocalPlanner runs them once, before any re-plan.
#include <Eigen/Core>

#include <vector>

#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/local/augmented_wavelets.hpp"
#include "dwplan/local/local_plan_options.hpp"
#include "dwplan/local/occupancy.hpp"
#include "dwplan/planning/task.hpp"
#include "dwplan/tree/diffusion_wavelet_tree.hpp"

namespace dwplan {

/// Beyond the paper (a variant of Alg. 3 line 13 with unit vectors instead of wavelets): the
/// Galerkin eigenproblem on B = [Φ_l^K, E_R], where E_R holds the unit vectors e_n of the states
/// n ∈ `region` and Φ_l^K is Φ_l with the rows of the region set to 0, orthonormalized
/// (eigenvectors of (Φ_l^K)ᵀ Φ_l^K with eigenvalues ≤ 1e-10 dropped: scaling functions that lie
/// inside the region). span B = V_l + span E_R, and the rows of e_n are the linear Bellman
/// equation λ̂ z_n = (Q P ẑ)_n itself, so the region is solved at full resolution, coupled to the
/// coarse plan elsewhere, with one λ̂. M = Bᵀ Q P B is solved densely (|B| columns ≤ 3000,
/// InputError otherwise); then ẑ = B w with options.nonpositive_policy. region: distinct states
/// in [0, |X|) (InputError otherwise); empty = the level-l problem. method = "region_galerkin",
/// dim = |B|, wavelets = 0. With the whole state set as region, ẑ is the exact Perron vector.
AugmentedSolution solve_region_galerkin(const DiffusionWaveletTree& tree, const TransitionMatrix& P,
                                        const Task& task, int level,
                                        const std::vector<Eigen::Index>& region,
                                        const LocalPlanOptions& options);

/// The stationary law of the compressed optimal chain mapped to the states, μ = Φ_l μ̄ with
/// μ̄ P̄* = μ̄ (power iteration on P̄*ᵀ from Φ_lᵀ 1/|X|, renormalized to Σ μ̄ = 1 each step, until the
/// L1 change is ≤ 1e-12 or 100,000 steps). A projection: μ can have small negative entries.
/// At l = 0 it is the stationary law of P* itself.
Eigen::VectorXd compressed_stationary_law(const DiffusionWaveletTree& tree,
                                          const CompressedOptimalChain& chain);

}  // namespace dwplan
