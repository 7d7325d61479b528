#pragma once
// Phase (iii): a linearly-solvable MDP task on a Markov chain (paper Section IV-A).
//
// A task is a state cost q(x) (any finite value) on the chain's states and the time step h.
// The desirability z is the Perron eigenvector of Q P with Q = diag(exp(−h q)) (eq. lin_Bellman2):
//   λ z = Q P z,   λ = exp(−h c),   v = −log z (defined up to a constant),
// where c is the optimal average cost per unit time.
#include <Eigen/Core>

#include <cstdint>

namespace dwplan {

struct Task {
  Eigen::VectorXd q;  ///< state cost q(x_n), one finite value per state
  double h = 0.01;    ///< time step (> 0, finite); the same h the chain was built with

  /// Throws InputError if h is not positive and finite, q has a size other than `states`, or q
  /// holds NaN/Inf or a value with h·|q| > 700 (exp(−h q) would over/underflow); the message names
  /// the field, the first offending index and its value.
  void validate(std::int64_t states) const;

  /// The diagonal of Q: exp(−h q_n), all in (0, e^700).
  Eigen::VectorXd weights() const;
};

/// v = −log z for a strictly positive z (DWPLAN_DEMAND on z_n ≤ 0 or non-finite entries).
Eigen::VectorXd value_from_desirability(const Eigen::VectorXd& z);

/// The average cost c = −log(λ) / h of eq. lin_Bellman2 (λ > 0, h > 0).
double average_cost(double lambda, double h);

}  // namespace dwplan
