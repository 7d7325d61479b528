// The closed loop (Section V): seeded Euler–Maruyama under receding-horizon control, collisions,
// goal, cost accounting, thread independence, and the small fractal run of issue 5.
#include "dwplan/control/closed_loop.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "dwplan/error.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "dwplan/planning/task.hpp"
#include "dwplan/world/fractal_world.hpp"
#include "fractal_task_fixture.hpp"

namespace dwplan {
namespace {

Box make_box(double x0, double y0, double x1, double y1) {
  return Box{Eigen::Vector2d(x0, y0), Eigen::Vector2d(x1, y1)};
}

void expect_same_bits(const ClosedLoopRun& a, const ClosedLoopRun& b) {
  EXPECT_EQ(a.outcome, b.outcome);
  EXPECT_EQ(a.substeps, b.substeps);
  EXPECT_EQ(a.replans, b.replans);
  EXPECT_EQ(a.contacts, b.contacts);
  EXPECT_EQ(std::memcmp(&a.time, &b.time, sizeof(double)), 0);
  EXPECT_EQ(std::memcmp(&a.cost, &b.cost, sizeof(double)), 0);
  ASSERT_EQ(a.trajectory.rows(), b.trajectory.rows());
  ASSERT_EQ(a.trajectory.cols(), b.trajectory.cols());
  EXPECT_EQ(std::memcmp(a.trajectory.data(), b.trajectory.data(),
                        sizeof(double) * static_cast<std::size_t>(a.trajectory.size())),
            0);
}

// A chain on a world, its full-resolution desirability for q = `free_cost` off the goal disk
// (0 inside), and the closed-loop task.
struct LoopSetup {
  World world;
  SingleIntegrator dynamics{2, 1.0};
  ChainOptions options;
  MarkovChain chain;
  Eigen::VectorXd z;
  Eigen::Vector2d goal;
  double goal_radius;
  ClosedLoopTask task;
  LoopSetup(World w, const StateSet& states, Eigen::Vector2d goal_center, double radius,
            double free_cost, bool solve = true)
      : world(std::move(w)), goal(goal_center), goal_radius(radius) {
    options.h = 0.01;
    options.threads = 1;
    chain = build_markov_chain(states, dynamics, &world, options);
    Task t;
    t.h = options.h;
    t.q.resize(states.rows());
    for (Eigen::Index n = 0; n < states.rows(); ++n)
      t.q[n] = (states.row(n).transpose() - goal).norm() <= radius ? 0.0 : free_cost;
    if (solve) {
      const Eigen::VectorXd weights = t.weights();
      QPOperator A(chain.P, weights, 1);
      EigenOptions eo;
      eo.tolerance = 1e-12;
      const EigenResult r = shift_invert(A, eo);
      EXPECT_TRUE(r.ok()) << r.message;
      z = r.z;
    }
    task.goal = goal_ball(goal, radius);
    task.q = [g = goal, radius, free_cost](const Eigen::VectorXd& x) {
      return (x - g).norm() <= radius ? 0.0 : free_cost;
    };
  }
};

// [0, 3] × [0, 1.5], no interior obstacles: only the bounds can be hit.
const LoopSetup& open_world() {
  static const LoopSetup s = [] {
    World w(make_box(0, 0, 3, 1.5), {}, {});
    const StateSet states = sample_free_states(w, 900, 7);
    return LoopSetup(std::move(w), states, Eigen::Vector2d(2.3, 0.75), 0.3, 1.0);
  }();
  return s;
}

// [0, 2] × [0, 1] with a full-height wall [1.0, 1.1] × [0, 1] straight ahead: the right half is
// unreachable; z pushes to the right (goal disk behind the wall).
const LoopSetup& wall_world() {
  static const LoopSetup s = [] {
    World w(make_box(0, 0, 2.1, 1), {}, {make_box(1.0, 0, 1.1, 1)});
    const StateSet states = sample_free_states(w, 700, 3);
    LoopSetup out(std::move(w), states, Eigen::Vector2d(1.6, 0.5), 0.3, 1.0, false);
    out.z.resize(states.rows());
    for (Eigen::Index n = 0; n < states.rows(); ++n) out.z[n] = std::exp(4 * states(n, 0));
    out.z /= out.z.maxCoeff();
    return out;
  }();
  return s;
}

ClosedLoopOptions quick_options() {
  ClosedLoopOptions o;
  o.time_limit = 3;
  o.threads = 1;
  return o;
}

TEST(ClosedLoop, SameSeedSameBitsOtherSeedOtherPath) {
  const LoopSetup& s = open_world();
  const PassiveTransitionModel model(s.chain, s.dynamics, &s.world, s.options);
  ClosedLoopOptions o = quick_options();
  o.time_limit = 0.5;
  o.collision = CollisionPolicy::stay;
  const ClosedLoopSimulator sim(model, o);
  const DesirabilityHook hook = fixed_policy(s.z)(0);
  const Eigen::Vector2d x0(0.7, 0.75);
  const ClosedLoopRun a = sim.run(x0, hook, s.task, 42);
  const ClosedLoopRun b = sim.run(x0, hook, s.task, 42);
  expect_same_bits(a, b);
  const ClosedLoopRun c = sim.run(x0, hook, s.task, 43);
  ASSERT_GE(c.trajectory.rows(), 2);
  EXPECT_NE(c.trajectory(1, 0), a.trajectory(1, 0));
}

TEST(ClosedLoop, RunManyIsIdenticalWithOneAndTwoThreads) {
  const LoopSetup& s = open_world();
  const PassiveTransitionModel model(s.chain, s.dynamics, &s.world, s.options);
  ClosedLoopOptions o = quick_options();
  o.time_limit = 1.0;
  o.collision = CollisionPolicy::stay;
  o.threads = 1;
  const ClosedLoopSimulator one(model, o);
  o.threads = 2;
  const ClosedLoopSimulator two(model, o);
  const Eigen::Vector2d x0(0.7, 0.75);
  const ClosedLoopResult r1 = one.run_many(x0, fixed_policy(s.z), s.task, 6, 2024);
  const ClosedLoopResult r2 = two.run_many(x0, fixed_policy(s.z), s.task, 6, 2024);
  ASSERT_EQ(r1.runs.size(), r2.runs.size());
  for (std::size_t i = 0; i < r1.runs.size(); ++i) {
    SCOPED_TRACE("run " + std::to_string(i));
    expect_same_bits(r1.runs[i], r2.runs[i]);
    EXPECT_EQ(r1.runs[i].seed, run_seed(2024, static_cast<int>(i)));
  }
  EXPECT_EQ(std::memcmp(&r1.stats.mean_cost, &r2.stats.mean_cost, sizeof(double)), 0);
  // Runs differ from each other (per-run seeds).
  EXPECT_NE(r1.runs[0].trajectory(1, 0), r1.runs[1].trajectory(1, 0));
}

TEST(ClosedLoop, RobotPushedIntoAWallCollides) {
  const LoopSetup& s = wall_world();
  const PassiveTransitionModel model(s.chain, s.dynamics, &s.world, s.options);
  const ClosedLoopSimulator sim(model, quick_options());
  const ClosedLoopResult r =
      sim.run_many(Eigen::Vector2d(0.6, 0.5), fixed_policy(s.z), s.task, 5, 11);
  EXPECT_EQ(r.stats.collisions, 5);
  EXPECT_EQ(r.stats.successes, 0);
  for (const ClosedLoopRun& run : r.runs) {
    EXPECT_EQ(run.outcome, ClosedLoopOutcome::collision);
    EXPECT_EQ(run.collisions, 1);
    ASSERT_EQ(run.collision_state.size(), 2);
    // The last state is free and on the near side; the blocked segment reaches into the wall or
    // beyond (or outside the bounds).
    EXPECT_TRUE(s.world.is_free(run.final_state.data()));
    EXPECT_LT(run.final_state[0], 1.0);
    EXPECT_FALSE(s.world.segment_free(run.final_state.data(), run.collision_state.data()));
    EXPECT_LT(run.time, quick_options().time_limit);
  }
}

TEST(ClosedLoop, StayPolicyNeverPassesThroughTheWall) {
  const LoopSetup& s = wall_world();
  const PassiveTransitionModel model(s.chain, s.dynamics, &s.world, s.options);
  ClosedLoopOptions o = quick_options();
  o.time_limit = 2;
  o.collision = CollisionPolicy::stay;
  o.record_every = 1;
  const ClosedLoopSimulator sim(model, o);
  const ClosedLoopRun run = sim.run(Eigen::Vector2d(0.6, 0.5), fixed_policy(s.z)(0), s.task, 5);
  EXPECT_EQ(run.outcome, ClosedLoopOutcome::timeout);
  EXPECT_GT(run.contacts, 0);
  EXPECT_EQ(run.collisions, 0);
  EXPECT_NEAR(run.time, 2.0, 1e-9);
  for (Eigen::Index i = 0; i < run.trajectory.rows(); ++i) {
    EXPECT_TRUE(s.world.is_free(run.trajectory.row(i).data())) << "point " << i;
    EXPECT_LT(run.trajectory(i, 0), 1.0) << "point " << i;
  }
  // Pushed to the right: the robot spends its time near the wall.
  EXPECT_GT(run.final_state[0], 0.6);
}

TEST(ClosedLoop, OpenWorldRunsReachTheGoal) {
  const LoopSetup& s = open_world();
  const PassiveTransitionModel model(s.chain, s.dynamics, &s.world, s.options);
  ClosedLoopOptions o = quick_options();
  o.time_limit = 20;
  o.collision = CollisionPolicy::stay;
  o.threads = 0;
  const ClosedLoopSimulator sim(model, o);
  const ClosedLoopResult r =
      sim.run_many(Eigen::Vector2d(0.5, 0.75), fixed_policy(s.z), s.task, 6, 1);
  EXPECT_GE(r.stats.successes, 5);
  for (const ClosedLoopRun& run : r.runs) {
    if (run.outcome != ClosedLoopOutcome::goal) continue;
    EXPECT_TRUE(s.task.goal(run.final_state));
    EXPECT_GT(run.time, 0);
    // q = 1 until the goal: the state part of the cost is the time to goal.
    EXPECT_NEAR(run.cost - run.control_cost, run.time, 1e-9 * run.time);
    EXPECT_NEAR(run.time, static_cast<double>(run.substeps) * sim.substep(), 1e-12);
  }
  EXPECT_GT(r.stats.mean_time, 0);
  EXPECT_GT(r.stats.mean_cost, r.stats.mean_time);
  EXPECT_DOUBLE_EQ(r.stats.success_rate, r.stats.successes / 6.0);
}

TEST(ClosedLoop, PolicyHookIsCalledAtEveryReplan) {
  const LoopSetup& s = open_world();
  const PassiveTransitionModel model(s.chain, s.dynamics, &s.world, s.options);
  ClosedLoopOptions o = quick_options();
  o.time_limit = 0.2;
  o.collision = CollisionPolicy::stay;
  o.rhc.k_rhc = 8;
  o.replan_interval = 0.04;  // 40 substeps of 1 ms
  const ClosedLoopSimulator sim(model, o);
  EXPECT_EQ(sim.replan_substeps(), 40);
  EXPECT_NEAR(sim.replan_interval(), 0.04, 1e-15);
  std::vector<int> indices;
  const DesirabilityHook hook = [&](const Eigen::VectorXd& x, int index) -> const Eigen::VectorXd& {
    EXPECT_TRUE(s.world.is_free(x.data()));
    indices.push_back(index);
    return s.z;
  };
  const ClosedLoopRun run = sim.run(Eigen::Vector2d(0.5, 0.75), hook, s.task, 9);
  ASSERT_EQ(run.outcome, ClosedLoopOutcome::timeout);
  EXPECT_EQ(run.replans, 5);  // t = 0, 0.04, 0.08, 0.12, 0.16
  EXPECT_EQ(indices, (std::vector<int>{0, 1, 2, 3, 4}));
}

TEST(ClosedLoop, PeriodicPolicyReplansEveryKReplans) {
  const LoopSetup& s = open_world();
  const PassiveTransitionModel model(s.chain, s.dynamics, &s.world, s.options);
  ClosedLoopOptions o = quick_options();
  o.time_limit = 0.07;  // replans at 0, 0.01, …, 0.06: 7
  o.collision = CollisionPolicy::stay;
  const ClosedLoopSimulator sim(model, o);
  std::atomic<int> calls{0};
  const PolicyFactory factory = periodic_policy(
      [&](const Eigen::VectorXd& x) {
        EXPECT_TRUE(s.world.is_free(x.data()));
        ++calls;
        return s.z;
      },
      3);
  const ClosedLoopRun run = sim.run(Eigen::Vector2d(0.5, 0.75), factory(0), s.task, 4);
  EXPECT_EQ(run.replans, 7);
  EXPECT_EQ(calls.load(), 3);  // replans 0, 3, 6
  // Same bits as the fixed policy returning the same z.
  expect_same_bits(run, sim.run(Eigen::Vector2d(0.5, 0.75), fixed_policy(s.z)(0), s.task, 4));
  EXPECT_THROW(periodic_policy([&](const Eigen::VectorXd&) { return s.z; }, 0), InputError);
}

TEST(ClosedLoop, NoiselessRunFollowsTheControlledMean) {
  // Without noise and with τ_r = τ, one plan moves the single integrator in a straight line to
  // y_new in exactly τ (u* is constant, Euler is exact for it).
  const LoopSetup& s = open_world();
  const PassiveTransitionModel model(s.chain, s.dynamics, &s.world, s.options);
  ClosedLoopOptions o = quick_options();
  o.noise_scale = 0;
  o.rhc.k_rhc = 10;
  o.replan_interval = 0.1;
  o.time_limit = 0.1;
  o.record_every = 1;
  const ClosedLoopSimulator sim(model, o);
  const Eigen::Vector2d x0(0.8, 0.6);
  const ClosedLoopRun run = sim.run(x0, fixed_policy(s.z)(0), s.task, 1);
  const OptimalPropagator pi(s.chain.P, s.z);
  const RecedingHorizonPlan plan = plan_receding_horizon(model, pi, x0, o.rhc);
  EXPECT_EQ(run.replans, 1);
  EXPECT_LE((run.final_state - plan.y_new()).norm(), 1e-12);
  // Cost: q = 1 for 0.1 s plus |u|²/2 · 0.1 with u = (y_new − x0)/τ.
  const double u2 = ((plan.y_new() - x0) / 0.1).squaredNorm();
  EXPECT_NEAR(run.cost, 0.1 + 0.5 * u2 * 0.1, 1e-12);
}

TEST(ClosedLoop, StartInTheGoalAndPlanningFailure) {
  const LoopSetup& s = open_world();
  const PassiveTransitionModel model(s.chain, s.dynamics, &s.world, s.options);
  const ClosedLoopSimulator sim(model, quick_options());
  const ClosedLoopRun at_goal = sim.run(s.goal, fixed_policy(s.z)(0), s.task, 1);
  EXPECT_EQ(at_goal.outcome, ClosedLoopOutcome::goal);
  EXPECT_EQ(at_goal.time, 0.0);
  EXPECT_EQ(at_goal.replans, 0);
  // Without a world the robot may start far from every sample: the controller cannot plan.
  const PassiveTransitionModel open(s.chain, s.dynamics, nullptr, s.options);
  const ClosedLoopSimulator far(open, quick_options());
  const ClosedLoopRun run = far.run(Eigen::Vector2d(10, 10), fixed_policy(s.z)(0), s.task, 1);
  EXPECT_EQ(run.outcome, ClosedLoopOutcome::planning_failed);
  EXPECT_NE(run.message.find("no admissible sample"), std::string::npos) << run.message;
  EXPECT_EQ(closed_loop_stats({run}).planning_failures, 1);
}

TEST(ClosedLoop, BadInputsThrowNamingTheField) {
  const LoopSetup& s = open_world();
  const PassiveTransitionModel model(s.chain, s.dynamics, &s.world, s.options);
  auto expect_field = [&](ClosedLoopOptions o, const std::string& field) {
    try {
      ClosedLoopSimulator sim(model, o);
      ADD_FAILURE() << "expected InputError for " << field;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  };
  ClosedLoopOptions o;
  o.replan_interval = 0.2;  // > τ = 0.1
  expect_field(o, "replan_interval");
  o.replan_interval = 0.0015;  // not a multiple of dt = 0.001
  expect_field(o, "replan_interval");
  o = ClosedLoopOptions();
  o.substeps = 0;
  expect_field(o, "substeps");
  o = ClosedLoopOptions();
  o.time_limit = -1;
  expect_field(o, "time_limit");
  o = ClosedLoopOptions();
  o.rhc.k_rhc = 0;
  expect_field(o, "k_rhc");
  o = ClosedLoopOptions();
  o.noise_scale = -1;
  expect_field(o, "noise_scale");
  o = ClosedLoopOptions();
  o.record_every = 0;
  expect_field(o, "record_every");

  const ClosedLoopSimulator sim(model, quick_options());
  const DesirabilityHook hook = fixed_policy(s.z)(0);
  EXPECT_THROW(sim.run(Eigen::Vector2d(-1, 0.5), hook, s.task, 1), InputError);  // not free
  EXPECT_THROW(sim.run(Eigen::Vector3d(1, 0.5, 0), hook, s.task, 1), InputError);
  EXPECT_THROW(sim.run_many(Eigen::Vector2d(1, 0.5), fixed_policy(s.z), s.task, 0, 1), InputError);
  // A z of the wrong size is the caller's error, not a failed run.
  EXPECT_THROW(
      sim.run(Eigen::Vector2d(1, 0.5), fixed_policy(Eigen::VectorXd::Ones(3))(0), s.task, 1),
      InputError);
}

// Issue 5's small fractal closed loop: depth 1 (5 rooms, 500 states), full-resolution z, from the
// centre of the start room to the goal disk, 10 seeded runs, at least 9 successes. Walls are
// handled as in the chain (CollisionPolicy::stay; with `fail` and σ = 1 every run collides within
// a fraction of a second — see bench/closed_loop_benchmark.cpp).
TEST(ClosedLoop, FractalDepthOneReachesTheGoal) {
  const std::unique_ptr<FractalTask> f = make_fractal_task(1);
  const FractalWorld& fw = f->world;
  const EigenResult& ref = f->exact;
  ASSERT_TRUE(ref.ok()) << ref.message;

  const PassiveTransitionModel model(f->chain, f->dynamics, &fw.world, f->chain_options);
  ClosedLoopOptions o;
  o.collision = CollisionPolicy::stay;
  o.time_limit = 60;
  const ClosedLoopSimulator sim(model, o);
  ClosedLoopTask t;
  t.goal = goal_ball(fw.goal_center, fw.options.goal_radius);
  t.q = [&fw](const Eigen::VectorXd& x) {
    return (x - fw.goal_center).norm() <= fw.options.goal_radius ? fw.options.goal_cost
                                                                 : fw.options.free_cost;
  };
  const ClosedLoopResult r = sim.run_many(fw.start, fixed_policy(ref.z), t, 10, 2017);
  EXPECT_GE(r.stats.successes, 9) << "collisions " << r.stats.collisions << ", timeouts "
                                  << r.stats.timeouts;
  for (const ClosedLoopRun& run : r.runs) {
    for (Eigen::Index i = 0; i < run.trajectory.rows(); ++i)
      ASSERT_TRUE(fw.world.is_free(run.trajectory.row(i).data()));
    if (run.outcome == ClosedLoopOutcome::goal) {
      EXPECT_EQ(fw.locate_room(run.final_state[0], run.final_state[1]), fw.goal_room);
    }
  }
  EXPECT_GT(r.stats.mean_time, 0);
  EXPECT_GT(r.stats.mean_cost, r.stats.mean_time);  // q = 1 off the goal, plus control
}

}  // namespace
}  // namespace dwplan
