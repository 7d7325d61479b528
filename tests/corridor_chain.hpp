#pragma once
// The long corridor of the balancing tests (issue 14): a chain whose exact values are known and
// whose desirability spans far more than double precision resolves (300 states: v up to ~470,
// e^{−470} ≈ 1e-204; 800 states: v up to ~1,250). Shared by balanced_solve_test.cpp and
// galerkin_planner_test.cpp.
#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <cmath>
#include <vector>

#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/planning/task.hpp"

namespace dwplan::testing {

// A corridor of n states: the lazy walk (stay, left, right with 1/3 each; a wall's missing move
// stays), the goal at state 0 with q = 0, q = 1 elsewhere, h = 1.
struct Corridor {
  TransitionMatrix P;
  Task task;
  double lambda = 0;  // exact top eigenvalue
  Eigen::VectorXd v;  // exact values, v_0 = 0
};

// The exact solution in the log domain. With r_k = z_k / z_{k−1} and Q = e^{−1}, the rows read
//   interior k:  λ = Q (1/r_k + 1 + r_{k+1}) / 3  ⇒  r_k = 1 / (3λ/Q − 1 − r_{k+1}),
//   wall n−1:    the same with r_n = 1,
//   goal 0:      λ = (2 + r_1) / 3.
// The backward recurrence gives the decaying (minimal) solution stably; bisection on λ solves the
// goal row (its left side minus the right decreases with λ); v_k = −Σ_{j ≤ k} log r_j.
inline Corridor make_corridor(int n) {
  Corridor c;
  std::vector<Eigen::Triplet<double>> t;
  const double third = 1.0 / 3.0;
  for (int k = 0; k < n; ++k) {
    double stay = third;
    if (k > 0)
      t.emplace_back(k, k - 1, third);
    else
      stay += third;
    if (k < n - 1)
      t.emplace_back(k, k + 1, third);
    else
      stay += third;
    t.emplace_back(k, k, stay);
  }
  c.P.resize(n, n);
  c.P.setFromTriplets(t.begin(), t.end());
  c.P.makeCompressed();
  c.task.h = 1.0;
  c.task.q = Eigen::VectorXd::Ones(n);
  c.task.q[0] = 0;
  const double Q = std::exp(-1.0);
  auto ratios = [&](double lambda) {
    std::vector<double> r(n + 1, 1.0);
    for (int k = n - 1; k >= 1; --k) r[k] = 1.0 / (3 * lambda / Q - 1 - r[k + 1]);
    return r;
  };
  double lo = 2.0 / 3.0, hi = 1.0;  // goal row: f(lo) = r_1/3 > 0, f(hi) = (r_1 − 1)/3 < 0
  for (int it = 0; it < 200 && hi - lo > 0; ++it) {
    const double mid = 0.5 * (lo + hi);
    if (mid == lo || mid == hi) break;
    ((2 + ratios(mid)[1]) / 3 - mid > 0 ? lo : hi) = mid;
  }
  c.lambda = 0.5 * (lo + hi);
  const std::vector<double> r = ratios(c.lambda);
  c.v.resize(n);
  c.v[0] = 0;
  for (int k = 1; k < n; ++k) c.v[k] = c.v[k - 1] - std::log(r[k]);
  return c;
}

}  // namespace dwplan::testing
