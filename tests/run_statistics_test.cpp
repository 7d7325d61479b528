// The aggregates of a set of closed-loop runs: success_mean_std (shared with the quadrotor's loop
// statistics) and closed_loop_stats, on runs whose numbers are known by hand.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "dwplan/control/closed_loop.hpp"

namespace dwplan {
namespace {

ClosedLoopRun make_run(ClosedLoopOutcome outcome, double time, double cost, double control_cost,
                       std::int64_t contacts = 0) {
  ClosedLoopRun r;
  r.outcome = outcome;
  r.time = time;
  r.cost = cost;
  r.control_cost = control_cost;
  r.contacts = contacts;
  return r;
}

TEST(RunStatistics, MeanAndSampleDeviationOverTheSuccessfulRunsOnly) {
  // Values 1, 2, 6 succeed (mean 3, squares 4 + 1 + 9 = 14, sample variance 7); 100 does not.
  const std::vector<double> values = {1, 100, 2, 6};
  const auto keep = [](double v) { return v < 50; };
  const auto [mean, deviation] = success_mean_std(values, keep, [](double v) { return v; });
  EXPECT_DOUBLE_EQ(mean, 3.0);
  EXPECT_DOUBLE_EQ(deviation, std::sqrt(7.0));
}

TEST(RunStatistics, NoSuccessGivesZerosAndOneSuccessNoDeviation) {
  const std::vector<double> values = {4, 5};
  const auto none = success_mean_std(
      values, [](double) { return false; }, [](double v) { return v; });
  EXPECT_EQ(none.first, 0.0);
  EXPECT_EQ(none.second, 0.0);
  const auto one = success_mean_std(
      values, [](double v) { return v == 5; }, [](double v) { return v; });
  EXPECT_EQ(one.first, 5.0);
  EXPECT_EQ(one.second, 0.0);
}

TEST(RunStatistics, ClosedLoopStatsCountOutcomesAndAverageTheGoals) {
  const std::vector<ClosedLoopRun> runs = {
      make_run(ClosedLoopOutcome::goal, 2, 10, 4, 1),
      make_run(ClosedLoopOutcome::collision, 0.5, 99, 99, 3),
      make_run(ClosedLoopOutcome::goal, 4, 14, 6),
      make_run(ClosedLoopOutcome::timeout, 60, 99, 99),
      make_run(ClosedLoopOutcome::planning_failed, 0, 0, 0),
  };
  const ClosedLoopStats s = closed_loop_stats(runs);
  // runs, successes, collisions, timeouts, planning failures
  EXPECT_EQ((std::vector<int>{s.runs, s.successes, s.collisions, s.timeouts, s.planning_failures}),
            (std::vector<int>{5, 2, 1, 1, 1}));
  EXPECT_DOUBLE_EQ(s.success_rate, 0.4);
  EXPECT_DOUBLE_EQ(s.mean_contacts, 0.8);  // over all runs: (1 + 3) / 5
  // Over the two goals only: times 2, 4; costs 10, 14; control costs 4, 6.
  EXPECT_DOUBLE_EQ(s.mean_time, 3.0);
  EXPECT_DOUBLE_EQ(s.std_time, std::sqrt(2.0));
  EXPECT_DOUBLE_EQ(s.mean_cost, 12.0);
  EXPECT_DOUBLE_EQ(s.std_cost, std::sqrt(8.0));
  EXPECT_DOUBLE_EQ(s.mean_control_cost, 5.0);
}

}  // namespace
}  // namespace dwplan
