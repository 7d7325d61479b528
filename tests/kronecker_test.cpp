// Kronecker operators, contractions and the Kronecker multiscale planner (issue 6) against
// explicit products (Eigen's kroneckerProduct) and the separable exact solution.
#include <gtest/gtest.h>

#include <Eigen/QR>
#include <unsupported/Eigen/KroneckerProduct>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "dwplan/error.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "dwplan/quadrotor/kronecker.hpp"
#include "dwplan/quadrotor/kronecker_planner.hpp"
#include "dwplan/quadrotor/reduced_quadrotor.hpp"
#include "kronecker_test_inputs.hpp"

namespace dwplan {
namespace {

using test::axis_cost;
using test::random_sparse;
using test::random_vector;

constexpr double kEps = std::numeric_limits<double>::epsilon();

Eigen::MatrixXd random_dense(int m, int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> val(-1.0, 1.0);
  Eigen::MatrixXd A(m, n);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < m; ++i) A(i, j) = val(rng);
  return A;
}

// Orthonormal n × k columns (QR of a random matrix), sparsified by zeroing small entries, as a
// stand-in for scaling functions (orthonormality is not needed by the contraction).
SparseMatrixD random_basis(int n, int k, unsigned seed) {
  const Eigen::MatrixXd q =
      Eigen::HouseholderQR<Eigen::MatrixXd>(random_dense(n, k, seed)).householderQ() *
      Eigen::MatrixXd::Identity(n, k);
  Eigen::MatrixXd s = (q.array().abs() < 0.15).select(0.0, q);
  return s.sparseView();
}

double relative_error(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).norm() / std::max(b.norm(), std::numeric_limits<double>::min());
}

TEST(KroneckerOperator, TwoFactorsMatchEigenKroneckerProductAndVecConvention) {
  const TransitionMatrix A = random_sparse(7, 7, 3, 1, true);
  const TransitionMatrix B = random_sparse(5, 5, 2, 2, true);
  const Eigen::VectorXd x = random_vector(35, 3);
  const KroneckerOperator op({KroneckerFactor(A), KroneckerFactor(B)});
  ASSERT_EQ(op.rows(), 35);
  Eigen::VectorXd y(35);
  op.perform_op(x.data(), y.data());
  // Reference 1: Eigen's dense kroneckerProduct.
  const Eigen::MatrixXd K = Eigen::kroneckerProduct(Eigen::MatrixXd(A), Eigen::MatrixXd(B));
  const Eigen::VectorXd y_ref = K * x;
  EXPECT_LE(relative_error(y, y_ref), 8 * kEps);
  // Reference 2: vec(B X Aᵀ), X(k, i) = x[i ñ + k] column-major.
  const Eigen::Map<const Eigen::MatrixXd> X(x.data(), 5, 7);
  const Eigen::MatrixXd Y = Eigen::MatrixXd(B) * X * Eigen::MatrixXd(A).transpose();
  EXPECT_LE(relative_error(y, Eigen::Map<const Eigen::VectorXd>(Y.data(), 35)), 8 * kEps);
  // Reference 3: the explicit sparse product.
  const TransitionMatrix Ks = kronecker_matrix(op.factors());
  EXPECT_LE(relative_error(Eigen::MatrixXd(Ks), K), 0.0);
  // Entry convention: (A ⊗ B)(i ñ + k, j ñ + l) = A(i, j) B(k, l).
  EXPECT_EQ(Ks.coeff(3 * 5 + 4, 6 * 5 + 1), A.coeff(3, 6) * B.coeff(4, 1));
}

