#include "dwplan/planning/multiscale_planner.hpp"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <Eigen/Eigenvalues>

#include <cmath>
#include <vector>

#include "dwplan/error.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "dwplan/planning/planning_metrics.hpp"

namespace dwplan {
namespace {

constexpr double kPlanTolerance = 1e-10;   // planner residual per level
constexpr double kLevelZeroLambda = 1e-9;  // |λ̂_0 − λ| / λ: level 0 is the full problem
constexpr double kLevelZeroRmsV = 1e-6;    // RMS v error at level 0

// A Gaussian random walk on an n × n grid of the unit square (P_nm ∝ exp(−d²/2σ²), d ≤ 3σ).
struct GridChain {
  Eigen::MatrixXd X;
  TransitionMatrix P;
};

GridChain grid_chain(int n, double sigma) {
  GridChain c;
  c.X.resize(n * n, 2);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) c.X.row(i * n + j) << double(i) / (n - 1), double(j) / (n - 1);
  const Eigen::Index N = c.X.rows();
  std::vector<Eigen::Triplet<double>> trip;
  for (Eigen::Index a = 0; a < N; ++a) {
    std::vector<std::pair<Eigen::Index, double>> row;
    double sum = 0;
    for (Eigen::Index b = 0; b < N; ++b) {
      const double d2 = (c.X.row(a) - c.X.row(b)).squaredNorm();
      if (d2 > 9 * sigma * sigma) continue;
      row.emplace_back(b, std::exp(-d2 / (2 * sigma * sigma)));
      sum += row.back().second;
    }
    for (auto& [b, w] : row) trip.emplace_back(a, b, w / sum);
  }
  c.P.resize(N, N);
  c.P.setFromTriplets(trip.begin(), trip.end());
  c.P.makeCompressed();
  return c;
}

// Cheap goal disk near (0.8, 0.8), unit cost elsewhere.
Task goal_task(const Eigen::MatrixXd& X, double h) {
  Task t;
  t.h = h;
  t.q.resize(X.rows());
  for (Eigen::Index n = 0; n < X.rows(); ++n)
    t.q[n] = (X.row(n) - Eigen::RowVector2d(0.8, 0.8)).norm() < 0.15 ? 0.0 : 5.0;
  return t;
}

class PlannerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    chain_ = new GridChain(grid_chain(16, 0.06));
    TreeOptions to;
    to.precision = 1e-7;
    to.threads = 1;
    tree_ = new DiffusionWaveletTree(DiffusionWaveletTree::build(chain_->P, to, &chain_->X));
    task_ = new Task(goal_task(chain_->X, 0.1));
    const Eigen::VectorXd w = task_->weights();
    QPOperator A(chain_->P, w, 1);
    EigenOptions eo;
    eo.tolerance = 1e-13;
    reference_ = new EigenResult(shift_invert(A, eo));
  }
  static void TearDownTestSuite() {
    delete chain_;
    delete tree_;
    delete task_;
    delete reference_;
  }
  static PlannerOptions options() {
    PlannerOptions o;
    o.tolerance = kPlanTolerance;
    o.dense_max_size = 30;  // exercise both the dense and the iterative levels
    o.threads = 1;
    return o;
  }
  static GridChain* chain_;
  static DiffusionWaveletTree* tree_;
  static Task* task_;
  static EigenResult* reference_;
};
GridChain* PlannerTest::chain_ = nullptr;
DiffusionWaveletTree* PlannerTest::tree_ = nullptr;
Task* PlannerTest::task_ = nullptr;
EigenResult* PlannerTest::reference_ = nullptr;

TEST_F(PlannerTest, TreeHasSeveralLevels) {
  ASSERT_TRUE(reference_->ok()) << reference_->message;
  ASSERT_GE(tree_->levels(), 3);
  EXPECT_LT(tree_->dim(tree_->levels()), tree_->dim(0) / 4);
}

