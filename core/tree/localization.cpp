// Localization metrics of scaling functions; see dwplan/localization.hpp.
#include "dwplan/tree/localization.hpp"

#include <Eigen/SparseLU>

#include <algorithm>
#include <cmath>

#include "dwplan/error.hpp"

namespace dwplan {

LocalizationReport localization(const SparseMatrixD& Phi, const std::vector<int>& labels,
                                const Eigen::VectorXd& stationary) {
  const Eigen::Index N = Phi.rows();
  DWPLAN_REQUIRE(static_cast<Eigen::Index>(labels.size()) == N && stationary.size() == N,
                 "localization: Φ has " << N << " rows but " << labels.size() << " labels and "
                                        << stationary.size() << " stationary weights");
  int L = 0;
  for (std::size_t n = 0; n < labels.size(); ++n) {
    DWPLAN_REQUIRE(labels[n] >= 0, "localization: label[" << n << "] = " << labels[n] << " < 0");
    L = std::max(L, labels[n] + 1);
  }
  DWPLAN_REQUIRE((stationary.array() >= 0).all() && stationary.sum() > 0,
                 "localization: stationary weights must be >= 0 and not all 0");
  // u_r = π·1[label = r] / ‖π·1[label = r]‖.
  Eigen::VectorXd label_norm2 = Eigen::VectorXd::Zero(L);
  for (Eigen::Index n = 0; n < N; ++n) label_norm2[labels[n]] += stationary[n] * stationary[n];
  LocalizationReport rep;
  rep.functions = Phi.cols();
  rep.labels = L;
  double total = 0, inside = 0;
  std::vector<double> conc;
  conc.reserve(Phi.cols());
  Eigen::VectorXd dots(L), mass(L);
  for (Eigen::Index c = 0; c < Phi.cols(); ++c) {
    dots.setZero();
    mass.setZero();
    double norm2 = 0;
    for (SparseMatrixD::InnerIterator it(Phi, c); it; ++it) {
      const int r = labels[it.index()];
      dots[r] += stationary[it.index()] * it.value();
      mass[r] += it.value() * it.value();
      norm2 += it.value() * it.value();
    }
    for (int r = 0; r < L; ++r)
      if (label_norm2[r] > 0) inside += dots[r] * dots[r] / label_norm2[r];
    total += norm2;
    conc.push_back(norm2 > 0 ? mass.maxCoeff() / norm2 : 0.0);
  }
  rep.in_span = total > 0 ? inside / total : 0.0;
  if (!conc.empty()) {
    std::sort(conc.begin(), conc.end());
    const std::size_t k = conc.size();
    rep.median_concentration = k % 2 ? conc[k / 2] : 0.5 * (conc[k / 2 - 1] + conc[k / 2]);
    rep.min_concentration = conc.front();
  }
  return rep;
}

Eigen::VectorXd stationary_distribution(const TransitionMatrix& P) {
  const Eigen::Index N = P.rows();
  DWPLAN_REQUIRE(N == P.cols() && N > 0,
                 "stationary_distribution: P is " << P.rows() << " x " << P.cols());
  // (I − Pᵀ)π = 0 with equation 0 replaced by π_0 = 1, then π / Σπ. (Replacing it by Σπ = 1, a
  // dense row, made the LU fill in: 305 MiB at 12,500 states, ~12 GB at 312,500.)
  std::vector<Eigen::Triplet<double>> trip;
  trip.reserve(P.nonZeros() + N);
  for (Eigen::Index i = 0; i < N; ++i) {
    for (TransitionMatrix::InnerIterator it(P, i); it; ++it)  // P(i, k) → (Pᵀ)(k, i)
      if (it.index() != 0) trip.emplace_back(it.index(), i, -it.value());
    trip.emplace_back(i, i, 1.0);
  }
  SparseMatrixD A(N, N);
  A.setFromTriplets(trip.begin(), trip.end());
  Eigen::SparseLU<SparseMatrixD> lu;
  lu.compute(A);
  DWPLAN_REQUIRE(lu.info() == Eigen::Success,
                 "stationary_distribution: the chain is not irreducible (singular system)");
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(N);
  rhs[0] = 1;
  Eigen::VectorXd pi = lu.solve(rhs);
  const double mass = pi.sum();
  DWPLAN_REQUIRE(pi.allFinite() && mass > 0, "stationary_distribution: solve gave total mass "
                                                 << mass << " (chain reducible?)");
  pi /= mass;
  DWPLAN_REQUIRE(pi.minCoeff() >= -1e-10, "stationary_distribution: solve gave min entry "
                                              << pi.minCoeff() << " (chain reducible?)");
  pi = pi.cwiseMax(0.0);
  return pi / pi.sum();
}

int first_level_at_most(const DiffusionWaveletTree& tree, std::int64_t max_dim) {
  for (int j = 0; j <= tree.levels(); ++j)
    if (tree.dim(j) <= max_dim) return j;
  return -1;
}

}  // namespace dwplan
