#pragma once
// Small random chains for the planning tests (explicit seeds, no clock).
#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <cstdint>
#include <random>
#include <vector>

#include "dwplan/chain/markov_chain.hpp"

namespace dwplan::testing {

/// Random row-stochastic P on a ring plus `extra` random out-edges per state (irreducible and
/// aperiodic: every state also keeps a self-loop). Not reversible in general.
inline TransitionMatrix random_chain(int n, int extra, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> weight(0.1, 1.0);
  std::uniform_int_distribution<int> pick(0, n - 1);
  std::vector<Eigen::Triplet<double>> t;
  for (int i = 0; i < n; ++i) {
    t.emplace_back(i, i, weight(rng));
    t.emplace_back(i, (i + 1) % n, weight(rng));
    for (int k = 0; k < extra; ++k) t.emplace_back(i, pick(rng), weight(rng));
  }
  TransitionMatrix P(n, n);
  P.setFromTriplets(t.begin(), t.end());
  for (int i = 0; i < n; ++i) P.row(i) /= P.row(i).sum();
  P.makeCompressed();
  return P;
}

/// P = D⁻¹ K W⁻¹ with K symmetric (ring + random symmetric edges + diagonal), W a random positive
/// diagonal (importance weights) and D the row normalization: reversible with r = D / W.
/// window > 0 keeps the random edges within ±window of a state (a banded, "spatial" chain whose
/// sparse LU stays sparse); 0 draws them anywhere.
inline TransitionMatrix reversible_chain(int n, int extra, std::uint64_t seed,
                                         Eigen::VectorXd* r_out = nullptr, int window = 0) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> weight(0.1, 1.0);
  std::uniform_int_distribution<int> pick_any(0, n - 1), pick_near(-window, window);
  std::vector<Eigen::Triplet<double>> t;
  for (int i = 0; i < n; ++i) {
    t.emplace_back(i, i, weight(rng));
    const double w = weight(rng);
    t.emplace_back(i, (i + 1) % n, w);
    t.emplace_back((i + 1) % n, i, w);
    for (int k = 0; k < extra; ++k) {
      const int j = window > 0 ? ((i + pick_near(rng)) % n + n) % n : pick_any(rng);
      const double u = weight(rng);
      t.emplace_back(i, j, u);
      t.emplace_back(j, i, u);
    }
  }
  Eigen::SparseMatrix<double, Eigen::RowMajor> K(n, n);
  K.setFromTriplets(t.begin(), t.end());
  Eigen::VectorXd W(n);
  for (int i = 0; i < n; ++i) W[i] = 0.5 + weight(rng);
  TransitionMatrix P = K * W.cwiseInverse().asDiagonal();
  Eigen::VectorXd D(n);
  for (int i = 0; i < n; ++i) {
    D[i] = P.row(i).sum();
    P.row(i) /= D[i];
  }
  P.makeCompressed();
  if (r_out) *r_out = D.cwiseQuotient(W);
  return P;
}

/// A nonuniform cost: q in [0, 2] with a cheap "goal" region near state 0.
inline Eigen::VectorXd random_cost(int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.5, 2.0);
  Eigen::VectorXd q(n);
  for (int i = 0; i < n; ++i) q[i] = i < n / 10 ? 0.0 : u(rng);
  return q;
}

}  // namespace dwplan::testing
