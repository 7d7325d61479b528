// The localized diffusion wavelet tree (issue 13; dwplan/tree/localized_tree.hpp): identities
// against dense products at small N, the span-precision estimate against a dense SVD, thread
// independence, bad input, and (Release only) planning accuracy and localization on the paper's
// depth-2 fractal task against the orthonormal tree's figures in datasets/regression/.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <Eigen/SparseCore>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "dwplan/chain/dynamics.hpp"
#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/error.hpp"
#include "dwplan/planning/planning_metrics.hpp"
#include "dwplan/tree/localization.hpp"
#include "dwplan/tree/localized_tree.hpp"
#include "dwplan/world/fractal_world.hpp"
#include "fractal_task_fixture.hpp"

namespace dwplan {
namespace {

/// Relative agreement of two matrices in the max norm (scaled by the larger max |entry|).
double relative_max_difference(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  const double scale = std::max(a.cwiseAbs().maxCoeff(), b.cwiseAbs().maxCoeff());
  return scale > 0 ? (a - b).cwiseAbs().maxCoeff() / scale : 0.0;
}

// The depth-1 fractal chain (5 rooms, 500 states): small enough for dense references.
struct SmallChain {
  FractalWorld world = make_fractal_world([] {
    FractalOptions fo;
    fo.depth = 1;
    return fo;
  }());
  MarkovChain chain =
      build_markov_chain(world.states, SingleIntegrator(2, 1.0), &world.world, ChainOptions{});
  Eigen::MatrixXd coords = world.states;
};

const SmallChain& small_chain() {
  static const SmallChain c;
  return c;
}

LocalizedTree small_tree(int threads = 1) {
  LocalizedTreeOptions o;
  o.threads = threads;
  o.leaf_size = 32;  // several blocks and merges even at 500 states
  o.merge_candidates = 128;
  return LocalizedTree::build(small_chain().chain.P, o, &small_chain().coords);
}

TEST(LocalizedTree, CompressesAndKeepsTheDimensionCount) {
  const LocalizedTree t = small_tree();
  ASSERT_GE(t.levels(), 3);
  EXPECT_EQ(t.dim(0), 500);
  EXPECT_LT(t.dim(t.levels()), t.dim(0) / 4);
  for (int j = 0; j < t.levels(); ++j) {
    // dim V_j = dim V_{j+1} + dim W_j, and the anchors are nested.
    EXPECT_EQ(t.dim(j), t.dim(j + 1) + static_cast<std::int64_t>(t.wavelet_indices(j).size()));
    const std::vector<std::int64_t>& a = t.anchors(j);
    const std::vector<std::int64_t>& b = t.anchors(j + 1);
    EXPECT_TRUE(std::includes(a.begin(), a.end(), b.begin(), b.end())) << "level " << j;
    EXPECT_EQ(t.basis_change(j).rows(), t.dim(j));
    EXPECT_EQ(t.basis_change(j).cols(), t.dim(j + 1));
    EXPECT_EQ(t.wavelet_functions(j).cols(), t.dim(j) - t.dim(j + 1));
    // V_j = V_{j+1} ⊕ W_j: [C_j, E_notS] is nonsingular.
    Eigen::MatrixXd B(t.dim(j), t.dim(j));
    B.leftCols(t.dim(j + 1)) = Eigen::MatrixXd(t.basis_change(j));
    B.rightCols(t.dim(j) - t.dim(j + 1)).setZero();
    for (std::size_t k = 0; k < t.wavelet_indices(j).size(); ++k)
      B(t.wavelet_indices(j)[k], t.dim(j + 1) + static_cast<Eigen::Index>(k)) = 1.0;
    const Eigen::BDCSVD<Eigen::MatrixXd> svd(B);
    const Eigen::VectorXd& s = svd.singularValues();
    EXPECT_GT(s[s.size() - 1], 1e-10 * s[0]) << "level " << j;
  }
}

// Φ_j unpacked = C_0 C_1 ⋯ C_{j−1} (to the documented basis_drop), unit-norm columns;
// G_j = Φ_jᵀΦ_j; the Galerkin pencil M_{j+1} = C_jᵀ M_j C_j equals Φ_jᵀ (Q P) Φ_j.
TEST(LocalizedTree, UnpackedBasisGramAndGalerkinPencilMatchDenseProducts) {
  const LocalizedTree t = small_tree();
  const TransitionMatrix& P = small_chain().chain.P;
  const Eigen::Index N = P.rows();
  Eigen::VectorXd w(N);
  for (Eigen::Index i = 0; i < N; ++i) w[i] = std::exp(-0.01 * (1.0 + (i % 7)));
  Eigen::MatrixXd M = w.asDiagonal() * Eigen::MatrixXd(Eigen::SparseMatrix<double>(P));
  const Eigen::MatrixXd A = M;
  Eigen::MatrixXd product = Eigen::MatrixXd::Identity(N, N);
  for (int j = 0; j <= t.levels(); ++j) {
    const Eigen::MatrixXd phi(t.scaling_functions(j));
    EXPECT_LT(relative_max_difference(phi, product), 1e-7) << "level " << j;
    for (Eigen::Index c = 0; c < phi.cols(); ++c)
      ASSERT_NEAR(phi.col(c).norm(), 1.0, 1e-7) << "level " << j << " column " << c;
    EXPECT_LT(relative_max_difference(Eigen::MatrixXd(t.gram(j)), phi.transpose() * phi), 1e-7)
        << "level " << j;
    EXPECT_LT(relative_max_difference(M, phi.transpose() * A * phi), 1e-7) << "level " << j;
    if (j == t.levels()) break;
    const Eigen::MatrixXd C(t.basis_change(j));
    product = product * C;
    M = C.transpose() * M * C;
  }
}

// The estimate ‖Φ_j(R_j − C_jX_j)c‖/‖Φ_j R_j c‖ uses an interpolation, not the projection, so it
// bounds the orthogonal projection error of K_j = Φ_j R_j onto V_{j+1} (dense SVD of Φ_{j+1});
// for Gaussian probes E‖(I − UUᵀ)Kc‖² = ‖(I − UUᵀ)K‖²_F. Both stay near ε.
TEST(LocalizedTree, SpanPrecisionEstimateBoundsTheProjectionError) {
  const LocalizedTree t = small_tree();
  const double eps = t.options().precision;
  for (int j = 0; j < t.levels(); ++j) {
    const Eigen::MatrixXd K =
        Eigen::MatrixXd(t.scaling_functions(j)) * Eigen::MatrixXd(t.operator_at(j));
    const Eigen::BDCSVD<Eigen::MatrixXd> svd(Eigen::MatrixXd(t.scaling_functions(j + 1)),
                                             Eigen::ComputeThinU);
    const Eigen::MatrixXd U = svd.matrixU();
    const double proj = (K - U * (U.transpose() * K)).norm() / K.norm();
    const double estimate = t.summary().levels[j].span_precision;
    EXPECT_LE(proj, 2.0 * estimate + 1e-12) << "level " << j;
    EXPECT_LE(estimate, 2.0 * eps) << "level " << j;
    std::printf("level %d: n %lld -> %lld, projection error %.3e, estimate %.3e\n", j,
                static_cast<long long>(t.dim(j)), static_cast<long long>(t.dim(j + 1)), proj,
                estimate);
  }
}

TEST(LocalizedTree, OneAndTwoThreadsGiveTheSameBits) {
  const LocalizedTree a = small_tree(1);
  const LocalizedTree b = small_tree(2);
  ASSERT_EQ(a.levels(), b.levels());
  auto same = [](const SparseMatrixD& x, const SparseMatrixD& y) {
    return x.rows() == y.rows() && x.cols() == y.cols() && x.nonZeros() == y.nonZeros() &&
           std::equal(x.valuePtr(), x.valuePtr() + x.nonZeros(), y.valuePtr()) &&
           std::equal(x.innerIndexPtr(), x.innerIndexPtr() + x.nonZeros(), y.innerIndexPtr());
  };
  for (int j = 0; j <= a.levels(); ++j) {
    EXPECT_EQ(a.anchors(j), b.anchors(j));
    EXPECT_TRUE(same(a.operator_at(j), b.operator_at(j))) << "R level " << j;
    EXPECT_TRUE(same(a.gram(j), b.gram(j))) << "G level " << j;
    EXPECT_TRUE(same(a.scaling_functions(j), b.scaling_functions(j))) << "Phi level " << j;
    if (j < a.levels()) {
      EXPECT_TRUE(same(a.basis_change(j), b.basis_change(j))) << "C level " << j;
      EXPECT_TRUE(same(a.interpolation(j), b.interpolation(j))) << "X level " << j;
    }
  }
}

void expect_input_error(const std::function<void()>& f, const std::string& needle) {
  try {
    f();
    ADD_FAILURE() << "no InputError; expected one naming " << needle;
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(LocalizedTree, BadInputNamesTheField) {
  const TransitionMatrix& P = small_chain().chain.P;
  TransitionMatrix bad = P;
  bad.coeffRef(3, bad.innerIndexPtr()[bad.outerIndexPtr()[3]]) += 0.5;
  expect_input_error([&] { LocalizedTree::build(bad, LocalizedTreeOptions{}); }, "row 3 sums");
  auto with = [&](auto set, const std::string& field) {
    LocalizedTreeOptions o;
    set(o);
    expect_input_error([&] { LocalizedTree::build(P, o); }, field);
  };
  with([](LocalizedTreeOptions& o) { o.precision = 1e-9; }, "precision");
  with([](LocalizedTreeOptions& o) { o.max_levels = 0; }, "max_levels");
  with([](LocalizedTreeOptions& o) { o.stop_dim = 0; }, "stop_dim");
  with([](LocalizedTreeOptions& o) { o.operator_drop = 0.5; }, "operator_drop");
  with([](LocalizedTreeOptions& o) { o.basis_drop = 0.1; }, "basis_drop");
  with([](LocalizedTreeOptions& o) { o.identity_ratio = 0; }, "identity_ratio");
  with([](LocalizedTreeOptions& o) { o.leaf_size = 2; }, "leaf_size");
  with([](LocalizedTreeOptions& o) { o.merge_candidates = 0; }, "merge_candidates");
  with([](LocalizedTreeOptions& o) { o.threads = -1; }, "threads");
  const Eigen::MatrixXd wrong = Eigen::MatrixXd::Zero(3, 2);
  expect_input_error([&] { LocalizedTree::build(P, LocalizedTreeOptions{}, &wrong); },
                     "coordinates");
  const LocalizedTree t = small_tree();
  expect_input_error([&] { t.basis_change(t.levels()); }, "basis_change");
  expect_input_error([&] { t.dim(-1); }, "dim");
}

// The Galerkin (Rayleigh–Ritz) plan on level j: (Φᵀ Q P Φ) w = λ (ΦᵀΦ) w, solved densely after
// orthonormalizing Φ by a thin QR (Φ = U R, columns of U kept for R's diagonal ≥ 1e-10 max):
// (Uᵀ Q P U) y = λ y, Perron vector by inverse iteration at σ = 1; ẑ = U y, positive-oriented.
struct GalerkinPlan {
  double lambda = 0;
  Eigen::VectorXd z;
  std::int64_t nonpositive = 0;
};

GalerkinPlan galerkin_plan(const SparseMatrixD& Phi, const TransitionMatrix& P,
                           const Eigen::VectorXd& weights) {
  const Eigen::MatrixXd phi(Phi);
  const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(phi);
  const Eigen::Index r = qr.rank();
  const Eigen::MatrixXd U =
      Eigen::MatrixXd(qr.householderQ()) * Eigen::MatrixXd::Identity(phi.rows(), r);
  const Eigen::MatrixXd PU = Eigen::SparseMatrix<double>(P) * U;
  const Eigen::MatrixXd B = U.transpose() * (weights.asDiagonal() * PU);
  const Eigen::PartialPivLU<Eigen::MatrixXd> lu(B - Eigen::MatrixXd::Identity(r, r));
  Eigen::VectorXd y = Eigen::VectorXd::Ones(r);
  for (int it = 0; it < 300; ++it) y = lu.solve(y).normalized();
  GalerkinPlan out;
  out.lambda = y.dot(B * y);
  out.z = U * y;
  if (out.z.sum() < 0) out.z = -out.z;
  out.z /= out.z.maxCoeff();
  for (Eigen::Index i = 0; i < out.z.size(); ++i) out.nonpositive += out.z[i] <= 0 ? 1 : 0;
  return out;
}

// Issue 13's accuracy targets on the paper's depth-2 task: at every level with ≥ 30 bases, RMS v
// error ≤ 1.2 × the orthonormal tree's at its level with the nearest number of bases (the
// regression reference), no nonpositive ẑ; the room level's median concentration ≥ 0.8 and
// in-span ≥ 0.9.
TEST(LocalizedTree, FractalDepth2PlansAsWellAsTheOrthonormalTree) {
#ifdef DWPLAN_SANITIZED_BUILD
  GTEST_SKIP() << "the depth-2 task is too slow under ASan/UBSan; checked in Release";
#endif
  const std::unique_ptr<FractalTask> f = make_fractal_task(2);
  std::ifstream in(std::string(DWPLAN_SOURCE_DIR) + "/datasets/regression/fractal_depth2.json");
  ASSERT_TRUE(in) << "datasets/regression/fractal_depth2.json";
  const nlohmann::json ref = nlohmann::json::parse(in);
  const Eigen::MatrixXd coords = f->chain.states;
  const LocalizedTree t = LocalizedTree::build(f->chain.P, LocalizedTreeOptions{}, &coords);
  Eigen::VectorXd v = f->exact.z;
  v = -(v / v.maxCoeff()).array().log();
  for (int j = 0; j <= t.levels(); ++j) {
    if (t.dim(j) < 30) break;
    const GalerkinPlan plan = galerkin_plan(t.scaling_functions(j), f->chain.P, f->weights);
    EXPECT_EQ(plan.nonpositive, 0) << "level " << j << " (" << t.dim(j) << " bases)";
    if (plan.nonpositive > 0) continue;
    const Eigen::VectorXd v_hat = -plan.z.array().log();
    const double rms = value_errors(v, v_hat).rms;
    double best = 0;
    std::int64_t best_dim = -1;
    for (const auto& l : ref["levels"]) {
      const std::int64_t d = l["dim"].get<std::int64_t>();
      if (best_dim < 0 || std::abs(d - t.dim(j)) < std::abs(best_dim - t.dim(j))) {
        best_dim = d;
        best = l["rms_v_error"].get<double>();
      }
    }
    EXPECT_LE(rms, 1.2 * best + 1e-3) << "level " << j << " (" << t.dim(j) << " bases)";
    std::printf(
        "level %2d: %4lld bases, RMS v error %.4f (orthonormal %.4f at %lld bases), "
        "cond(G) %.1e\n",
        j, static_cast<long long>(t.dim(j)), rms, best, static_cast<long long>(best_dim),
        t.summary().levels[j].gram_condition);
  }
  const Eigen::VectorXd pi = stationary_distribution(f->chain.P);
  int room = -1;
  for (int j = 0; j <= t.levels() && room < 0; ++j)
    if (t.dim(j) <= 2 * f->world.room_count()) room = j;
  ASSERT_GE(room, 0);
  const LocalizationReport rooms = localization(t.scaling_functions(room), f->world.room, pi);
  EXPECT_GE(rooms.median_concentration, 0.8) << "room level " << room;
  EXPECT_GE(rooms.in_span, 0.9) << "room level " << room;
  std::printf("room level %d (%lld functions): concentration %.3f, in-span %.3f\n", room,
              static_cast<long long>(t.dim(room)), rooms.median_concentration, rooms.in_span);
}

}  // namespace
}  // namespace dwplan
