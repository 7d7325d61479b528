#include "dwplan/planning/planning_metrics.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "dwplan/error.hpp"
#include "dwplan/planning/task.hpp"
#include "planning_test_chains.hpp"

namespace dwplan {
namespace {

constexpr double kTight = 1e-12;

TEST(PlanningMetrics, ValueErrorsRemoveTheBestConstantOffset) {
  Eigen::VectorXd v(4), vh(4);
  v << 0, 1, 2, 3;
  vh = v.array() + 5.0;
  ValueErrors e = value_errors(v, vh);
  EXPECT_NEAR(e.rms, 0, kTight);
  EXPECT_NEAR(e.max, 0, kTight);
  EXPECT_NEAR(e.offset, -5.0, kTight);
  EXPECT_EQ(e.states, 4);
  vh << 1, 1, 2, 2;  // d = (−1, 0, 0, 1): offset 0, rms sqrt(1/2), max 1
  e = value_errors(v, vh);
  EXPECT_NEAR(e.offset, 0, kTight);
  EXPECT_NEAR(e.rms, std::sqrt(0.5), kTight);
  EXPECT_NEAR(e.max, 1.0, kTight);
  e = value_errors(v, vh, {0, 1, 1, 0});
  EXPECT_EQ(e.states, 2);
  EXPECT_NEAR(e.rms, 0, kTight);
  EXPECT_THROW(value_errors(v, vh, {0, 0, 0, 0}), InputError);
  EXPECT_THROW(value_errors(v, Eigen::VectorXd::Zero(3)), InputError);
}

TEST(PlanningMetrics, EigenvalueRelativeError) {
  EXPECT_NEAR(eigenvalue_relative_error(0.5, 0.55), 0.1, kTight);
  EXPECT_THROW(eigenvalue_relative_error(0.0, 1.0), InputError);
}

// Brute force KL from z directly (no log-domain tricks).
double brute_force_kl(const TransitionMatrix& P, const Eigen::VectorXd& z,
                      const Eigen::VectorXd& zh) {
  const Eigen::MatrixXd D(P);
  double total = 0;
  for (Eigen::Index x = 0; x < D.rows(); ++x) {
    const Eigen::VectorXd pi = D.row(x).transpose().cwiseProduct(z) / D.row(x).dot(z);
    const Eigen::VectorXd pih = D.row(x).transpose().cwiseProduct(zh) / D.row(x).dot(zh);
    for (Eigen::Index m = 0; m < D.cols(); ++m)
      if (pi[m] > 0) total += pi[m] * std::log(pi[m] / pih[m]);
  }
  return total / static_cast<double>(D.rows());
}

TEST(PlanningMetrics, PolicyKlMatchesBruteForceAndIsShiftInvariant) {
  const int n = 50;
  const TransitionMatrix P = testing::random_chain(n, 4, 3);
  const Eigen::VectorXd v = testing::random_cost(n, 4) * 3.0;
  const Eigen::VectorXd vh = v + 0.3 * testing::random_cost(n, 5);
  const Eigen::VectorXd z = (-v.array()).exp(), zh = (-vh.array()).exp();
  const double kl = mean_policy_kl(P, v, vh, 1);
  EXPECT_GT(kl, 0);
  EXPECT_NEAR(kl, brute_force_kl(P, z, zh), 1e-12);
  EXPECT_NEAR(mean_policy_kl(P, v, v, 1), 0.0, kTight);
  // v is defined up to a constant, and so is the policy.
  EXPECT_NEAR(mean_policy_kl(P, v, (vh.array() + 100.0).matrix(), 1), kl, 1e-12);
  // Huge values do not underflow in the log domain.
  EXPECT_NEAR(mean_policy_kl(P, (v.array() + 1e4).matrix(), vh, 1), kl, 1e-9);
  EXPECT_EQ(mean_policy_kl(P, v, vh, 1), mean_policy_kl(P, v, vh, 2));
}

TEST(PlanningMetrics, AccuracyReportCombinesTheFigures) {
  const int n = 30;
  const TransitionMatrix P = testing::random_chain(n, 3, 9);
  const Eigen::VectorXd v = testing::random_cost(n, 1);
  const AccuracyReport rep = accuracy_report(P, 0.9, v, 0.9, v, 1);
  EXPECT_EQ(rep.value.rms, 0);
  EXPECT_EQ(rep.lambda_relative_error, 0);
  EXPECT_NEAR(rep.mean_kl, 0, kTight);
}

TEST(Task, WeightsAndValues) {
  Task task{Eigen::Vector3d(0.0, 1.0, 2.0), 0.5};
  task.validate(3);
  const Eigen::VectorXd w = task.weights();
  EXPECT_DOUBLE_EQ(w[0], 1.0);
  EXPECT_DOUBLE_EQ(w[2], std::exp(-1.0));
  EXPECT_THROW(task.validate(4), InputError);
  const Eigen::VectorXd v = value_from_desirability(w);
  EXPECT_NEAR(v[1], 0.5, kTight);
  EXPECT_NEAR(average_cost(std::exp(-0.5 * 0.7), 0.5), 0.7, kTight);
  Task huge{Eigen::Vector3d(0.0, 1e6, 0.0), 0.01};
  EXPECT_THROW(huge.validate(3), InputError);
}

}  // namespace
}  // namespace dwplan