TEST(KroneckerOperator, ThreeFactorsDenseSparseAndRectangularMatchExplicitProduct) {
  // Mixed storage and rectangular shapes (as for Φ_j and Φ_jᵀ).
  const std::vector<KroneckerFactor> factors = {KroneckerFactor(random_sparse(4, 6, 3, 4, false)),
                                                KroneckerFactor(random_dense(5, 3, 5)),
                                                KroneckerFactor(random_sparse(7, 2, 1, 6, false))};
  EXPECT_EQ(kronecker_rows(factors), 4 * 5 * 7);
  EXPECT_EQ(kronecker_cols(factors), 6 * 3 * 2);
  const Eigen::MatrixXd K = Eigen::kroneckerProduct(
      Eigen::kroneckerProduct(Eigen::MatrixXd(factors[0].sparse()), factors[1].dense()).eval(),
      Eigen::MatrixXd(factors[2].sparse()));
  const Eigen::VectorXd x = random_vector(36, 7);
  EXPECT_LE(relative_error(kronecker_apply(factors, x), K * x), 16 * kEps);
  // The transposed factors give the transposed product.
  std::vector<KroneckerFactor> transposed;
  for (const KroneckerFactor& f : factors) transposed.push_back(f.transposed());
  const Eigen::VectorXd u = random_vector(140, 8);
  EXPECT_LE(relative_error(kronecker_apply(transposed, u), K.transpose() * u), 16 * kEps);
  // Shapes that shrink then grow need the second scratch vector.
  const std::vector<KroneckerFactor> odd = {KroneckerFactor(random_dense(9, 2, 9)),
                                            KroneckerFactor(random_dense(1, 8, 10)),
                                            KroneckerFactor(random_dense(3, 4, 11))};
  const Eigen::MatrixXd K2 = Eigen::kroneckerProduct(
      Eigen::kroneckerProduct(odd[0].dense(), odd[1].dense()).eval(), odd[2].dense());
  const Eigen::VectorXd x2 = random_vector(64, 12);
  EXPECT_LE(relative_error(kronecker_apply(odd, x2), K2 * x2), 16 * kEps);
}

TEST(KroneckerOperator, WeightedThreeFactorOperatorMatchesExplicitQP) {
  const TransitionMatrix A = random_sparse(6, 6, 3, 13, true);
  const TransitionMatrix B = random_sparse(4, 4, 2, 14, true);
  const TransitionMatrix C = random_sparse(5, 5, 3, 15, true);
  const Eigen::VectorXd w = random_vector(120, 16).cwiseAbs();
  const KroneckerOperator op({KroneckerFactor(A), KroneckerFactor(B), KroneckerFactor(C)}, w, 2);
  const TransitionMatrix K = kronecker_matrix(op.factors());
  const QPOperator explicit_op(K, w, 1);
  const Eigen::VectorXd x = random_vector(120, 17);
  Eigen::VectorXd y(120), y_ref(120);
  op.perform_op(x.data(), y.data());
  explicit_op.perform_op(x.data(), y_ref.data());
  EXPECT_LE(relative_error(y, y_ref), 16 * kEps);
  // Dense storage of the same factors (GEMM paths, weights fused into the last stage).
  const KroneckerOperator dense_op(
      {KroneckerFactor(Eigen::MatrixXd(A)), KroneckerFactor(Eigen::MatrixXd(B)),
       KroneckerFactor(Eigen::MatrixXd(C))},
      w, 2);
  Eigen::VectorXd yd(120);
  dense_op.perform_op(x.data(), yd.data());
  EXPECT_LE(relative_error(yd, y_ref), 16 * kEps);
}

TEST(KroneckerOperator, BitIdenticalForOneAndTwoThreads) {
  // Big enough for many tasks in every mode product.
  const TransitionMatrix A = random_sparse(120, 120, 12, 18, true);
  const TransitionMatrix B = random_sparse(90, 90, 9, 19, true);
  const TransitionMatrix C = random_sparse(30, 30, 4, 20, true);
  const Eigen::VectorXd w = random_vector(120 * 90 * 30, 21).cwiseAbs();
  const Eigen::VectorXd x = random_vector(120 * 90 * 30, 22);
  std::vector<KroneckerFactor> f = {KroneckerFactor(A), KroneckerFactor(B), KroneckerFactor(C)};
  Eigen::VectorXd y1(x.size()), y2(x.size());
  KroneckerOperator(f, w, 1).perform_op(x.data(), y1.data());
  KroneckerOperator(f, w, 2).perform_op(x.data(), y2.data());
  EXPECT_EQ(std::memcmp(y1.data(), y2.data(), sizeof(double) * x.size()), 0);
  // Two factors, dense second factor.
  f = {KroneckerFactor(A), KroneckerFactor(Eigen::MatrixXd(B))};
  const Eigen::VectorXd x2 = x.head(120 * 90);
  const Eigen::VectorXd a = kronecker_apply(f, x2, 1), b = kronecker_apply(f, x2, 2);
  EXPECT_EQ(std::memcmp(a.data(), b.data(), sizeof(double) * a.size()), 0);
}

