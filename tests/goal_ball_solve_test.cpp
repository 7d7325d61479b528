// The full-resolution solve from the goal's Dirichlet ball (dwplan/planning/goal_ball_solve.hpp),
// against the corridor's closed form and a dense eigensolve.
#include "dwplan/planning/goal_ball_solve.hpp"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstring>
#include <string>

#include "corridor_chain.hpp"
#include "dwplan/error.hpp"
#include "dwplan/planning/linear_operator.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "planning_test_chains.hpp"

namespace dwplan {
namespace {

// The corridor (symmetric P, so the Cholesky path): v up to ~470, z = e^{−470}, beyond what an
// eigensolver resolves; the solve recovers every value.
TEST(GoalBallSolve, RecoversTheCorridorsValuesFarBelowDoublePrecisionsRange) {
  const testing::Corridor c = testing::make_corridor(300);
  GoalBallOptions o;
  o.eigenvalue.initial_states = 4;
  o.eigenvalue.tolerance = 1e-12;
  const GoalBallResult g = goal_ball_solve(c.P, c.task, o);
  ASSERT_TRUE(g.converged) << g.message;
  EXPECT_STREQ(g.method, "cholmod_cholesky");
  EXPECT_EQ(g.goal_states, 1);
  EXPECT_EQ(g.unresolved, 0);
  EXPECT_LE(std::abs(g.lambda - c.lambda) / c.lambda, 1e-11);
  EXPECT_GT(c.v.maxCoeff(), 400.0);
  EXPECT_LE((g.v - c.v).cwiseAbs().maxCoeff(), 1e-8 * c.v.maxCoeff());
}

// A chain that is not in detailed balance: the LU path, against a dense eigensolve.
TEST(GoalBallSolve, MatchesADenseEigensolveOnAChainWithoutDetailedBalance) {
  const int n = 240;
  const TransitionMatrix P = testing::random_chain(n, 3, 21);
  Task task;
  task.h = 0.5;
  task.q = testing::random_cost(n, 22);  // q = 0 on the first n/10 states: the goal
  const Eigen::VectorXd w = task.weights();
  EigenOptions eo;
  eo.tolerance = 1e-13;
  const EigenResult exact = dense_eigen(Eigen::MatrixXd(qp_matrix(P, w)), eo);
  ASSERT_TRUE(exact.ok());
  Eigen::VectorXd v_exact = -exact.z.array().log().matrix();
  v_exact.array() -= v_exact.minCoeff();
  const GoalBallResult g = goal_ball_solve(P, task);
  ASSERT_TRUE(g.converged) << g.message;
  EXPECT_STREQ(g.method, "umfpack_lu");
  EXPECT_LE(std::abs(g.lambda - exact.lambda) / exact.lambda, 1e-10);
  EXPECT_LE((g.v - v_exact).cwiseAbs().maxCoeff(), 1e-7);
}

TEST(GoalBallSolve, AConstantCostHasNoGoalAndSaysSo) {
  const testing::Corridor c = testing::make_corridor(50);
  Task flat = c.task;
  flat.q.setOnes();
  const GoalBallResult g = goal_ball_solve(c.P, flat);
  EXPECT_FALSE(g.converged);
  EXPECT_EQ(g.goal_states, 0);
  EXPECT_NE(g.message.find("constant"), std::string::npos) << g.message;
  EXPECT_TRUE(g.v.allFinite());
}

TEST(GoalBallSolve, BadOptionsAreInputErrors) {
  const testing::Corridor c = testing::make_corridor(50);
  GoalBallOptions o;
  o.core_level = 0;
  EXPECT_THROW(goal_ball_solve(c.P, c.task, o), InputError);
  o = GoalBallOptions{};
  o.max_rounds = 0;
  EXPECT_THROW(goal_ball_solve(c.P, c.task, o), InputError);
  EXPECT_THROW(goal_ball_solve(c.P, c.task, GoalBallOptions{}, Eigen::VectorXd::Zero(3)),
               InputError);
}

}  // namespace
}  // namespace dwplan
