#pragma once
// The eigenvalue λ of Q P from a small full-resolution problem around the goal (issues 14/15).
//
// Why: re-solving states from the Bellman equation with a fixed λ̂ (the completion of a plan's
// nonpositive rows, the local Bellman region around the robot) changes the per-step cost
// h q + log λ by log(λ̂ / λ). On the fractal chains (h = 0.01) that net cost is only ≈ 1.8e-3 per
// step outside the goal, so the room-level Galerkin λ̂ (relative error ≈ 5.6e-4 at depth 3) makes
// the region see a world a third flatter than it is: measured, the robot's success with the local
// region dropped from 84/100 (global plan alone) to 74/100 at depth 3.
//
// How: λ is decided where z is large. For F ⊂ X, the Perron root λ_F of the principal submatrix
// Q_F P_FF (z = 0 outside F: a Dirichlet problem) is a lower bound, λ_F ≤ λ, increasing with F
// (Perron–Frobenius monotonicity), and the deficit is of the order of the boundary flux weighted
// by z there, which decays like e^{−v} away from the goal. So on balls F_k grown breadth-first
// over P's graph from the goal (the seeds), the bound converges geometrically. Measured on the
// depth-3 fractal task (12,500 states): |F| = 500, 750, 1,250, 2,500 give relative errors 3.0e-6,
// 6.3e-8, 3.1e-9, 3.0e-12.
//
// goal_region_eigenvalue() doubles |F| from initial_states until the estimated gap λ − λ_F is at
// most tolerance · λ_F (or |F| reaches max_share · |X|). The estimate: with the relative changes
// c_k between successive balls and r = |c_k / c_{k−1}| < 1, a geometric tail gives |c_k| r/(1 − r);
// the ratios are not constant (measured: the next one up to 2× larger), so the estimate is
// 10 |c_k| r / (1 − r), and |c_k| before there is a ratio. Measured on the depth-4 fractal goal
// task: changes 8.4e-5, 2.1e-6, 1.2e-8 at |F| = 512, 1,024, 2,048, estimate 7.1e-10 at 2,048,
// true gap 1.5e-10 — it stops at 2,048 states where the rule "change ≤ tolerance" needed 4,096
// (three depth-4 tasks: 0.08–0.21 s instead of 0.17–0.47 s under the same load).
// Each λ_F by inverse iteration with a sparse factorization of σ I − Q_F P_FF (MMatrixSolver: a
// Cholesky where P is in detailed balance and `log_r` is given, else UMFPACK's LU), σ moved to the
// Collatz–Wielandt upper bound max (Q_F P_FF x)_n / x_n while the bracket narrows (to 1e-12).
#include <Eigen/Core>

#include <cstdint>
#include <string>
#include <vector>

#include "dwplan/chain/markov_chain.hpp"

namespace dwplan {

struct GoalEigenvalueOptions {
  std::int64_t initial_states = 256;  ///< |F| of the first ball (≥ 1)
  /// |F| ≤ max(max_share · |X|, min_cap), in (0, 1]. 1 (the balls grow until converged, at most
  /// the whole chain, where λ_F = λ): with a cap of a quarter, two of ten depth-3 goal-disk tasks
  /// (rooms 52 and 29, 12,500 states) stopped unconverged at 4,096 states and the plans kept
  /// λ̂ (3–4e-4 off: RMS v error 1.4–1.8 % of the v range, exact with the balls run on).
  double max_share = 1.0;
  /// The cap is at least this many states (≥ 1): on small chains a quarter of |X| is too few
  /// (depth 2, 2,500 states: the balls stopped unconverged at 625, λ̂ stayed 5e-4 off).
  std::int64_t min_cap = 4096;
  double tolerance = 1e-9;  ///< estimated relative gap that stops the doublings (> 0)
  /// Throws InputError naming the field, its value and the bound.
  void validate() const;
};

struct GoalEigenvalue {
  double lambda = 0;          ///< the last ball's λ_F (a lower bound of λ)
  double change = 0;          ///< λ_F − the previous ball's λ_F, relative
  double error_estimate = 0;  ///< the estimated relative gap (λ − λ_F) / λ_F that stopped it
  std::int64_t states = 0;    ///< |F| of the last ball
  int balls = 0;              ///< balls solved
  bool converged = false;     ///< error_estimate ≤ tolerance
  double seconds = 0;
  std::string message;  ///< why it stopped
  /// The last solved ball (breadth-first order from the seeds) and its Dirichlet Perron vector
  /// (max 1, > 0): z near the goal up to scale, accurate where the ball's rim flux is small
  /// relative to z (its inner part; empty when no ball was solved).
  std::vector<Eigen::Index> ball;
  Eigen::VectorXd perron;
};

/// λ of Q P as above. P: n × n, nonnegative rows (row-stochastic for a chain); q_weights: the
/// diagonal of Q (Task::weights(), in (0, 1]); seeds: states of the goal (non-empty, in range),
/// e.g. the states of least cost or of least v̂. Deterministic (serial breadth-first order by
/// state index, serial factorizations). InputError naming the argument otherwise.
/// `start` (optional: |X| entries, finite, ≥ 0; e.g. a plan's ẑ) starts the first ball's inverse
/// iteration from its entries on F (ones where it is 0), so the Collatz–Wielandt shift is close
/// to the root at once; empty = all ones.
/// `log_r` (optional: |X| entries): log of P's detailed-balance measure (detect_reversibility);
/// with it the shifted solves are Cholesky factorizations of the symmetrized σ I − Q_F P_FF
/// (mmatrix_solver.hpp; the LU where that matrix is not symmetric to 1e-12).
GoalEigenvalue goal_region_eigenvalue(const TransitionMatrix& P, const Eigen::VectorXd& q_weights,
                                      const std::vector<Eigen::Index>& seeds,
                                      const GoalEigenvalueOptions& options = {},
                                      const Eigen::VectorXd& start = Eigen::VectorXd(),
                                      const Eigen::VectorXd& log_r = Eigen::VectorXd());

/// The seeds the planners use: the states whose value is within `margin` (≥ 0) of the least,
/// v_n ≤ min v + margin (v: finite, non-empty; InputError otherwise).
std::vector<Eigen::Index> least_value_states(const Eigen::VectorXd& v, double margin = 1.0);

}  // namespace dwplan