TEST(KroneckerOperator, VectorsAndStatesFollowTheIndexConvention) {
  const Eigen::Vector3d a(1, 2, 3);
  const Eigen::Vector2d b(5, 7);
  const Eigen::VectorXd k = kronecker_vector({a, b});
  EXPECT_EQ(k.size(), 6);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 2; ++j) EXPECT_EQ(k[i * 2 + j], a[i] * b[j]);
  StateSet s1(3, 2), s2(2, 1);
  s1 << 0, 1, 2, 3, 4, 5;
  s2 << 10, 20;
  const StateSet s = kronecker_states({s1, s2});
  ASSERT_EQ(s.rows(), 6);
  ASSERT_EQ(s.cols(), 3);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 2; ++j) {
      EXPECT_EQ(s(i * 2 + j, 0), s1(i, 0));
      EXPECT_EQ(s(i * 2 + j, 1), s1(i, 1));
      EXPECT_EQ(s(i * 2 + j, 2), s2(j, 0));
    }
}

TEST(KroneckerOperator, BadInputsThrowNamingTheProblem) {
  const TransitionMatrix A = random_sparse(4, 4, 2, 23, true);
  const TransitionMatrix R = random_sparse(4, 3, 2, 24, false);
  const auto expect_error = [](auto&& f, const std::string& needle) {
    test::expect_input_error(f, needle);
  };
  expect_error([&] { KroneckerOperator({KroneckerFactor(A), KroneckerFactor(R)}); }, "square");
  expect_error([&] { KroneckerOperator({}); }, "empty");
  expect_error([&] { KroneckerOperator({KroneckerFactor(A)}, Eigen::VectorXd::Ones(5)); },
               "5 weights");
  Eigen::VectorXd w = Eigen::VectorXd::Ones(16);
  w[3] = -1;
  expect_error(
      [&] {
        KroneckerOperator({KroneckerFactor(A), KroneckerFactor(A)}, w);
      },
      "weight[3]");
  Eigen::MatrixXd bad = Eigen::MatrixXd::Ones(2, 2);
  bad(1, 0) = std::nan("");
  expect_error([&] { KroneckerFactor f(bad); }, "not finite");
  expect_error([&] { kronecker_apply({KroneckerFactor(A)}, Eigen::VectorXd::Ones(3)); },
               "3 values");
  expect_error(
      [&] {
        kronecker_matrix({KroneckerFactor(A), KroneckerFactor(A)}, 10);
      },
      "max_nonzeros");
}

// ---- Contraction M = Φᵀ Q (P̄ ⊗ P̃) Φ ----------------------------------------------------------

Eigen::MatrixXd explicit_compressed(const TransitionMatrix& Pb, const SparseMatrixD& phib,
                                    const TransitionMatrix& Pt, const SparseMatrixD& phit,
                                    const Eigen::VectorXd& w) {
  const Eigen::MatrixXd P = Eigen::kroneckerProduct(Eigen::MatrixXd(Pb), Eigen::MatrixXd(Pt));
  const Eigen::MatrixXd Phi = Eigen::kroneckerProduct(Eigen::MatrixXd(phib), Eigen::MatrixXd(phit));
  return Phi.transpose() * w.asDiagonal() * P * Phi;
}

TEST(KroneckerContraction, MatchesExplicitProductOnSmallGrids) {
  const TransitionMatrix Pb = random_sparse(13, 13, 4, 25, true);
  const TransitionMatrix Pt = random_sparse(11, 11, 3, 26, true);
  const SparseMatrixD phib = random_basis(13, 6, 27), phit = random_basis(11, 4, 28);
  // A non-separable weight: exp(−h q) with q random per product state.
  const Eigen::VectorXd w = (-0.5 * random_vector(143, 29).cwiseAbs()).array().exp();
  const Eigen::MatrixXd ref = explicit_compressed(Pb, phib, Pt, phit, w);
  const Eigen::MatrixXd M = kronecker_compressed_matrix(Pb, phib, Pt, phit, w, 2);
  ASSERT_EQ(M.rows(), 24);
  EXPECT_LE(relative_error(M, ref), 1e-12);
  // Bit-identical for 1 and 2 threads.
  const Eigen::MatrixXd M1 = kronecker_compressed_matrix(Pb, phib, Pt, phit, w, 1);
  EXPECT_EQ(std::memcmp(M1.data(), M.data(), sizeof(double) * M.size()), 0);
  // The matrix-free operator applies the same matrix.
  const KroneckerCompressedOperator op(Pb, phib, Pt, phit, w, 2);
  ASSERT_EQ(op.rows(), 24);
  const Eigen::VectorXd x = random_vector(24, 30);
  Eigen::VectorXd y(24);
  op.perform_op(x.data(), y.data());
  EXPECT_LE(relative_error(y, ref * x), 1e-12);
}

