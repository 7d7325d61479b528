#pragma once
// Inputs and checks shared by the Kronecker test suites (kronecker_test.cpp,
// kronecker_planner_test.cpp): seeded, so every run sees the same matrices.
#include <gtest/gtest.h>

#include <Eigen/Core>

#include <random>
#include <string>
#include <vector>

#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/error.hpp"
#include "dwplan/world/state_set.hpp"

namespace dwplan::test {

/// A random sparse m × n matrix with about `per_row` entries per row (at least one), values in
/// [0.1, 1] (nonnegative, like transition matrices), optionally row-normalized.
inline TransitionMatrix random_sparse(int m, int n, int per_row, unsigned seed, bool stochastic) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> col(0, n - 1);
  std::uniform_real_distribution<double> val(0.1, 1.0);
  std::vector<Eigen::Triplet<double>> t;
  for (int i = 0; i < m; ++i) {
    std::vector<double> row(n, 0.0);
    for (int k = 0; k < per_row; ++k) row[col(rng)] += val(rng);
    double sum = 0;
    for (double v : row) sum += v;
    for (int j = 0; j < n; ++j)
      if (row[j] > 0) t.emplace_back(i, j, stochastic ? row[j] / sum : row[j]);
  }
  TransitionMatrix A(m, n);
  A.setFromTriplets(t.begin(), t.end());
  A.makeCompressed();
  return A;
}

/// n values uniform in [−1, 1].
inline Eigen::VectorXd random_vector(Eigen::Index n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> val(-1.0, 1.0);
  Eigen::VectorXd x(n);
  for (Eigen::Index i = 0; i < n; ++i) x[i] = val(rng);
  return x;
}

/// A per-axis cost on (r, v) states: quadratic around a goal position, mild velocity penalty.
inline Eigen::VectorXd axis_cost(const StateSet& s, double goal) {
  Eigen::VectorXd q(s.rows());
  for (Eigen::Index n = 0; n < s.rows(); ++n)
    q[n] = 1.0 + 2.0 * (s(n, 0) - goal) * (s(n, 0) - goal) + 0.5 * s(n, 1) * s(n, 1);
  return q;
}

/// Runs f and expects an InputError whose message contains `needle`.
template <class F>
void expect_input_error(F&& f, const std::string& needle) {
  try {
    f();
    ADD_FAILURE() << "no error, expected one mentioning '" << needle << "'";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

}  // namespace dwplan::test
