#pragma once
// Phase (iii): a certificate for a value function v, in log form, that never evaluates e^{−v}
// over v's whole range (issue 14).
//
// Taking logarithms of eq. lin_Bellman2, λ z = Q P z with z = e^{−v} and Q = diag(e^{−h q}),
// gives for every state n
//   v_n − h q_n + log Σ_m P_nm e^{−v_m} = log λ.
// The certificate is the per-state residual of that equation,
//   r_n = v_n − h q_n + log Σ_m P_nm e^{−v_m} − c,
// with the constant c fitted by least squares (the mean of the left-hand sides; c estimates log λ,
// hence the average cost −c / h). r is invariant under v → v + const, and r ≡ 0 exactly when
// e^{−v} is a Perron vector of Q P. Each log-sum-exp is shifted by its row's min v_m, so every
// exponent is ≤ 0 and the largest term is 1: v may span any range (e.g. 1,000, where e^{−v}
// underflows double).
#include <Eigen/Core>

#include <cstdint>

#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/planning/task.hpp"

namespace dwplan {

struct BellmanCertificate {
  double max_abs = 0;            ///< max_n |r_n|
  double rms = 0;                ///< √(mean_n r_n²)
  std::int64_t worst_state = 0;  ///< the (first) n with |r_n| = max_abs
  double c = 0;                  ///< the fitted constant, an estimate of log λ
  Eigen::VectorXd residual;      ///< r_n, one per state
};

/// The certificate of v for the task on the chain P (rows of P: the states n, columns: the
/// successors m). Rows are evaluated in parallel, each by one task with a fixed operation order,
/// and the mean / RMS are summed serially in state order: the result is bit-identical for any
/// thread count (threads: 0 = all cores). Throws InputError if P is not square or has an empty
/// row, if the task does not validate for P's size, or if v has the wrong size or a NaN/Inf entry
/// (the message names the first such state).
BellmanCertificate bellman_certificate(const TransitionMatrix& P, const Task& task,
                                       const Eigen::VectorXd& v, int threads = 0);

}  // namespace dwplan
