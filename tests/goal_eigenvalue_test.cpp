// λ from the Dirichlet problems around the goal (dwplan/planning/goal_eigenvalue.hpp), on the
// corridor whose exact λ is known in closed form (tests/corridor_chain.hpp).
#include "dwplan/planning/goal_eigenvalue.hpp"

#include <gtest/gtest.h>

#include <string>

#include "corridor_chain.hpp"
#include "dwplan/error.hpp"
#include "expect_input_error.hpp"

namespace dwplan {
namespace {

TEST(GoalEigenvalue, BallsAroundTheGoalConvergeToTheExactEigenvalueFromBelow) {
  const testing::Corridor c = testing::make_corridor(300);
  GoalEigenvalueOptions o;
  o.initial_states = 4;
  o.tolerance = 1e-12;
  const GoalEigenvalue g = goal_region_eigenvalue(c.P, c.task.weights(), {0}, o);
  EXPECT_TRUE(g.converged) << g.message;
  EXPECT_LE(std::abs(g.lambda - c.lambda) / c.lambda, 1e-11);
  EXPECT_LE(g.lambda, c.lambda * (1 + 1e-14));  // a lower bound (Perron–Frobenius)
  EXPECT_LT(g.states, 75);  // z decays geometrically: far fewer states than the corridor's 300
  EXPECT_GE(g.balls, 2);
}

TEST(GoalEigenvalue, AStartVectorGivesTheSameEigenvalue) {
  const testing::Corridor c = testing::make_corridor(300);
  GoalEigenvalueOptions o;
  o.initial_states = 4;
  o.tolerance = 1e-12;
  const Eigen::VectorXd z = (-c.v.array()).exp().matrix();  // underflows far away: allowed
  const GoalEigenvalue g = goal_region_eigenvalue(c.P, c.task.weights(), {0}, o, z);
  EXPECT_TRUE(g.converged) << g.message;
  EXPECT_LE(std::abs(g.lambda - c.lambda) / c.lambda, 1e-11);
  Eigen::VectorXd bad = z;
  bad[7] = -1;
  EXPECT_THROW(goal_region_eigenvalue(c.P, c.task.weights(), {0}, o, bad), InputError);
}

TEST(GoalEigenvalue, ASmallBallIsAStrictLowerBoundAndSaysItStoppedEarly) {
  const testing::Corridor c = testing::make_corridor(300);
  GoalEigenvalueOptions o;
  o.initial_states = 1;
  o.max_share = 2.0 / 300.0;  // 2 states
  o.min_cap = 1;
  const GoalEigenvalue g = goal_region_eigenvalue(c.P, c.task.weights(), {0}, o);
  EXPECT_FALSE(g.converged);
  EXPECT_EQ(g.states, 2);
  EXPECT_LT(g.lambda, c.lambda * (1 - 1e-4));
  EXPECT_NE(g.message.find("max_share"), std::string::npos) << g.message;
}

// A chain smaller than min_cap (default 4,096) is searched whole, whatever max_share says.
TEST(GoalEigenvalue, ASmallChainIsSearchedWhole) {
  const testing::Corridor c = testing::make_corridor(300);
  GoalEigenvalueOptions o;
  o.max_share = 0.01;
  const GoalEigenvalue g = goal_region_eigenvalue(c.P, c.task.weights(), {0}, o);
  EXPECT_TRUE(g.converged) << g.message;
  EXPECT_LE(std::abs(g.lambda - c.lambda) / c.lambda, 1e-9);
}

TEST(GoalEigenvalue, TheWholeChainGivesTheFullEigenvalue) {
  const testing::Corridor c = testing::make_corridor(40);
  GoalEigenvalueOptions o;
  o.initial_states = 40;
  o.max_share = 1;
  const GoalEigenvalue g = goal_region_eigenvalue(c.P, c.task.weights(), {0}, o);
  EXPECT_TRUE(g.converged) << g.message;
  EXPECT_EQ(g.states, 40);
  EXPECT_LE(std::abs(g.lambda - c.lambda) / c.lambda, 1e-12);
}

TEST(GoalEigenvalue, LeastValueStatesAreThoseWithinTheMargin) {
  Eigen::VectorXd v(5);
  v << 3.0, 0.5, 1.4, 1.6, 0.7;
  EXPECT_EQ(least_value_states(v, 1.0), (std::vector<Eigen::Index>{1, 2, 4}));
  EXPECT_EQ(least_value_states(v, 0.0), (std::vector<Eigen::Index>{1}));
}

TEST(GoalEigenvalue, BadInputThrowsNamingTheProblem) {
  const testing::Corridor c = testing::make_corridor(20);
  const Eigen::VectorXd w = c.task.weights();
  const auto throws_with = [](auto&& f, const char* needle) {
    testing::expect_input_error(f, needle);
  };
  throws_with([&] { goal_region_eigenvalue(c.P, w, {}); }, "no seed");
  throws_with([&] { goal_region_eigenvalue(c.P, w, {20}); }, "seed 20");
  throws_with([&] { goal_region_eigenvalue(c.P, w.head(5), {0}); }, "q_weights");
  GoalEigenvalueOptions o;
  o.max_share = 0;
  throws_with([&] { goal_region_eigenvalue(c.P, w, {0}, o); }, "max_share");
  o = {};
  o.min_cap = 0;
  throws_with([&] { goal_region_eigenvalue(c.P, w, {0}, o); }, "min_cap");
  o = {};
  o.tolerance = -1;
  throws_with([&] { goal_region_eigenvalue(c.P, w, {0}, o); }, "tolerance");
  throws_with([&] { least_value_states(Eigen::VectorXd(), 1.0); }, "least_value_states");
}

}  // namespace
}  // namespace dwplan