TEST(KroneckerContraction, MatchesExplicitProductWithReducedAxisTrees) {
  // Small reduced-model axes (6 × 4 grids, 576 product states) and their real trees.
  ReducedAxisOptions o;
  o.positions = 6;
  o.velocities = 4;
  o.tree.threads = 2;
  o.chain.threads = 2;
  const ReducedAxis ax = build_reduced_axis(QuadrotorAxis::x, o);
  const ReducedAxis ay = build_reduced_axis(QuadrotorAxis::y, o);
  const int levels = std::min(ax.tree.levels(), ay.tree.levels());
  ASSERT_GE(levels, 2);
  const Eigen::VectorXd w = (-0.3 * random_vector(576, 31).cwiseAbs()).array().exp();
  for (int j = 1; j <= std::min(levels, 4); ++j) {
    const SparseMatrixD& pb = ax.tree.scaling_functions(j);
    const SparseMatrixD& pt = ay.tree.scaling_functions(j);
    const Eigen::MatrixXd ref = explicit_compressed(ax.chain.P, pb, ay.chain.P, pt, w);
    const Eigen::MatrixXd M = kronecker_compressed_matrix(ax.chain.P, pb, ay.chain.P, pt, w, 2);
    EXPECT_LE(relative_error(M, ref), 1e-12) << "level " << j;
    // The Kronecker basis unpacks like the explicit Φ_j.
    const Eigen::VectorXd c = random_vector(M.rows(), 32 + j);
    const Eigen::MatrixXd Phi = Eigen::kroneckerProduct(Eigen::MatrixXd(pb), Eigen::MatrixXd(pt));
    EXPECT_LE(relative_error(kronecker_apply(kronecker_basis(ax.tree, ay.tree, j), c), Phi * c),
              1e-14)
        << "level " << j;
  }
}

TEST(KroneckerContraction, SeparableExpansionFindsTheRankAndReproducesTheWeights) {
  // Separable weights (Q̄ ⊗ Q̃): rank 1.
  const Eigen::VectorXd a = random_vector(13, 43).cwiseAbs(), b = random_vector(11, 44).cwiseAbs();
  const SeparableExpansion e1 = separable_expansion(kronecker_vector({a, b}), 13, 11);
  EXPECT_EQ(e1.alpha.cols(), 1);
  // A cost of a few coordinates: W(i, k) = f(i mod 4, k mod 3) has rank ≤ 3.
  Eigen::VectorXd w(143);
  const Eigen::MatrixXd f = random_dense(4, 3, 45).cwiseAbs();
  for (int i = 0; i < 13; ++i)
    for (int k = 0; k < 11; ++k) w[i * 11 + k] = f(i % 4, k % 3) * a[i] * b[k];
  const SeparableExpansion e3 = separable_expansion(w, 13, 11);
  EXPECT_LE(e3.alpha.cols(), 3);
  const Eigen::MatrixXd W = Eigen::Map<const RowMajorMatrixD>(w.data(), 13, 11);
  EXPECT_LE(relative_error(e3.alpha * e3.beta.transpose(), W), 1e-14);
  // The contraction with the low-rank expansion matches the explicit product.
  const TransitionMatrix Pb = random_sparse(13, 13, 4, 46, true);
  const TransitionMatrix Pt = random_sparse(11, 11, 3, 47, true);
  const SparseMatrixD phib = random_basis(13, 5, 48), phit = random_basis(11, 4, 49);
  EXPECT_LE(relative_error(kronecker_compressed_matrix(Pb, phib, Pt, phit, e3, 2),
                           explicit_compressed(Pb, phib, Pt, phit, w)),
            1e-12);
  EXPECT_THROW(separable_expansion(w, 12, 11), InputError);
}

