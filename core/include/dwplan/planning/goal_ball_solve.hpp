#pragma once
// The desirability from the goal's Dirichlet ball: a full-resolution solve that needs no
// eigensolver over |X|.
//
// goal_region_eigenvalue (goal_eigenvalue.hpp) gives λ to ~1e-10 and the Perron vector of a ball
// F₀ of a few thousand states around the goal. On the ball's core C (the goal states and the
// ball's rows with Perron value ≥ core_level of its largest) that vector is z up to scale. Every
// other row then solves the linear Bellman equation (eq. lin_Bellman) with λ fixed and z_C as
// boundary values:
//     (λ I − Q_F P_FF) z_F = Q_F P_FC z_C,   F = X \ C.
// Off the core no state has the goal's cost, so Q_F P_FF's rows sum to at most e^{−h q} < λ: a
// nonsingular M-matrix, one sparse factorization (mmatrix_solver.hpp: a Cholesky where the chain
// is in detailed balance). The solve runs balanced, z = e^{−v₀} s with v₀ = −log Perron on the
// core and flat off it, so s is z itself off the core; rows s leaves unresolved (v beyond what
// double holds, ≈ 708) are re-solved in further rounds balanced by the rows already resolved
// (at most max_rounds, each step clamped to max_step so B = D⁻¹ Q P D stays finite).
// Measured against the certified balanced shift-invert (balanced_solve.hpp), fractal tasks:
// depth 4, 10 tasks, RMS v error 1.3e-9 of the v range; depth 5 (312,500 states, v range 301)
// 1.1e-6 %. Its cost: the balls (~0.1 s) and one sparse factorization of ≈ |X| rows.
//
// plan_galerkin uses it as its completion (GalerkinPlannerOptions::goal_ball_always, and where
// the usual completion leaves rows unresolved); goal_ball_solve is the solver on its own
// (`dwplan solve --solver goal-ball`).
#include <Eigen/Core>

#include <cstdint>
#include <string>
#include <vector>

#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/planning/desirability_policy.hpp"
#include "dwplan/planning/goal_eigenvalue.hpp"
#include "dwplan/planning/task.hpp"

namespace dwplan {

struct GoalBallOptions {
  /// The balls (goal_ball_solve only), to an estimated relative gap of 1e-12: the completion's v
  /// inherits λ's error (measured, depth-4 fractal task against the certified solve: ball
  /// tolerance 1e-9, λ off by 1.5e-10, max |v error| 2.3e-6; 1e-12: 4e-15, 2.3e-10, same time).
  GoalEigenvalueOptions eigenvalue = [] {
    GoalEigenvalueOptions o;
    o.tolerance = 1e-12;
    return o;
  }();
  double core_level = 0.36787944117144233;  ///< e^{−1}: the core's Perron threshold, in (0, 1]
  int max_rounds = 6;                       ///< balanced solves at most (≥ 1)
  double max_step = 100;                    ///< |change of v₀| per round at most (> 0)
  int threads = 0;  ///< for B = D⁻¹ Q P D (≥ 0; results do not depend on it)
  /// Throws InputError naming the field, its value and the bound.
  void validate() const;
};

/// The completion from a ball already solved.
struct GoalBallCompletion {
  bool tried = false;  ///< false: no usable ball (not converged, empty, a goal state outside it)
  std::int64_t core_rows = 0;
  int rounds = 0;
  Eigen::VectorXd guess;      ///< v₀ of the last round
  FlooredDesirability ratio;  ///< s = e^{v₀ − v} (floored rows: unresolved); v = v₀ − log s
  const char* method = "";    ///< the last round's factorization (MMatrixSolver::method)
};

/// goal_states: the task's least-cost states (non-empty, in range); goal: their balls; log_r:
/// P's detailed-balance measure (detect_reversibility) or empty. InputError for bad sizes.
GoalBallCompletion complete_from_goal_ball(const TransitionMatrix& P, const Task& task,
                                           double lambda, const GoalEigenvalue& goal,
                                           const std::vector<Eigen::Index>& goal_states,
                                           const Eigen::VectorXd& log_r,
                                           const GoalBallOptions& options);

struct GoalBallResult {
  bool converged = false;  ///< λ converged and every row resolved
  std::string message;
  double lambda = 0;
  Eigen::VectorXd v;  ///< min v = 0, finite everywhere (unresolved rows: v₀ + 27.6)
  std::int64_t goal_states = 0, ball_states = 0, core_rows = 0, unresolved = 0;
  int balls = 0, rounds = 0;
  const char* method = "";
  double eigenvalue_seconds = 0, completion_seconds = 0, seconds = 0;
};

/// The whole solve: goal states (the states of least cost; a task of constant cost has none:
/// converged = false, v = 0, message says so), their balls, the completion. log_r as above
/// (empty: detected here when P is reversible).
GoalBallResult goal_ball_solve(const TransitionMatrix& P, const Task& task,
                               const GoalBallOptions& options = {},
                               const Eigen::VectorXd& log_r = Eigen::VectorXd());

/// The goal states of a task: the states whose weight e^{−h q} is the largest (to 1e-12); empty
/// when every state has it (a constant cost).
std::vector<Eigen::Index> least_cost_states(const Eigen::VectorXd& q_weights);

}  // namespace dwplan
