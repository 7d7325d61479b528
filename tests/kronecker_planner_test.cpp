// The multiscale planner on a THREE-factor Kronecker chain (issue 6, "Scale beyond the paper"):
// the three-factor contraction M_j = Φ_jᵀ Q (P_0 ⊗ P_1 ⊗ P_2) Φ_j against the explicit dense
// product, the separable exact check (the plan of q_0 ⊕ q_1 ⊕ q_2 is the Kronecker product of the
// three one-factor plans), level 0 against the full-resolution Arnoldi solve, thread
// independence and input errors. Small axis grids (32–36 states, 40,320 product states).
#include <gtest/gtest.h>

#include <unsupported/Eigen/KroneckerProduct>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "dwplan/error.hpp"
#include "dwplan/planning/multiscale_planner.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "dwplan/quadrotor/kronecker.hpp"
#include "dwplan/quadrotor/kronecker_planner.hpp"
#include "dwplan/quadrotor/reduced_quadrotor.hpp"
#include "kronecker_test_inputs.hpp"

namespace dwplan {
namespace {

using test::axis_cost;
using test::random_vector;

// Agreement of the contraction with the explicit product (a different summation order).
constexpr double kContractionTol = 1e-12;
// The separable exact check and level 0 vs full resolution (eigen-solves to 1e-13).
constexpr double kExactTol = 1e-10;

TransitionMatrix random_stochastic(int n, int per_row, unsigned seed) {
  return test::random_sparse(n, n, per_row, seed, true);
}

SparseMatrixD random_basis(int n, int k, unsigned seed) {
  Eigen::MatrixXd b(n, k);
  const Eigen::VectorXd v = random_vector(n * k, seed);
  for (int j = 0; j < k; ++j)
    for (int i = 0; i < n; ++i) b(i, j) = std::abs(v[i + j * n]) < 0.2 ? 0.0 : v[i + j * n];
  return b.sparseView();
}

double relative_error(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).norm() / std::max(b.norm(), std::numeric_limits<double>::min());
}

// (Φ_0 ⊗ Φ_1 ⊗ Φ_2)ᵀ diag(w) (P_0 ⊗ P_1 ⊗ P_2) (Φ_0 ⊗ Φ_1 ⊗ Φ_2), formed explicitly: the dense
// N × |X| Kronecker basis and the sparse N × N chain.
Eigen::MatrixXd explicit_compressed3(const std::vector<SubspaceBasis>& s,
                                     const Eigen::VectorXd& w) {
  const Eigen::MatrixXd Phi = Eigen::kroneckerProduct(
      Eigen::kroneckerProduct(Eigen::MatrixXd(*s[0].phi), Eigen::MatrixXd(*s[1].phi)).eval(),
      Eigen::MatrixXd(*s[2].phi));
  const TransitionMatrix P = kronecker_matrix(
      {KroneckerFactor(*s[0].P), KroneckerFactor(*s[1].P), KroneckerFactor(*s[2].P)});
  const Eigen::MatrixXd PPhi = P * Phi;
  return Phi.transpose() * (w.asDiagonal() * PPhi);
}

// Three small reduced-model axes with different grids (35, 32 and 36 states; 40,320 product
// states). Per-axis level dims: x 35 35 35 31 20 9 9 9 9 …, y 32 32 32 32 28 18 10 10 4, z 36 36
// 36 36 36 17 5 3 2: |X_j| = 40,320 … 20,160 (j = 4), 2,754 (5), 450 (6), 270 (7), 72 (8).
struct Axes3 {
  ReducedAxis x, y, z;
};

const Axes3& small_axes() {
  static const Axes3 axes = [] {
    auto build = [](QuadrotorAxis a, int positions, int velocities) {
      ReducedAxisOptions o;
      o.positions = positions;
      o.velocities = velocities;
      o.chain.threads = 2;
      o.tree.threads = 2;
      return build_reduced_axis(a, o);
    };
    return Axes3{build(QuadrotorAxis::x, 7, 5), build(QuadrotorAxis::y, 8, 4),
                 build(QuadrotorAxis::z, 9, 4)};
  }();
  return axes;
}

std::vector<KroneckerSubspace> subspaces(const Axes3& a) {
  return {{a.x.chain.P, a.x.tree}, {a.y.chain.P, a.y.tree}, {a.z.chain.P, a.z.tree}};
}

std::vector<SubspaceBasis> level_bases(const Axes3& a, int j) {
  return {{a.x.chain.P, a.x.tree.scaling_functions(j)},
          {a.y.chain.P, a.y.tree.scaling_functions(j)},
          {a.z.chain.P, a.z.tree.scaling_functions(j)}};
}

int common_levels(const Axes3& a) {
  return std::min({a.x.tree.levels(), a.y.tree.levels(), a.z.tree.levels()});
}

// A non-separable cost on the product grid: goal ball, obstacle ball, velocity penalty.
Task obstacle_task(const Axes3& a) {
  const StateSet s = kronecker_states({a.x.chain.states, a.y.chain.states, a.z.chain.states});
  Task task;
  task.h = ReducedAxisOptions::default_chain().h;
  task.q.resize(s.rows());
  for (Eigen::Index n = 0; n < s.rows(); ++n) {
    const double x = s(n, 0), y = s(n, 2), z = s(n, 4);
    const bool goal = (x - 1.2) * (x - 1.2) + (y - 1.2) * (y - 1.2) + (z - 0.5) * (z - 0.5) < 0.7;
    const bool obstacle = x * x + y * y + z * z < 0.8;
    task.q[n] = (goal ? 0.5 : 2.0) + (obstacle ? 20.0 : 0.0) +
                0.3 * (s(n, 1) * s(n, 1) + s(n, 3) * s(n, 3) + s(n, 5) * s(n, 5));
  }
  return task;
}

// v normalized to unit norm with its largest-magnitude entry positive (eigenvector comparison).
Eigen::VectorXd normalized(const Eigen::VectorXd& v) {
  Eigen::Index k = 0;
  v.cwiseAbs().maxCoeff(&k);
  return (v[k] < 0 ? -v : v) / v.norm();
}

/// The operator applies M (a random vector, to the contraction tolerance).
void expect_applies(const LinearOperator& op, const Eigen::MatrixXd& M, unsigned seed) {
  ASSERT_EQ(op.rows(), M.rows());
  const Eigen::VectorXd x = random_vector(M.cols(), seed);
  Eigen::VectorXd y(M.rows());
  op.perform_op(x.data(), y.data());
  EXPECT_LE(relative_error(y, M * x), kContractionTol);
}

/// The separable cost q(i, k, m) = qx[i] + qy[k] + qz[m] on the product space.
Task separable_task(const Eigen::VectorXd& qx, const Eigen::VectorXd& qy, const Eigen::VectorXd& qz,
                    double h) {
  Task task;
  task.h = h;
  task.q.resize(qx.size() * qy.size() * qz.size());
  for (Eigen::Index i = 0; i < qx.size(); ++i)
    for (Eigen::Index k = 0; k < qy.size(); ++k)
      for (Eigen::Index m = 0; m < qz.size(); ++m)
        task.q[(i * qy.size() + k) * qz.size() + m] = qx[i] + qy[k] + qz[m];
  return task;
}

TEST(KroneckerPlanner3, ContractionMatchesExplicitProductOnRandomFactors) {
  const TransitionMatrix P0 = random_stochastic(9, 3, 1), P1 = random_stochastic(8, 2, 2),
                         P2 = random_stochastic(7, 3, 3);
  const SparseMatrixD F0 = random_basis(9, 5, 4), F1 = random_basis(8, 4, 5),
                      F2 = random_basis(7, 6, 6);
  const std::vector<SubspaceBasis> s = {{P0, F0}, {P1, F1}, {P2, F2}};
  // Generic (full-rank) weights: the outer expansion has rank 9, the inner ones up to 7.
  const Eigen::VectorXd w = (-0.5 * random_vector(504, 7).cwiseAbs()).array().exp();
  const Eigen::MatrixXd ref = explicit_compressed3(s, w);
  const Eigen::MatrixXd M = kronecker_compressed_matrix(s, w, 2);
  ASSERT_EQ(M.rows(), 120);
  EXPECT_LE(relative_error(M, ref), kContractionTol);
  const Eigen::MatrixXd M1 = kronecker_compressed_matrix(s, w, 1);
  EXPECT_EQ(std::memcmp(M1.data(), M.data(), sizeof(double) * M.size()), 0);
  // The expansion reproduces the weights.
  const KroneckerWeightExpansion e = kronecker_weight_expansion(w, {9, 8, 7}, 2);
  ASSERT_EQ(e.inner.size(), static_cast<std::size_t>(e.outer.alpha.cols()));
  Eigen::VectorXd back = Eigen::VectorXd::Zero(504);
  for (Eigen::Index t = 0; t < e.outer.alpha.cols(); ++t) {
    const SeparableExpansion& in = e.inner[static_cast<std::size_t>(t)];
    for (Eigen::Index u = 0; u < in.alpha.cols(); ++u)
      back += kronecker_vector({e.outer.alpha.col(t), in.alpha.col(u), in.beta.col(u)});
  }
  EXPECT_LE(relative_error(back, w), 1e-14);
  // The matrix-free operator applies the same matrix.
  expect_applies(KroneckerCompressedOperator(s, w, 2), ref, 8);
}

TEST(KroneckerPlanner3, ContractionMatchesExplicitProductWithReducedAxisTrees) {
  const Axes3& a = small_axes();
  const Task task = obstacle_task(a);
  const Eigen::VectorXd w = task.weights();
  // |X_8| = 72 (level 7, with 270 bases, would cost 3·10^9 flops here).
  for (int j : {8}) {
    const std::vector<SubspaceBasis> s = level_bases(a, j);
    const Eigen::MatrixXd ref = explicit_compressed3(s, w);
    const Eigen::MatrixXd M = kronecker_compressed_matrix(s, w, 2);
    EXPECT_LE(relative_error(M, ref), kContractionTol) << "level " << j;
  }
  // A larger level (|X_5| = 2,754) against the matrix-free operator (two Kronecker mat-vecs).
  const std::vector<SubspaceBasis> s5 = level_bases(a, 5);
  const Eigen::MatrixXd M5 = kronecker_compressed_matrix(s5, w, 2);
  ASSERT_EQ(M5.rows(), 2754);
  expect_applies(KroneckerCompressedOperator(s5, w, 2), M5, 9);
}

TEST(KroneckerPlanner3, SeparableCostPlanIsTheProductOfOneFactorPlans) {
  const Axes3& a = small_axes();
  const double h = ReducedAxisOptions::default_chain().h;
  const Eigen::VectorXd qx = axis_cost(a.x.chain.states, 0.8);
  const Eigen::VectorXd qy = axis_cost(a.y.chain.states, -0.5);
  const Eigen::VectorXd qz = axis_cost(a.z.chain.states, 0.3);
  const Task tx{qx, h}, ty{qy, h}, tz{qz, h};
  const Task task = separable_task(qx, qy, qz, h);
  const int J = common_levels(a);
  ASSERT_EQ(J, 8);
  for (int level : {5, 6}) {
    // The one-factor plans, same level and coarsest level.
    PlannerOptions po1;
    po1.level = level;
    po1.coarsest = J;
    po1.solver = LevelSolver::arnoldi;
    po1.tolerance = 1e-13;
    po1.threads = 2;
    const PlanResult px = plan_multiscale(a.x.tree, a.x.chain.P, tx, po1);
    const PlanResult py = plan_multiscale(a.y.tree, a.y.chain.P, ty, po1);
    const PlanResult pz = plan_multiscale(a.z.tree, a.z.chain.P, tz, po1);
    ASSERT_EQ(px.status, EigenStatus::converged) << px.message;
    ASSERT_EQ(py.status, EigenStatus::converged) << py.message;
    ASSERT_EQ(pz.status, EigenStatus::converged) << pz.message;
    KroneckerPlannerOptions po;
    po.level = level;
    po.solver = LevelSolver::arnoldi;
    po.tolerance = 1e-13;
    po.threads = 2;
    const PlanResult p = plan_kronecker(subspaces(a), task, po);
    ASSERT_EQ(p.status, EigenStatus::converged) << p.message;
    EXPECT_EQ(p.coarsest, J);
    EXPECT_EQ(p.levels[0].dim, a.x.tree.dim(level) * a.y.tree.dim(level) * a.z.tree.dim(level));
    EXPECT_EQ(p.levels[0].method, "arnoldi");  // explicit M_j (|X_6| = 450 > dense_max_size)
    EXPECT_NEAR(p.lambda / (px.lambda * py.lambda * pz.lambda), 1.0, kExactTol) << level;
    const Eigen::VectorXd w = kronecker_vector({px.levels[0].w, py.levels[0].w, pz.levels[0].w});
    EXPECT_LE((normalized(p.levels[0].w) - normalized(w)).cwiseAbs().maxCoeff(), kExactTol)
        << "level " << level;
  }
}

TEST(KroneckerPlanner3, SeparableLevelZeroMatchesFullResolutionArnoldi) {
  const Axes3& a = small_axes();
  const double h = ReducedAxisOptions::default_chain().h;
  const Eigen::VectorXd qx = axis_cost(a.x.chain.states, -0.6);
  const Eigen::VectorXd qy = axis_cost(a.y.chain.states, 0.4);
  const Eigen::VectorXd qz = axis_cost(a.z.chain.states, 1.0);
  const Task task = separable_task(qx, qy, qz, h);
  // Exact: the product of the per-axis dense solutions.
  EigenOptions eo;
  eo.tolerance = 1e-13;
  const EigenResult ex =
      dense_eigen(Eigen::MatrixXd(qp_matrix(a.x.chain.P, Task{qx, h}.weights())), eo);
  const EigenResult ey =
      dense_eigen(Eigen::MatrixXd(qp_matrix(a.y.chain.P, Task{qy, h}.weights())), eo);
  const EigenResult ez =
      dense_eigen(Eigen::MatrixXd(qp_matrix(a.z.chain.P, Task{qz, h}.weights())), eo);
  ASSERT_TRUE(ex.ok() && ey.ok() && ez.ok());
  const double lambda = ex.lambda * ey.lambda * ez.lambda;
  Eigen::VectorXd z = kronecker_vector({ex.z, ey.z, ez.z});
  z /= z.maxCoeff();
  // Full resolution: Arnoldi on the three-factor operator.
  const KroneckerOperator op(
      {KroneckerFactor(a.x.chain.P), KroneckerFactor(a.y.chain.P), KroneckerFactor(a.z.chain.P)},
      task.weights(), 2);
  EigenOptions full;
  full.tolerance = 1e-13;
  const EigenResult r = arnoldi_spectra(op, full);
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_NEAR(r.lambda / lambda, 1.0, kExactTol);
  // Algorithm 2 from the coarsest level down to level 0 (explicit, matrix-free and dense levels).
  KroneckerPlannerOptions po;
  po.level = 0;
  po.solver = LevelSolver::arnoldi;
  po.tolerance = 1e-13;
  po.threads = 2;
  const PlanResult p = plan_kronecker(subspaces(a), task, po);
  ASSERT_EQ(p.status, EigenStatus::converged) << p.message;
  EXPECT_EQ(p.levels[0].method, "arnoldi/kronecker");
  EXPECT_EQ(p.at(5).method, "arnoldi");  // |X_5| = 2,754: explicit M_5
  EXPECT_EQ(p.at(4).method, "arnoldi/kronecker");
  EXPECT_NEAR(p.lambda / r.lambda, 1.0, kExactTol);
  EXPECT_NEAR(p.lambda / lambda, 1.0, kExactTol);
  EXPECT_LE((p.z - r.z / r.z.maxCoeff()).cwiseAbs().maxCoeff(), kExactTol);
  EXPECT_LE((p.z - z).cwiseAbs().maxCoeff(), kExactTol);
}

TEST(KroneckerPlanner3, NonSeparablePlanIsBitIdenticalForOneAndTwoThreads) {
  const Axes3& a = small_axes();
  const Task task = obstacle_task(a);
  KroneckerPlannerOptions po;
  po.level = 4;  // |X_4| = 20,160: matrix-free; levels 5, 6 explicit; 7, 8 dense
  // Arnoldi: power iteration needs > 3,000 steps per level on this high-contrast cost.
  po.solver = LevelSolver::arnoldi;
  po.tolerance = 1e-9;
  po.threads = 2;
  const PlanResult p2 = plan_kronecker(subspaces(a), task, po);
  ASSERT_EQ(p2.status, EigenStatus::converged) << p2.message;
  ASSERT_EQ(p2.levels.size(), 5u);
  EXPECT_EQ(p2.at(4).method, "arnoldi/kronecker");
  EXPECT_EQ(p2.at(5).method, "arnoldi");
  EXPECT_EQ(p2.at(5).nnz, 2754 * 2754);
  EXPECT_EQ(p2.at(8).method, "dense");
  EXPECT_EQ(p2.z.size(), 40320);
  EXPECT_TRUE(p2.v.allFinite());
  EXPECT_GT(p2.z.minCoeff(), 0.0);
  po.threads = 1;
  const PlanResult p1 = plan_kronecker(subspaces(a), task, po);
  EXPECT_EQ(std::memcmp(p1.z.data(), p2.z.data(), sizeof(double) * p1.z.size()), 0);
  EXPECT_EQ(p1.lambda, p2.lambda);
  for (std::size_t k = 0; k < p1.levels.size(); ++k)
    EXPECT_EQ(p1.levels[k].iterations, p2.levels[k].iterations);
  // λ̂_5 is the top eigenvalue of the explicit M_5 (the compressed problem really is solved).
  const Eigen::MatrixXd M5 = kronecker_compressed_matrix(level_bases(a, 5), task.weights(), 2);
  const Eigen::VectorXd& w5 = p2.at(5).w;
  EXPECT_LE((M5 * w5 - p2.at(5).lambda * w5).norm() / w5.norm(), 1e-8);
  // The matrix-free route agrees with the explicit one (explicit_max_size = 0: levels 5 and 6
  // matrix-free too; the sweep stops at level 5).
  po.explicit_max_size = 0;
  po.level = 5;
  po.threads = 2;
  const PlanResult pm = plan_kronecker(subspaces(a), task, po);
  ASSERT_EQ(pm.status, EigenStatus::converged) << pm.message;
  EXPECT_EQ(pm.at(5).method, "arnoldi/kronecker");
  EXPECT_NEAR(pm.lambda / p2.at(5).lambda, 1.0, 1e-8);
}

TEST(KroneckerPlanner3, BadInputsThrowNamingTheProblem) {
  const Axes3& a = small_axes();
  const auto expect_error = [](auto&& f, const std::string& needle) {
    test::expect_input_error(f, needle);
  };
  const Task task = obstacle_task(a);
  KroneckerPlannerOptions po;
  po.level = 6;
  expect_error([&] { plan_kronecker({{a.x.chain.P, a.x.tree}}, task, po); }, "1 subspaces");
  std::vector<KroneckerSubspace> four = subspaces(a);
  four.emplace_back(a.x.chain.P, a.x.tree);
  expect_error([&] { plan_kronecker(four, task, po); }, "4 subspaces");
  // A tree built from another chain (y's tree has 32 states, x's chain 35).
  expect_error(
      [&] {
        plan_kronecker({{a.x.chain.P, a.y.tree}, {a.y.chain.P, a.y.tree}, {a.z.chain.P, a.z.tree}},
                       task, po);
      },
      "subspace 0: the tree has 32 states, the chain 35");
  Task small{Eigen::VectorXd::Ones(40319), 0.6};
  expect_error([&] { plan_kronecker(subspaces(a), small, po); }, "40319");
  po.level = 9;  // the common number of levels is 8
  expect_error([&] { plan_kronecker(subspaces(a), task, po); }, "KroneckerPlannerOptions.level");
  po.level = 4;
  po.coarsest = 9;
  expect_error([&] { plan_kronecker(subspaces(a), task, po); }, "KroneckerPlannerOptions.coarsest");
  // The contraction: sizes, levels above the dense limit, the expansion.
  const Eigen::VectorXd w = task.weights();
  expect_error([&] { kronecker_compressed_matrix(level_bases(a, 3), w); }, "dense limit 20000");
  std::vector<SubspaceBasis> bad = level_bases(a, 6);
  bad[2] = SubspaceBasis(a.z.chain.P, a.y.tree.scaling_functions(6));
  expect_error([&] { kronecker_compressed_matrix(bad, w); }, "subspace 2: phi is 32 x");
  expect_error(
      [&] { kronecker_compressed_matrix(level_bases(a, 6), Eigen::VectorXd(w.head(100))); },
      "100 weights");
  const KroneckerWeightExpansion e2 = kronecker_weight_expansion(w, {35, 1152});
  expect_error([&] { kronecker_compressed_matrix(level_bases(a, 6), e2); },
               "expansion is for 2 subspaces");
  expect_error([&] { kronecker_weight_expansion(w, {35, 32, 35}); }, "weights for");
  expect_error([&] { kronecker_weight_expansion(w, {40320}); }, "1 sizes");
  expect_error([&] { kronecker_basis({a.x.tree}, 2); }, "1 trees");
  expect_error([&] { kronecker_basis({a.x.tree, a.y.tree, a.z.tree}, 9); }, "level 9");
  expect_error([&] { KroneckerCompressedOperator(level_bases(a, 6), Eigen::VectorXd::Ones(3)); },
               "3 weights");
}

}  // namespace
}  // namespace dwplan