TEST(KroneckerContraction, BadInputsThrow) {
  const TransitionMatrix Pb = random_sparse(5, 5, 2, 40, true);
  const SparseMatrixD phi = random_basis(5, 2, 41);
  EXPECT_THROW(kronecker_compressed_matrix(Pb, phi, Pb, phi, Eigen::VectorXd::Ones(24)),
               InputError);
  EXPECT_THROW(
      kronecker_compressed_matrix(Pb, random_basis(4, 2, 42), Pb, phi, Eigen::VectorXd::Ones(25)),
      InputError);
  Eigen::VectorXd w = Eigen::VectorXd::Ones(25);
  w[7] = std::numeric_limits<double>::infinity();
  EXPECT_THROW(kronecker_compressed_matrix(Pb, phi, Pb, phi, w), InputError);
}

// ---- The separable exact check -----------------------------------------------------------------

struct Axes {
  ReducedAxis x, y;
};

const Axes& paper_axes() {
  static const Axes axes = [] {
    ReducedAxisOptions o;
    o.chain.threads = 2;
    o.tree.threads = 2;
    return Axes{build_reduced_axis(QuadrotorAxis::x, o), build_reduced_axis(QuadrotorAxis::y, o)};
  }();
  return axes;
}

TEST(KroneckerPlanner, SeparableCostGivesProductSolution) {
  const Axes& a = paper_axes();
  ASSERT_EQ(a.x.chain.P.rows(), 200);
  const double h = ReducedAxisOptions::default_chain().h;
  const Eigen::VectorXd qx = axis_cost(a.x.chain.states, 0.8);
  const Eigen::VectorXd qy = axis_cost(a.y.chain.states, -0.5);
  Task tx{qx, h}, ty{qy, h};
  // Per-axis exact solutions (dense, 200 states).
  EigenOptions eo;
  eo.tolerance = 1e-13;
  const EigenResult ex = dense_eigen(Eigen::MatrixXd(qp_matrix(a.x.chain.P, tx.weights())), eo);
  const EigenResult ey = dense_eigen(Eigen::MatrixXd(qp_matrix(a.y.chain.P, ty.weights())), eo);
  ASSERT_TRUE(ex.ok()) << ex.message;
  ASSERT_TRUE(ey.ok()) << ey.message;
  const double lambda = ex.lambda * ey.lambda;
  Eigen::VectorXd z = kronecker_vector({ex.z, ey.z});
  z /= z.maxCoeff();
  // q = q̄ ⊕ q̃: Q = Q̄ ⊗ Q̃.
  Task task;
  task.h = h;
  task.q.resize(40000);
  for (int i = 0; i < 200; ++i)
    for (int k = 0; k < 200; ++k) task.q[i * 200 + k] = qx[i] + qy[k];
  // Full resolution: Arnoldi on the Kronecker operator.
  const KroneckerOperator op({KroneckerFactor(a.x.chain.P), KroneckerFactor(a.y.chain.P)},
                             task.weights(), 2);
  EigenOptions full;
  full.tolerance = 1e-13;
  const EigenResult r = arnoldi_spectra(op, full);
  ASSERT_TRUE(r.ok()) << r.message;
  constexpr double kTol = 1e-10;
  EXPECT_NEAR(r.lambda / lambda, 1.0, kTol);
  EXPECT_LE((r.z - z).cwiseAbs().maxCoeff(), kTol);
  // The level-0 Kronecker planner (Arnoldi at level 0).
  KroneckerPlannerOptions po;
  po.level = 0;
  po.coarsest = 0;
  po.solver = LevelSolver::arnoldi;
  po.tolerance = 1e-13;
  po.threads = 2;
  const PlanResult plan = plan_kronecker(a.x.chain.P, a.x.tree, a.y.chain.P, a.y.tree, task, po);
  ASSERT_EQ(plan.status, EigenStatus::converged) << plan.message;
  EXPECT_EQ(plan.levels[0].method, "arnoldi/kronecker");
  EXPECT_NEAR(plan.lambda / lambda, 1.0, kTol);
  // z has exact zeros (absorbing states) that the floor raises to z_floor = 1e-12.
  EXPECT_LE((plan.z - z).cwiseAbs().maxCoeff(), kTol);
}

