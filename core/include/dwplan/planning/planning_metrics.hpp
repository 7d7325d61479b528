#pragma once
// Phase (iii): accuracy of an approximate solution (λ̂, ẑ) of eq. lin_Bellman2 against a reference
// (λ, z), as reported in the fractal table of issue 4 and the planning benchmark.
#include <Eigen/Core>

#include <cstdint>
#include <vector>

#include "dwplan/chain/markov_chain.hpp"

namespace dwplan {

/// Errors of v̂ against v after removing the best constant offset (v is defined up to a
/// constant): with d = v − v̂ over the included states and offset = mean(d),
///   rms = sqrt(mean((d − offset)²)),  max = max |d − offset|.
struct ValueErrors {
  double rms = 0, max = 0, offset = 0;
  std::int64_t states = 0;  ///< how many states were included
};

/// Over all states, or only those with include[n] != 0 when `include` is non-empty (same size as
/// v). Throws InputError on a size mismatch, no included state, or a NaN/Inf value.
ValueErrors value_errors(const Eigen::VectorXd& v, const Eigen::VectorXd& v_hat,
                         const std::vector<char>& include = {});

/// |λ̂ − λ| / λ (λ > 0).
double eigenvalue_relative_error(double lambda, double lambda_hat);

/// Mean over states x of KL(π*(·|x) ‖ π̂*(·|x)) where π*(x'|x) ∝ p(x'|x) z(x') (eq. opt_pi) and
/// π̂* uses ẑ, both given as values v = −log z, v̂ = −log ẑ (finite; computed in the log domain so
/// tiny z do not underflow). Parallel over states, bit-identical for any thread count.
double mean_policy_kl(const TransitionMatrix& P, const Eigen::VectorXd& v,
                      const Eigen::VectorXd& v_hat, int threads = 0);

/// All four figures at once.
struct AccuracyReport {
  ValueErrors value;
  double lambda_relative_error = 0;
  double mean_kl = 0;
};
AccuracyReport accuracy_report(const TransitionMatrix& P, double lambda, const Eigen::VectorXd& v,
                               double lambda_hat, const Eigen::VectorXd& v_hat, int threads = 0);

}  // namespace dwplan
