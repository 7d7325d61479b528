// The local Bellman region on a global value (dwplan/local/bellman_region_refiner.hpp), on the
// balancing corridor whose exact values are known (v up to ~470: e^{−v} is far below what an
// unbalanced solve resolves).
#include "dwplan/local/bellman_region_refiner.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "corridor_chain.hpp"
#include "dwplan/error.hpp"
#include "expect_input_error.hpp"

namespace dwplan {
namespace {

Eigen::SparseVector<double> at_state(Eigen::Index n, Eigen::Index k) {
  Eigen::SparseVector<double> p(n);
  p.insert(k) = 1.0;
  return p;
}

TEST(BellmanRegionRefiner, TheExactValueIsAFixedPoint) {
  const testing::Corridor c = testing::make_corridor(300);
  BellmanRegionOptions o;
  o.max_region_share = 0.1;
  const BellmanRegionRefiner refiner(c.P, c.task, c.v, c.lambda, o);
  const RegionRefinement r = refiner.refine(at_state(300, 150));
  EXPECT_EQ(r.region_states, 30);
  EXPECT_EQ(r.floored, 0);
  ASSERT_TRUE(r.v.allFinite());
  EXPECT_LE((r.v - c.v).cwiseAbs().maxCoeff(), 1e-8);
}

TEST(BellmanRegionRefiner, AnErrorInsideTheRegionIsRemovedExactly) {
  // v̂ = v + a random bump on states 140…160; the region (BFS from 150, 61 states = 120…180)
  // holds the bump, and the exact boundary values outside give back v exactly.
  const testing::Corridor c = testing::make_corridor(300);
  Eigen::VectorXd v_hat = c.v;
  std::mt19937_64 rng(15);
  std::uniform_real_distribution<double> bump(0.0, 3.0);
  for (int k = 140; k <= 160; ++k) v_hat[k] += bump(rng);
  BellmanRegionOptions o;
  o.max_region_share = 61.0 / 300.0;
  const BellmanRegionRefiner refiner(c.P, c.task, v_hat, c.lambda, o);
  const std::vector<char> F = refiner.region(at_state(300, 150));
  for (int k = 0; k < 300; ++k) EXPECT_EQ(F[k] != 0, k >= 120 && k <= 180) << "state " << k;
  const RegionRefinement r = refiner.refine(at_state(300, 150));
  EXPECT_GE((v_hat - c.v).cwiseAbs().maxCoeff(), 1.0);  // the bump was there
  EXPECT_LE((r.v - c.v).cwiseAbs().maxCoeff(), 1e-7);
}

TEST(BellmanRegionRefiner, TheRegionGrowsFromThePassiveSupportNearestFirst) {
  const testing::Corridor c = testing::make_corridor(300);
  BellmanRegionOptions o;
  o.max_region_share = 0.05;  // 15 states
  const BellmanRegionRefiner refiner(c.P, c.task, c.v, c.lambda, o);
  Eigen::SparseVector<double> p(300);
  p.insert(10) = 0.5;
  p.insert(11) = 0.5;
  const std::vector<char> F = refiner.region(p);
  int count = 0;
  for (int k = 0; k < 300; ++k) {
    count += F[k];
    if (F[k]) {
      EXPECT_LE(std::abs(k - 10.5), 8.0) << "state " << k << " is too far";
    }
  }
  EXPECT_EQ(count, 15);
  EXPECT_TRUE(F[10] && F[11]);
}

TEST(BellmanRegionRefiner, OneAndTwoThreadsGiveTheSameBits) {
  const testing::Corridor c = testing::make_corridor(300);
  Eigen::VectorXd v_hat = c.v * 1.01;  // a plan with a slope error everywhere
  BellmanRegionOptions o;
  o.max_region_share = 0.2;
  o.threads = 1;
  const RegionRefinement one =
      BellmanRegionRefiner(c.P, c.task, v_hat, c.lambda, o).refine(at_state(300, 200));
  o.threads = 2;
  const RegionRefinement two =
      BellmanRegionRefiner(c.P, c.task, v_hat, c.lambda, o).refine(at_state(300, 200));
  ASSERT_EQ(one.v.size(), two.v.size());
  for (Eigen::Index k = 0; k < one.v.size(); ++k) ASSERT_EQ(one.v[k], two.v[k]) << "state " << k;
}

TEST(BellmanRegionRefiner, BadInputThrowsNamingTheProblem) {
  const testing::Corridor c = testing::make_corridor(50);
  const auto throws_with = [](auto&& f, const char* needle) {
    testing::expect_input_error(f, needle);
  };
  Eigen::VectorXd nan_v = c.v;
  nan_v[3] = std::numeric_limits<double>::quiet_NaN();
  throws_with([&] { BellmanRegionRefiner(c.P, c.task, nan_v, c.lambda); }, "NaN");
  throws_with([&] { BellmanRegionRefiner(c.P, c.task, c.v.head(10), c.lambda); }, "v_global");
  throws_with([&] { BellmanRegionRefiner(c.P, c.task, c.v, 0.0); }, "lambda");
  BellmanRegionOptions o;
  o.max_region_share = 0;
  throws_with([&] { BellmanRegionRefiner(c.P, c.task, c.v, c.lambda, o); }, "max_region_share");
  const BellmanRegionRefiner refiner(c.P, c.task, c.v, c.lambda);
  throws_with([&] { refiner.refine(Eigen::SparseVector<double>(49)); }, "p_passive");
  throws_with([&] { refiner.refine(Eigen::SparseVector<double>(50)); }, "no positive entry");
}

}  // namespace
}  // namespace dwplan
