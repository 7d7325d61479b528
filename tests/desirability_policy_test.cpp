// The nonpositive-ẑ policies of dwplan/planning/desirability_policy.hpp.
#include <gtest/gtest.h>

#include <cmath>

#include "dwplan/error.hpp"
#include "dwplan/planning/desirability_policy.hpp"
#include "dwplan/planning/linear_operator.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "planning_test_chains.hpp"

namespace dwplan {
namespace {

struct ExactProblem {
  TransitionMatrix P;
  Eigen::VectorXd weights;
  EigenResult exact;
};

ExactProblem exact_problem(int n, std::uint64_t seed) {
  ExactProblem e;
  e.P = testing::random_chain(n, 3, seed);
  Eigen::VectorXd q = testing::random_cost(n, seed + 1);
  e.weights = (-0.5 * q).array().exp();
  const QPOperator qp(e.P, e.weights);
  EigenOptions o;
  o.tolerance = 1e-13;
  e.exact = dense_eigen(Eigen::MatrixXd(qp_matrix(e.P, e.weights)), o);
  return e;
}

// With the exact λ and the exact z outside F, the Bellman equation restricted to F has the exact
// z_F as its unique solution: the completion must recover it.
TEST(BellmanCompletion, RecoversTheExactDesirabilityOnDamagedEntries) {
  const ExactProblem e = exact_problem(60, 11);
  ASSERT_TRUE(e.exact.ok());
  Eigen::VectorXd damaged = 3.0 * e.exact.z;  // any positive scale: normalized away
  const std::vector<int> bad = {0, 7, 8, 9, 31, 59};
  for (int n : bad) damaged[n] = -0.1 * (n + 1);
  const FlooredDesirability f =
      complete_desirability(e.P, e.weights, e.exact.lambda, damaged, 1e-12);
  EXPECT_EQ(f.nonpositive, static_cast<std::int64_t>(bad.size()));
  EXPECT_EQ(f.completed, static_cast<std::int64_t>(bad.size()));
  EXPECT_EQ(f.floored, 0);
  const Eigen::VectorXd z = e.exact.z / e.exact.z.maxCoeff();
  EXPECT_LE((f.z - z).cwiseAbs().maxCoeff(), 1e-10);
  EXPECT_TRUE(f.v.allFinite());
}

// The constant floor, by contrast, leaves those entries at the floor.
TEST(BellmanCompletion, ConstantFloorLeavesTheDamage) {
  const ExactProblem e = exact_problem(40, 5);
  Eigen::VectorXd damaged = e.exact.z;
  damaged[3] = -1;
  const FlooredDesirability f = apply_nonpositive_policy(NonpositivePolicy::constant_floor, e.P,
                                                         e.weights, e.exact.lambda, damaged, 1e-9);
  EXPECT_EQ(f.floored, 1);
  EXPECT_EQ(f.completed, 0);
  EXPECT_DOUBLE_EQ(f.z[3], 1e-9);
}

// An approximate λ̂ still gives positive, finite values and never more than max ẑ = 1.
TEST(BellmanCompletion, ApproximateEigenvalueStaysPositiveAndBounded) {
  const ExactProblem e = exact_problem(80, 3);
  Eigen::VectorXd damaged = e.exact.z;
  for (int n = 20; n < 40; ++n) damaged[n] = -1e-3;
  const FlooredDesirability f =
      complete_desirability(e.P, e.weights, e.exact.lambda * (1 + 1e-4), damaged, 1e-12);
  EXPECT_EQ(f.completed + f.floored, 20);
  EXPECT_GT(f.z.minCoeff(), 0.0);
  EXPECT_LE(f.z.maxCoeff(), 1.0);
  EXPECT_TRUE(f.v.allFinite());
  EXPECT_GE(f.v.minCoeff(), 0.0);
}

TEST(BellmanCompletion, RejectsBadInput) {
  const ExactProblem e = exact_problem(10, 1);
  EXPECT_THROW(
      complete_desirability(e.P, e.weights, e.exact.lambda, Eigen::VectorXd::Ones(9), 1e-12),
      InputError);
  EXPECT_THROW(complete_desirability(e.P, e.weights, -1.0, e.exact.z, 1e-12), InputError);
  EXPECT_THROW(complete_desirability(e.P, e.weights, 1.0, Eigen::VectorXd::Zero(10), 1e-12),
               InputError);
  EXPECT_THROW(parse_nonpositive_policy("clip"), InputError);
  EXPECT_EQ(parse_nonpositive_policy("constant_floor"), NonpositivePolicy::constant_floor);
}

}  // namespace
}  // namespace dwplan

namespace dwplan {
namespace {

// A region re-solved with exact boundary values and the exact λ reproduces the exact z, however
// wrong the region's entries were; the region's size counts as completed.
TEST(BellmanRegion, ExactBoundaryValuesGiveTheExactRegion) {
  const ExactProblem e = exact_problem(70, 21);
  ASSERT_TRUE(e.exact.ok());
  Eigen::VectorXd damaged = e.exact.z;
  std::vector<char> region(70, 0);
  for (int n = 10; n < 30; ++n) {
    region[n] = 1;
    damaged[n] *= 1.0 + 0.5 * std::sin(n);  // wrong but positive: not below any floor
  }
  const FlooredDesirability f =
      complete_desirability_on(e.P, e.weights, e.exact.lambda, damaged, region, 1e-12);
  EXPECT_EQ(f.completed, 20);
  EXPECT_EQ(f.floored, 0);
  const Eigen::VectorXd z = e.exact.z / e.exact.z.maxCoeff();
  EXPECT_LE((f.z - z).cwiseAbs().maxCoeff(), 1e-10);
  EXPECT_THROW(complete_desirability_on(e.P, e.weights, e.exact.lambda, damaged,
                                        std::vector<char>(3, 1), 1e-12),
               InputError);
}

}  // namespace
}  // namespace dwplan