TEST_F(PlannerTest, LevelZeroReproducesTheFullResolutionSolution) {
  const PlanResult plan = plan_multiscale(*tree_, chain_->P, *task_, options());
  ASSERT_EQ(plan.status, EigenStatus::converged) << plan.message;
  EXPECT_EQ(plan.levels.size(), static_cast<std::size_t>(tree_->levels() + 1));
  EXPECT_LE(eigenvalue_relative_error(reference_->lambda, plan.lambda), kLevelZeroLambda);
  const ValueErrors e = value_errors(value_from_desirability(reference_->z), plan.v);
  EXPECT_LE(e.rms, kLevelZeroRmsV);
  EXPECT_EQ(plan.nonpositive, 0);
  EXPECT_TRUE(plan.v.allFinite());
  EXPECT_DOUBLE_EQ(plan.z.maxCoeff(), 1.0);
  for (const PlannerLevel& lv : plan.levels) {
    SCOPED_TRACE(lv.level);
    EXPECT_EQ(lv.dim, tree_->dim(lv.level));
    EXPECT_EQ(lv.status, EigenStatus::converged) << lv.message;
    EXPECT_LE(lv.residual, std::max(kPlanTolerance, 1e-12));
    EXPECT_EQ(lv.method, lv.dim <= 30 ? "dense" : "power");
  }
}

TEST_F(PlannerTest, CompressedEigenvaluesMatchDirectGalerkinProjection) {
  // λ̂_j from the recursion M_{j+1} = [Φ_{j+1}]ᵀ M_j [Φ_{j+1}] must equal the top eigenvalue of
  // Φ_jᵀ Q P Φ_j formed directly from the unpacked basis (dense brute force, small chain).
  PlannerOptions o = options();
  o.level = 1;
  const PlanResult plan = plan_multiscale(*tree_, chain_->P, *task_, o);
  ASSERT_EQ(plan.status, EigenStatus::converged) << plan.message;
  const Eigen::MatrixXd QP = task_->weights().asDiagonal() * Eigen::MatrixXd(chain_->P);
  for (const PlannerLevel& lv : plan.levels) {
    const Eigen::MatrixXd phi(tree_->scaling_functions(lv.level));
    const Eigen::MatrixXd Mj = phi.transpose() * QP * phi;
    Eigen::EigenSolver<Eigen::MatrixXd> es(Mj);
    double top = -1e300;
    for (Eigen::Index i = 0; i < es.eigenvalues().size(); ++i)
      top = std::max(top, es.eigenvalues()[i].real());
    EXPECT_NEAR(lv.lambda, top, 1e-9) << "level " << lv.level;
    // And λ̂_j ≤ λ up to the approximation: compressed problems see less of the state space.
    EXPECT_LE(eigenvalue_relative_error(reference_->lambda, lv.lambda), 0.5);
  }
}

TEST_F(PlannerTest, WarmStartsNeedFewerIterationsThanColdStarts) {
  PlannerOptions o = options();
  o.cold_start_reference = true;
  const PlanResult plan = plan_multiscale(*tree_, chain_->P, *task_, o);
  ASSERT_EQ(plan.status, EigenStatus::converged) << plan.message;
  std::int64_t warm = 0, cold = 0;
  for (const PlannerLevel& lv : plan.levels) {
    if (lv.method == "dense") {
      EXPECT_EQ(lv.cold_iterations, -1);
      continue;
    }
    EXPECT_EQ(lv.cold_status, EigenStatus::converged);
    warm += lv.iterations;
    cold += lv.cold_iterations;
  }
  ASSERT_GT(cold, 0);
  EXPECT_LT(warm, cold);
  EXPECT_EQ(plan.total_cold_matvecs, cold);
}

TEST_F(PlannerTest, ArnoldiLevelsAgreeWithPowerLevels) {
  PlannerOptions o = options();
  o.solver = LevelSolver::arnoldi;
  const PlanResult a = plan_multiscale(*tree_, chain_->P, *task_, o);
  const PlanResult p = plan_multiscale(*tree_, chain_->P, *task_, options());
  ASSERT_EQ(a.status, EigenStatus::converged) << a.message;
  EXPECT_NEAR(a.lambda, p.lambda, 1e-9);
  EXPECT_LE(value_errors(a.v, p.v).rms, 1e-6);
}

