// Issue 15: the Galerkin pencil on a two-factor Kronecker chain with localized axis trees
// (kronecker_galerkin_planner.hpp). Every level's pencil against the explicit Kronecker products
// Φᵀ Q P Φ and Φᵀ Φ, every level's eigenvalue against a dense generalized eigensolve of them,
// level 0 against the full-resolution solve, thread independence and input errors. Small axis
// grids (7 × 5 and 8 × 4 states, 1,120 product states).
#include <gtest/gtest.h>

#include <unsupported/Eigen/KroneckerProduct>

#include <Eigen/Dense>

#include <algorithm>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "dwplan/quadrotor/kronecker.hpp"
#include "dwplan/quadrotor/kronecker_galerkin_planner.hpp"
#include "dwplan/quadrotor/reduced_quadrotor.hpp"
#include "dwplan/tree/localized_tree.hpp"
#include "kronecker_test_inputs.hpp"

namespace dwplan {
namespace {

using test::expect_input_error;

// The contraction against the explicit product (a different summation order).
constexpr double kContractionTol = 1e-12;
// Eigenvalues of the planner's levels against the explicit dense generalized eigensolve.
constexpr double kEigenTol = 1e-8;

struct Axis {
  ReducedAxis axis;
  LocalizedTree tree;
};

struct Axes2 {
  Axis x, y;
};

const Axes2& small_axes() {
  static const Axes2 axes = [] {
    auto build = [](QuadrotorAxis a, int positions, int velocities) {
      ReducedAxisOptions o;
      o.positions = positions;
      o.velocities = velocities;
      o.chain.threads = 2;
      o.tree.threads = 2;
      Axis out{build_reduced_axis(a, o), {}};
      LocalizedTreeOptions lo;
      lo.threads = 2;
      const Eigen::MatrixXd coordinates = out.axis.chain.states;
      out.tree = LocalizedTree::build(out.axis.chain.P, lo, &coordinates);
      return out;
    };
    return Axes2{build(QuadrotorAxis::x, 7, 5), build(QuadrotorAxis::y, 8, 4)};
  }();
  return axes;
}

std::vector<LocalizedKroneckerSubspace> subspaces(const Axes2& a) {
  return {{a.x.axis.chain.P, a.x.tree}, {a.y.axis.chain.P, a.y.tree}};
}

int common_levels(const Axes2& a) { return std::min(a.x.tree.levels(), a.y.tree.levels()); }

// A non-separable cost: goal disk, obstacle disk (positions), velocity penalty.
Task obstacle_task(const Axes2& a) {
  const StateSet s = kronecker_states({a.x.axis.chain.states, a.y.axis.chain.states});
  Task task;
  task.h = ReducedAxisOptions::default_chain().h;
  task.q.resize(s.rows());
  for (Eigen::Index n = 0; n < s.rows(); ++n) {
    const double x = s(n, 0), y = s(n, 2);
    const bool goal = (x - 1.2) * (x - 1.2) + (y - 1.2) * (y - 1.2) < 0.7;
    const bool obstacle = x * x + y * y < 0.6;
    task.q[n] = (goal ? 0.5 : 2.0) + (obstacle ? 20.0 : 0.0) +
                0.3 * (s(n, 1) * s(n, 1) + s(n, 3) * s(n, 3));
  }
  return task;
}

double relative_error(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).norm() / std::max(b.norm(), std::numeric_limits<double>::min());
}

// Φ_j = Φ^(x)_j ⊗ Φ^(y)_j, dense.
Eigen::MatrixXd explicit_basis(const Axes2& a, int j) {
  return Eigen::kroneckerProduct(Eigen::MatrixXd(a.x.tree.scaling_functions(j)),
                                 Eigen::MatrixXd(a.y.tree.scaling_functions(j)));
}

// The top eigenvalue (largest real part) of the pencil (M, G), G SPD, densely.
double explicit_top_eigenvalue(const Eigen::MatrixXd& M, const Eigen::MatrixXd& G) {
  const Eigen::EigenSolver<Eigen::MatrixXd> es(Eigen::MatrixXd(G.llt().solve(M)), false);
  double top = -std::numeric_limits<double>::infinity();
  for (Eigen::Index i = 0; i < es.eigenvalues().size(); ++i)
    top = std::max(top, es.eigenvalues()[i].real());
  return top;
}

TEST(KroneckerGalerkin, PencilMatchesExplicitKroneckerProducts) {
  const Axes2& a = small_axes();
  const Eigen::VectorXd w = obstacle_task(a).weights();
  const TransitionMatrix P =
      kronecker_matrix({KroneckerFactor(a.x.axis.chain.P), KroneckerFactor(a.y.axis.chain.P)});
  ASSERT_GE(common_levels(a), 3);
  for (int j = 0; j <= common_levels(a); ++j) {
    const Eigen::MatrixXd Phi = explicit_basis(a, j);
    const Eigen::MatrixXd PPhi = P * Phi;
    const Eigen::MatrixXd M = Phi.transpose() * (w.asDiagonal() * PPhi);
    const Eigen::MatrixXd G = Phi.transpose() * Phi;
    const KroneckerGalerkinPencil pencil = kronecker_galerkin_pencil(subspaces(a), w, j, 2);
    EXPECT_LE(relative_error(pencil.M, M), kContractionTol) << "level " << j;
    EXPECT_LE(relative_error(pencil.G, G), kContractionTol) << "level " << j;
  }
}

TEST(KroneckerGalerkin, EveryLevelSolvesTheExplicitGeneralizedEigenproblem) {
  const Axes2& a = small_axes();
  const Task task = obstacle_task(a);
  const Eigen::VectorXd w = task.weights();
  const TransitionMatrix P =
      kronecker_matrix({KroneckerFactor(a.x.axis.chain.P), KroneckerFactor(a.y.axis.chain.P)});
  KroneckerGalerkinOptions o;
  o.level = 0;
  o.gram_cutoff = 0;  // no truncation: the pencil of the whole span
  o.threads = 2;
  const PlanResult plan = plan_kronecker_galerkin(subspaces(a), task, o);
  ASSERT_EQ(plan.levels.size(), static_cast<std::size_t>(common_levels(a) + 1));
  EXPECT_EQ(plan.status, EigenStatus::converged) << plan.message;
  bool saw_dense = false, saw_iterative = false;
  for (const PlannerLevel& lv : plan.levels) {
    // Levels with Φ_j = I (here 0–2, 1,120 bases) are the full-resolution problem, checked by
    // LevelZeroIsTheFullResolutionSolve; levels 3 (992 bases, Arnoldi) to 6 (90, dense) are
    // whitened pencils.
    if (lv.method.find("whitened") == std::string::npos) continue;
    const Eigen::MatrixXd Phi = explicit_basis(a, lv.level);
    const Eigen::MatrixXd PPhi = P * Phi;
    const Eigen::MatrixXd M = Phi.transpose() * (w.asDiagonal() * PPhi);
    const Eigen::MatrixXd G = Phi.transpose() * Phi;
    const double top = explicit_top_eigenvalue(M, G);
    EXPECT_NEAR(lv.lambda, top, kEigenTol * top)
        << "level " << lv.level << " (" << lv.method << ")";
    // w_j is the pencil's eigenvector in the level's own coordinates.
    ASSERT_EQ(lv.w.size(), M.rows());
    const Eigen::VectorXd gw = G * lv.w;
    EXPECT_LE((M * lv.w - top * gw).norm() / gw.norm(), 1e-6) << "level " << lv.level;
    saw_dense = saw_dense || lv.method == "dense/whitened";
    saw_iterative = saw_iterative || lv.method == "arnoldi/whitened";
  }
  EXPECT_TRUE(saw_dense);
  EXPECT_TRUE(saw_iterative);
}

TEST(KroneckerGalerkin, LevelZeroIsTheFullResolutionSolve) {
  const Axes2& a = small_axes();
  const Task task = obstacle_task(a);
  const Eigen::MatrixXd QP = task.weights().asDiagonal() *
                             Eigen::MatrixXd(kronecker_matrix({KroneckerFactor(a.x.axis.chain.P),
                                                               KroneckerFactor(a.y.axis.chain.P)}));
  const Eigen::EigenSolver<Eigen::MatrixXd> es(QP);
  Eigen::Index top = 0;
  for (Eigen::Index i = 1; i < es.eigenvalues().size(); ++i)
    if (es.eigenvalues()[i].real() > es.eigenvalues()[top].real()) top = i;
  const double lambda = es.eigenvalues()[top].real();
  Eigen::VectorXd z = es.eigenvectors().col(top).real();
  z /= z.sum() < 0 ? -z.maxCoeff() : z.maxCoeff();
  z /= z.maxCoeff();
  for (int coarsest : {0, -1}) {
    KroneckerGalerkinOptions o;
    o.level = 0;
    o.coarsest = coarsest;
    o.threads = 2;
    const PlanResult plan = plan_kronecker_galerkin(subspaces(a), task, o);
    EXPECT_EQ(plan.status, EigenStatus::converged) << plan.message;
    EXPECT_NEAR(plan.lambda, lambda, 1e-10 * lambda) << "coarsest " << coarsest;
    ASSERT_EQ(plan.z.size(), z.size());
    EXPECT_LE((plan.z - z).cwiseAbs().maxCoeff(), 1e-7) << "coarsest " << coarsest;
  }
}

TEST(KroneckerGalerkin, OneAndTwoThreadsGiveTheSameBits) {
  const Axes2& a = small_axes();
  const Task task = obstacle_task(a);
  for (int level : {0, 3}) {  // unit (matrix-free) and whitened (contraction, Arnoldi)
    KroneckerGalerkinOptions o;
    o.level = level;
    o.threads = 1;
    const PlanResult one = plan_kronecker_galerkin(subspaces(a), task, o);
    o.threads = 2;
    const PlanResult two = plan_kronecker_galerkin(subspaces(a), task, o);
    ASSERT_EQ(one.z.size(), two.z.size());
    EXPECT_EQ(std::memcmp(one.z.data(), two.z.data(), sizeof(double) * one.z.size()), 0)
        << "level " << level;
    EXPECT_EQ(std::memcmp(&one.lambda, &two.lambda, sizeof(double)), 0) << "level " << level;
  }
}

TEST(KroneckerGalerkin, InputErrorsNameTheField) {
  const Axes2& a = small_axes();
  const Task task = obstacle_task(a);
  KroneckerGalerkinOptions o;
  o.gram_cutoff = 1;
  expect_input_error([&] { plan_kronecker_galerkin(subspaces(a), task, o); }, "gram_cutoff");
  o = KroneckerGalerkinOptions();
  o.level = common_levels(a) + 1;
  expect_input_error([&] { plan_kronecker_galerkin(subspaces(a), task, o); }, "level");
  expect_input_error(
      [&] {
        plan_kronecker_galerkin({{a.x.axis.chain.P, a.x.tree}}, task, KroneckerGalerkinOptions());
      },
      "1 subspaces");
  expect_input_error(
      [&] {
        plan_kronecker_galerkin({{a.x.axis.chain.P, a.y.tree}, {a.y.axis.chain.P, a.y.tree}}, task,
                                KroneckerGalerkinOptions());
      },
      "the tree has");
}

}  // namespace
}  // namespace dwplan