TEST(KroneckerPlanner, NonSeparableMultiscalePlanIsConsistentAcrossLevelsAndThreads) {
  const Axes& a = paper_axes();
  const StateSet s = kronecker_states({a.x.chain.states, a.y.chain.states});
  ASSERT_EQ(s.rows(), 40000);
  // Goal region + a disc obstacle (high cost), not separable.
  Task task;
  task.h = ReducedAxisOptions::default_chain().h;
  task.q.resize(s.rows());
  for (Eigen::Index n = 0; n < s.rows(); ++n) {
    const double dx = s(n, 0) - 1.2, dy = s(n, 2) - 1.2;
    const double ox = s(n, 0), oy = s(n, 2);
    const bool goal = dx * dx + dy * dy < 0.3 * 0.3;
    const bool obstacle = ox * ox + oy * oy < 0.6 * 0.6;
    task.q[n] = (goal ? 0.5 : 3.0) + (obstacle ? 50.0 : 0.0) +
                0.3 * (s(n, 1) * s(n, 1) + s(n, 3) * s(n, 3));
  }
  KroneckerPlannerOptions po;
  po.level = 4;
  po.tolerance = 1e-9;
  po.threads = 2;
  const PlanResult p2 = plan_kronecker(a.x.chain.P, a.x.tree, a.y.chain.P, a.y.tree, task, po);
  ASSERT_EQ(p2.status, EigenStatus::converged) << p2.message;
  EXPECT_EQ(p2.levels[0].dim, a.x.tree.dim(4) * a.y.tree.dim(4));
  EXPECT_EQ(p2.z.size(), 40000);
  EXPECT_TRUE(p2.v.allFinite());
  po.threads = 1;
  const PlanResult p1 = plan_kronecker(a.x.chain.P, a.x.tree, a.y.chain.P, a.y.tree, task, po);
  EXPECT_EQ(std::memcmp(p1.z.data(), p2.z.data(), sizeof(double) * p1.z.size()), 0);
  EXPECT_EQ(p1.lambda, p2.lambda);
  // λ̂_4 is the top eigenvalue of the explicit M_4 (the compressed problem really is solved),
  // and the matrix-free route agrees with the explicit one.
  const Eigen::MatrixXd M4 =
      kronecker_compressed_matrix(a.x.chain.P, a.x.tree.scaling_functions(4), a.y.chain.P,
                                  a.y.tree.scaling_functions(4), task.weights(), 2);
  const Eigen::VectorXd& w = p2.levels[0].w;
  EXPECT_LE((M4 * w - p2.lambda * w).norm() / w.norm(), 1e-8);
  po.explicit_max_size = 0;
  po.coarsest = 5;
  po.threads = 2;
  const PlanResult pm = plan_kronecker(a.x.chain.P, a.x.tree, a.y.chain.P, a.y.tree, task, po);
  ASSERT_EQ(pm.status, EigenStatus::converged) << pm.message;
  EXPECT_EQ(pm.levels[0].method, "power/kronecker");
  EXPECT_NEAR(pm.lambda / p2.lambda, 1.0, 1e-8);
  // λ̂_4 approximates the full-resolution λ (Q P is not symmetric, so no Ritz bound). Measured:
  // λ̂_4 / λ = 0.815 with the paper's 1,369 level-4 bases and this high-contrast cost.
  const KroneckerOperator op({KroneckerFactor(a.x.chain.P), KroneckerFactor(a.y.chain.P)},
                             task.weights(), 2);
  EigenOptions full;
  full.tolerance = 1e-10;
  const EigenResult r = arnoldi_spectra(op, full);
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_NEAR(p2.lambda / r.lambda, 1.0, 0.25);
}

TEST(KroneckerPlanner, BadOptionsThrowNamingTheField) {
  const Axes& a = paper_axes();
  Task task{Eigen::VectorXd::Ones(40000), 0.6};
  KroneckerPlannerOptions po;
  po.level = 99;
  try {
    plan_kronecker(a.x.chain.P, a.x.tree, a.y.chain.P, a.y.tree, task, po);
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("KroneckerPlannerOptions.level"), std::string::npos);
  }
  po = KroneckerPlannerOptions();
  po.explicit_max_size = -1;
  EXPECT_THROW(plan_kronecker(a.x.chain.P, a.x.tree, a.y.chain.P, a.y.tree, task, po), InputError);
  Task small{Eigen::VectorXd::Ones(399), 0.6};
  EXPECT_THROW(plan_kronecker(a.x.chain.P, a.x.tree, a.y.chain.P, a.y.tree, small,
                              KroneckerPlannerOptions()),
               InputError);
}

}  // namespace
}  // namespace dwplan