TEST_F(PlannerTest, AccuracyTableCoversEveryLevel) {
  PlannerOptions o = options();
  const PlanResult plan = plan_multiscale(*tree_, chain_->P, *task_, o);
  const std::vector<LevelAccuracy> table =
      plan_accuracy(*tree_, chain_->P, plan, reference_->lambda, reference_->z, o.z_floor, 1);
  ASSERT_EQ(table.size(), plan.levels.size());
  EXPECT_LE(table[0].rms_v, kLevelZeroRmsV);
  EXPECT_LE(table[0].mean_kl, 1e-10);
  for (const LevelAccuracy& row : table) {
    EXPECT_TRUE(std::isfinite(row.rms_v) && std::isfinite(row.max_v) && std::isfinite(row.mean_kl));
    EXPECT_GE(row.max_v, row.rms_v);
    EXPECT_GE(row.mean_kl, 0);
  }
}

TEST_F(PlannerTest, OneAndTwoThreadsGiveIdenticalBits) {
  PlannerOptions o1 = options(), o2 = options();
  o2.threads = 2;
  const PlanResult a = plan_multiscale(*tree_, chain_->P, *task_, o1);
  const PlanResult b = plan_multiscale(*tree_, chain_->P, *task_, o2);
  EXPECT_EQ(a.lambda, b.lambda);
  EXPECT_TRUE((a.v.array() == b.v.array()).all());
  for (std::size_t k = 0; k < a.levels.size(); ++k)
    EXPECT_EQ(a.levels[k].iterations, b.levels[k].iterations);
}

TEST_F(PlannerTest, TinyBudgetIsReportedAndValuesStayFinite) {
  PlannerOptions o = options();
  o.dense_max_size = 0;
  o.max_iterations = 1;
  const PlanResult plan = plan_multiscale(*tree_, chain_->P, *task_, o);
  EXPECT_EQ(plan.status, EigenStatus::not_converged);
  EXPECT_FALSE(plan.message.empty());
  EXPECT_TRUE(plan.v.allFinite());
  EXPECT_GE(plan.v.minCoeff(), 0.0);
}

TEST_F(PlannerTest, BadOptionsThrow) {
  PlannerOptions o = options();
  o.level = tree_->levels() + 1;
  EXPECT_THROW(plan_multiscale(*tree_, chain_->P, *task_, o), InputError);
  o = options();
  o.coarsest = 1;
  o.level = 2;
  EXPECT_THROW(plan_multiscale(*tree_, chain_->P, *task_, o), InputError);
  o = options();
  o.z_floor = 0;
  EXPECT_THROW(plan_multiscale(*tree_, chain_->P, *task_, o), InputError);
  Task wrong = *task_;
  wrong.q.resize(3);
  EXPECT_THROW(plan_multiscale(*tree_, chain_->P, wrong, options()), InputError);
}

TEST(FloorDesirability, PolicyCountsAndBoundsTheValues) {
  Eigen::VectorXd z(5);
  z << -2.0, -1.0, 0.0, 1e-20, -1e-9;  // Σ < 0: the sign flips first, then z / 2
  const FlooredDesirability f = floor_desirability(z, 1e-6);
  EXPECT_DOUBLE_EQ(f.z.maxCoeff(), 1.0);
  EXPECT_EQ(f.nonpositive, 2);  // 0 and −1e-20 (after the flip)
  EXPECT_EQ(f.floored, 3);      // those two and the tiny positive 5e-10 < 1e-6
  EXPECT_TRUE(f.v.allFinite());
  EXPECT_LE(f.v.maxCoeff(), -std::log(1e-6) + 1e-12);
  EXPECT_GE(f.v.minCoeff(), 0.0);
  EXPECT_THROW(floor_desirability(Eigen::VectorXd::Zero(3), 1e-6), InputError);
}

}  // namespace
}  // namespace dwplan
