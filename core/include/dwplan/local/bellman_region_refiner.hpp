#pragma once
// Phase (iv) on any global value (issues 14/15: "global + local" on the localized tree): the
// states around the robot re-solved at full resolution from the Bellman equation, with the global
// plan's v̂ as the boundary values. This is LocalMethod::bellman_region of local_planner.hpp
// without its tree: the region is not read off an occupancy on the orthonormal tree's compressed
// chain but grown over P's graph from where the robot can step next, and the solve is balanced,
// so it works at any v range (the depth-4 fractal task spans ≈ 95 in v).
//
// With v̂ the global value (min 0) and D = diag(e^{−v̂}), the balanced chain B = D⁻¹ Q P D
// (balanced_solve.hpp: balanced_matrix) has the plan's λ̂ and, where v̂ = v, the Perron vector
// s = e^{−(v − v̂)} = 1. On the region F, with s_K = 1 held fixed outside (the plan's values),
//   (λ̂ I − B_FF) s_F = B_FK 1_K                           (desirability_policy.hpp, eq.
//   lin_Bellman)
// and v = v̂ − log s. The region: breadth-first over P's pattern from the support of the robot's
// passive next-step distribution p(·|x_cur), nearest hop first (ties: state index), until
// max_region_share · |X| states. One sparse LU of size |F| per call (UMFPACK); B is formed once
// per plan.
//
// Why a region and not the whole world: the plan's error near the robot is what steers it (the
// controller only uses P_nm z_m / (P z)_n, Proposition 1), and an exact local solve with the
// plan's boundary removes the local error (the projection's ripples, the nonpositive rows'
// completion) at a cost that does not grow with |X| beyond the O(|X|) bookkeeping.
#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <cstdint>
#include <vector>

#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/planning/task.hpp"

namespace dwplan {

struct BellmanRegionOptions {
  /// |F| ≤ max_region_share · |X| (in (0, 1]; at least the passive support is always taken).
  double max_region_share = 0.02;
  /// Floor of s relative to max s after the solve (desirability_policy.hpp), in (0, 1).
  double z_floor = 1e-12;
  int threads = 0;  ///< for forming B (≥ 0; 0 = all cores); the bits do not depend on it
  /// Throws InputError naming the field, its value and the bound.
  void validate() const;
};

/// One local re-solve around the robot.
struct RegionRefinement {
  Eigen::VectorXd v;  ///< |X| finite values, min v = 0 (v̂ outside F, up to a constant)
  std::int64_t region_states = 0;  ///< |F|
  std::int64_t floored = 0;        ///< entries of s left at the floor (F not connected to K)
  double seconds = 0;
};

class BellmanRegionRefiner {
 public:
  /// v_global: the global plan's v̂ (|X| finite values, e.g. PlanResult::v); lambda: its
  /// eigenvalue (> 0, e.g. PlanResult::lambda). P row-stochastic |X| × |X|; the task's |X|
  /// costs. InputError naming the argument otherwise (and when v̂ is so steep between neighbours
  /// that B overflows: balanced_matrix).
  BellmanRegionRefiner(const TransitionMatrix& P, const Task& task, Eigen::VectorXd v_global,
                       double lambda, const BellmanRegionOptions& options = {});

  /// F for a robot whose passive next-step distribution is p_passive (|X| entries, finite, ≥ 0,
  /// a positive entry; InputError otherwise): 1 per state of F.
  std::vector<char> region(const Eigen::SparseVector<double>& p_passive) const;

  /// The region solve of the header for the robot at p_passive.
  RegionRefinement refine(const Eigen::SparseVector<double>& p_passive) const;

  const Eigen::VectorXd& global_value() const { return v_global_; }  ///< v̂, min 0
  double lambda() const { return lambda_; }
  std::int64_t max_region_states() const { return cap_; }

 private:
  TransitionMatrix B_;  // D⁻¹ Q P D for D = diag(e^{−v̂})
  Eigen::VectorXd v_global_;
  double lambda_ = 0;
  std::int64_t cap_ = 0;
  BellmanRegionOptions options_;
};

}  // namespace dwplan
