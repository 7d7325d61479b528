#pragma once
// The quadrotor's reduced model (paper Section VI-B): linearized at hover with ψ = ψ_d = 0, each
// horizontal axis is a double integrator driven by a desired angle,
//   x axis: dx = v_x dt,  dv_x = +g (θ_d dt + σ_x dw_x)
//   y axis: dy = v_y dt,  dv_y = −g (φ_d dt + σ_y dw_y)
// (and, for the 3-D model beyond the paper, z: dz = v_z dt, dv_z = +g (u_z dt + σ_z dw_z) with
// u_z = T_d / (m g) the normalized altitude command). The axes decouple, so each gets its own
// chain P̄, P̃ (and P̂) on a regular grid of 200 states and its own wavelet tree, and the 4-D
// (6-D) chain is the Kronecker product (kronecker.hpp, kronecker_planner.hpp).
//
// Default grid (documented choice; the paper gives only "200 grid points"): 20 positions ×
// 10 velocities on r ∈ [−2, 2] m, v ∈ [−1, 1] m/s (spacing 0.211 m, 0.222 m/s), σ = 0.06,
// h = 0.6 s. Then the one-step std is (gσ√(h³/3), gσ√h) = (0.158 m, 0.456 m/s), about 0.75 and
// 2 grid spacings, so a row of P has up to 20 neighbours (median 17) within the default
// Mahalanobis radius 3. The covariance comes from the linearized moments (G Gᵀ is singular;
// dynamics.hpp). States whose one-step mean leaves the grid by more than the truncation radius
// (fast states at the position boundary moving outward) have no neighbour and are made absorbing
// (P_nn = 1, ChainOptions::allow_self_loops): "leaving the arena". Their desirability is 0
// unless the task makes them attractive; ReducedAxis::absorbing lists them (with the defaults
// two per axis: (−2 m, −1 m/s) and (2 m, 1 m/s)). Conversely (−2 m, 1 m/s) and (2 m, −1 m/s)
// have no incoming transition (see kronecker_planner.hpp on what that means for Φ_j).
// The tree uses precision 4e-4, which gives |X̄_4| = 37 per axis, i.e. 37² = 1,369 bases at
// level 4 (the paper reports 1,444 = 38²; 3.5e-4 gives 39, 3e-4 gives 42; none of the values
// tried in 3e-4 … 5e-4 gives exactly 38).
#include <cstdint>
#include <vector>

#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/tree/diffusion_wavelet_tree.hpp"
#include "dwplan/world/state_set.hpp"

namespace dwplan {

/// Which axis of the reduced model (fixes the sign of the gain).
enum class QuadrotorAxis { x, y, z };
const char* to_string(QuadrotorAxis axis);  ///< "x", "y" or "z"

struct ReducedAxisOptions {
  int positions = 20;                    ///< grid points along r (≥ 2)
  int velocities = 10;                   ///< grid points along v (≥ 2)
  double position_half_width = 2.0;      ///< r ∈ [−w, w] in m (> 0)
  double velocity_half_width = 1.0;      ///< v ∈ [−w, w] in m/s (> 0)
  double g = 9.81;                       ///< gravity in m/s² (> 0); the gain is ±g by axis
  double sigma = 0.06;                   ///< noise σ of the angle command, rad/√s (> 0)
  ChainOptions chain = default_chain();  ///< h = 0.6 s, allow_self_loops = true
  TreeOptions tree = default_tree();     ///< precision 4e-4
  /// Throws InputError naming the field, its value and the bound (and chain/tree validate).
  void validate() const;
  static ChainOptions default_chain();
  static TreeOptions default_tree();
};

/// One subspace: its grid, chain (P̄ or P̃) and wavelet tree.
struct ReducedAxis {
  QuadrotorAxis axis = QuadrotorAxis::x;
  double gain = 0;  ///< +g (x, z) or −g (y)
  MarkovChain chain;
  DiffusionWaveletTree tree;
  std::vector<std::int64_t> absorbing;  ///< absorbing states (P_nn = 1: no other neighbour)
};

/// Gain of an axis: +g for x (input θ_d) and z, −g for y (input φ_d), as in the paper.
double axis_gain(QuadrotorAxis axis, double g);

/// The grid of an axis: positions × velocities states (r, v), positions varying slowest.
StateSet reduced_axis_grid(const ReducedAxisOptions& options);

/// Builds grid, chain (DoubleIntegrator(axis_gain, σ), build_markov_chain) and tree
/// (DiffusionWaveletTree::build with the grid as coordinates). Deterministic; thread counts from
/// options.chain.threads and options.tree.threads.
ReducedAxis build_reduced_axis(QuadrotorAxis axis, const ReducedAxisOptions& options);

}  // namespace dwplan
