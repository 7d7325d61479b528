// Localization of the scaling functions (issue 3; paper Fig. 2): the measures of
// dwplan/tree/localization.hpp on hand-made bases, and on the paper's 2,500-state fractal chain at
// the room and group levels, against the chain's own leading invariant subspaces.
#include <gtest/gtest.h>

#include <Spectra/MatOp/SparseSymShiftSolve.h>
#include <Spectra/SymEigsShiftSolver.h>
#include <Eigen/Dense>
#include <Eigen/SparseCore>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <vector>

#include "dwplan/chain/dynamics.hpp"
#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "dwplan/tree/diffusion_wavelet_tree.hpp"
#include "dwplan/tree/localization.hpp"
#include "dwplan/world/fractal_world.hpp"

namespace dwplan {
namespace {

// Three labels over 9 states, uniform π: the normalized indicators are an orthonormal basis of
// the labels' span, so in-span = 1 and every function sits in one label.
TEST(Localization, IndicatorsAreInSpanAndConcentrated) {
  const std::vector<int> labels = {0, 0, 0, 1, 1, 1, 2, 2, 2};
  const Eigen::VectorXd pi = Eigen::VectorXd::Constant(9, 1.0 / 9);
  Eigen::MatrixXd phi = Eigen::MatrixXd::Zero(9, 3);
  for (int n = 0; n < 9; ++n) phi(n, labels[n]) = 1 / std::sqrt(3.0);
  const LocalizationReport r = localization(phi.sparseView(), labels, pi);
  EXPECT_EQ(r.functions, 3);
  EXPECT_EQ(r.labels, 3);
  EXPECT_NEAR(r.in_span, 1.0, 1e-12);
  EXPECT_NEAR(r.median_concentration, 1.0, 1e-12);
  EXPECT_NEAR(r.min_concentration, 1.0, 1e-12);
}

// A rotation of the indicators stays in their span but spreads over labels; a function that
// changes sign inside a label is orthogonal to every indicator.
TEST(Localization, InSpanIsBasisFreeConcentrationIsNot) {
  const std::vector<int> labels = {0, 0, 0, 1, 1, 1, 2, 2, 2};
  const Eigen::VectorXd pi = Eigen::VectorXd::Constant(9, 1.0 / 9);
  Eigen::MatrixXd u = Eigen::MatrixXd::Zero(9, 3);
  for (int n = 0; n < 9; ++n) u(n, labels[n]) = 1 / std::sqrt(3.0);
  Eigen::MatrixXd phi(9, 2);
  phi.col(0) = (u.col(0) + u.col(1)) / std::sqrt(2.0);  // half in label 0, half in label 1
  phi.col(1) << 1, -1, 0, 0, 0, 0, 0, 0, 0;             // orthogonal to all indicators
  phi.col(1) /= std::sqrt(2.0);
  const LocalizationReport r = localization(phi.sparseView(), labels, pi);
  EXPECT_NEAR(r.in_span, 0.5, 1e-12);  // (1 + 0) / 2
  EXPECT_NEAR(r.min_concentration, 0.5, 1e-12);
  EXPECT_NEAR(r.median_concentration, 0.75, 1e-12);  // median of {0.5, 1}
}

// An orthonormal basis of the span of the m leading eigenvectors of T = Pᵀ, for a reversible P:
// B = diag(√r) P diag(1/√r) is symmetric (detailed balance r_n P_nm = r_m P_mn), B u = λ u gives
// the left eigenvector ψ = diag(√r) u of P, i.e. Tψ = λψ. Shift-invert Lanczos near 1 (Spectra).
Eigen::MatrixXd leading_invariant_subspace(const TransitionMatrix& P, int m) {
  const ReversibilityCheck rc = detect_reversibility(P);
  EXPECT_TRUE(rc.reversible) << rc.message;
  const Eigen::VectorXd s = rc.r.cwiseSqrt();
  Eigen::SparseMatrix<double> B = Eigen::SparseMatrix<double>(P);
  B = s.asDiagonal() * B * s.cwiseInverse().asDiagonal();
  B = 0.5 * (B + Eigen::SparseMatrix<double>(B.transpose()));
  Spectra::SparseSymShiftSolve<double> op(B);
  Spectra::SymEigsShiftSolver<Spectra::SparseSymShiftSolve<double>> eigs(op, m, 3 * m, 1 + 1e-6);
  eigs.init();
  eigs.compute(Spectra::SortRule::LargestMagn, 1000, 1e-12);
  EXPECT_EQ(eigs.info(), Spectra::CompInfo::Successful);
  const Eigen::MatrixXd psi = s.asDiagonal() * eigs.eigenvectors();
  const Eigen::HouseholderQR<Eigen::MatrixXd> qr(psi);
  return qr.householderQ() * Eigen::MatrixXd::Identity(psi.rows(), m);
}

// πP = π on a random irreducible 200-state chain (5 nonzeros per row plus a ring, rows summing
// to 1), against 20,000 steps of the power iteration π ← πP from the uniform start, and with a
// state-0 row (the equation the solve replaces) far from uniform.
TEST(Localization, StationaryDistributionMatchesThePowerIteration) {
  const int n = 200;
  std::vector<Eigen::Triplet<double>> t;
  std::uint32_t seed = 12345;
  const auto next = [&] {
    seed = seed * 1664525u + 1013904223u;
    return (seed >> 8) / 16777216.0;
  };
  for (int i = 0; i < n; ++i) {
    std::vector<double> w(n, 0.0);
    w[(i + 1) % n] += 1.0;  // the ring keeps it irreducible
    for (int k = 0; k < 5; ++k) w[static_cast<int>(next() * n) % n] += next() * (i == 0 ? 9 : 1);
    double sum = 0;
    for (double x : w) sum += x;
    for (int j = 0; j < n; ++j)
      if (w[j] > 0) t.emplace_back(i, j, w[j] / sum);
  }
  TransitionMatrix P(n, n);
  P.setFromTriplets(t.begin(), t.end());
  const Eigen::VectorXd pi = stationary_distribution(P);
  Eigen::RowVectorXd power = Eigen::RowVectorXd::Constant(n, 1.0 / n);
  for (int k = 0; k < 20000; ++k) power = power * P;
  EXPECT_NEAR(pi.sum(), 1.0, 1e-12);
  EXPECT_GE(pi.minCoeff(), 0.0);
  EXPECT_LT((pi.transpose() * P - pi.transpose()).cwiseAbs().maxCoeff(), 1e-14);
  EXPECT_LT((pi.transpose() - power).cwiseAbs().maxCoeff(), 1e-10);
}

// The paper's task (5 groups × 5 rooms, 100 samples per room, h = 0.01, σ = 1, ε = 1e-6).
// Rooms (issue 3's test): in-span ≥ 0.9 and median concentration ≥ 0.6 at the first level with
// |X_j| ≤ 2 × 25. Groups: the first level with |X_j| ≤ 2 × 5 has m = 6 functions, and no
// m-dimensional space can put more than 5/6 of its mass in the 5 group indicators; V_j ≈ range of
// T^{2^j}, whose leading invariant subspace fixes in-span whatever the QR does. Measured: that
// subspace has in-span 0.747 (the top-5 one only 0.839: the fifth group's mode λ_4 = 0.99952 is
// 5× faster than λ_1…λ_3 ≈ 0.99991), so the tree is held to it (to 0.01) and to ≥ 0.9 only if
// the chain allowed it. Concentration is the QR's doing: the tree's functions must be more
// localized than the orthonormalized eigenvectors at both levels (measured: rooms 0.725 vs 0.438,
// groups 0.592 vs 0.532).
TEST(Localization, FractalDepth2RoomsAndGroups) {
#ifdef DWPLAN_SANITIZED_BUILD
  GTEST_SKIP() << "the depth-2 tree is too slow under ASan/UBSan; checked in Release";
#endif
  const FractalWorld w = make_fractal_world(FractalOptions{});
  const SingleIntegrator dynamics(2, 1.0);
  const MarkovChain chain = build_markov_chain(w.states, dynamics, &w.world, ChainOptions{});
  TreeOptions o;
  o.compute_wavelets = false;  // localization reads the scaling functions only
  const Eigen::MatrixXd coordinates = chain.states;
  const DiffusionWaveletTree tree = DiffusionWaveletTree::build(chain.P, o, &coordinates);
  const Eigen::VectorXd pi = stationary_distribution(chain.P);

  const int room_level = first_level_at_most(tree, 2 * w.room_count());
  ASSERT_GE(room_level, 0);
  const LocalizationReport rooms = localization(tree.scaling_functions(room_level), w.room, pi);
  EXPECT_GE(rooms.in_span, 0.9) << "room level " << room_level;
  EXPECT_GE(rooms.median_concentration, 0.6) << "room level " << room_level;
  const Eigen::MatrixXd room_eigen =
      leading_invariant_subspace(chain.P, static_cast<int>(rooms.functions));
  const LocalizationReport rooms_exact = localization(room_eigen.sparseView(), w.room, pi);
  EXPECT_NEAR(rooms.in_span, rooms_exact.in_span, 0.01);
  EXPECT_GE(rooms.median_concentration, rooms_exact.median_concentration + 0.1);

  const int group_level = first_level_at_most(tree, 2 * w.group_count());
  ASSERT_GE(group_level, 0);
  const LocalizationReport groups = localization(tree.scaling_functions(group_level), w.group, pi);
  const Eigen::MatrixXd group_eigen =
      leading_invariant_subspace(chain.P, static_cast<int>(groups.functions));
  const LocalizationReport groups_exact = localization(group_eigen.sparseView(), w.group, pi);
  EXPECT_NEAR(groups.in_span, groups_exact.in_span, 0.01) << "group level " << group_level;
  EXPECT_GE(groups.in_span, std::min(0.9, groups_exact.in_span) - 0.01);
  EXPECT_GE(groups.median_concentration, groups_exact.median_concentration);
  RecordProperty("room_level", room_level);
  RecordProperty("group_level", group_level);
  std::printf(
      "rooms level %d: in-span %.4f (eigenspace %.4f), concentration %.3f (eigenbasis "
      "%.3f)\ngroups level %d: in-span %.4f (eigenspace %.4f), concentration %.3f "
      "(eigenbasis %.3f)\n",
      room_level, rooms.in_span, rooms_exact.in_span, rooms.median_concentration,
      rooms_exact.median_concentration, group_level, groups.in_span, groups_exact.in_span,
      groups.median_concentration, groups_exact.median_concentration);
}

}  // namespace
}  // namespace dwplan
