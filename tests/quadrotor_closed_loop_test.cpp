// The quadrotor's outer loop (issue 6, paper Section VI-B): the Kronecker optimal-chain
// propagation against the explicit P*, the product passive law against the explicit chain, the
// per-axis controls against the 4-D control of Proposition 1, and small closed loops of the 12-D
// quadrotor (goal reached, obstacle crossing detected, 1/2-thread bit-identity, bad options).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "dwplan/control/receding_horizon.hpp"
#include "dwplan/error.hpp"
#include "dwplan/quadrotor/kronecker.hpp"
#include "dwplan/quadrotor/kronecker_planner.hpp"
#include "dwplan/quadrotor/quadrotor_outer_loop.hpp"
#include "dwplan/quadrotor/quadrotor_tasks.hpp"
#include "dwplan/quadrotor/reduced_quadrotor.hpp"

namespace dwplan {
namespace {

// Tolerances (the brief's): propagation vs explicit P* and passive law vs the explicit chain's
// rows, 1e-12 absolute on probabilities; controls 1e-12 relative; the controlled mean 1e-9.
constexpr double kLawTol = 1e-12;
constexpr double kControlTol = 1e-12;
constexpr double kMeanTol = 1e-9;

// A small grid per axis: 6 positions × 4 velocities (24 states per axis, 576 product states).
ReducedAxisOptions small_options() {
  ReducedAxisOptions o;
  o.positions = 6;
  o.velocities = 4;
  o.chain.threads = 2;
  o.tree.threads = 2;
  return o;
}

struct SmallAxes {
  ReducedAxisOptions options;
  ReducedAxis x, y;
};
const SmallAxes& small_axes() {
  static const SmallAxes axes = [] {
    const ReducedAxisOptions o = small_options();
    return SmallAxes{o, build_reduced_axis(QuadrotorAxis::x, o),
                     build_reduced_axis(QuadrotorAxis::y, o)};
  }();
  return axes;
}

// A medium grid for closed loops: 12 positions × 6 velocities (5,184 product states).
const SmallAxes& medium_axes() {
  static const SmallAxes axes = [] {
    ReducedAxisOptions o;
    o.positions = 12;
    o.velocities = 6;
    o.chain.threads = 2;
    o.tree.threads = 2;
    return SmallAxes{o, build_reduced_axis(QuadrotorAxis::x, o),
                     build_reduced_axis(QuadrotorAxis::y, o)};
  }();
  return axes;
}

Eigen::VectorXd random_positive(Eigen::Index n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> val(0.05, 1.0);
  Eigen::VectorXd z(n);
  for (Eigen::Index i = 0; i < n; ++i) z[i] = val(rng);
  return z;
}

Eigen::SparseVector<double> to_sparse(const Eigen::VectorXd& v) { return v.sparseView(0.0, 0.0); }

double max_abs_diff(const Eigen::VectorXd& a, const Eigen::SparseVector<double>& b) {
  return (a - Eigen::VectorXd(b)).cwiseAbs().maxCoeff();
}

QuadrotorLoopOptions fast_loop_options() {
  QuadrotorLoopOptions o;
  o.time_limit = 20;
  o.threads = 2;
  o.record_every = 50;
  return o;
}

TEST(KroneckerOptimalPropagator, MatchesTheExplicitOptimalChain) {
  const SmallAxes& a = small_axes();
  const QuadrotorOuterLoop loop(a.x, a.y, a.options, fast_loop_options());
  const TransitionMatrix P =
      kronecker_matrix({KroneckerFactor(a.x.chain.P), KroneckerFactor(a.y.chain.P)});
  ASSERT_EQ(P.rows(), 576);
  const Eigen::VectorXd z = random_positive(576, 7);
  const OptimalPropagator explicit_policy(P, z);
  const KroneckerOptimalPropagator policy(a.x.chain.P, a.y.chain.P, z, 2);
  EXPECT_LE((policy.Pz() - explicit_policy.Pz()).cwiseAbs().maxCoeff(), kLawTol);
  // From continuous states (off the grid), k = 1 … 4 steps.
  for (const Eigen::Vector4d& s :
       {Eigen::Vector4d(-0.3, 0.2, 0.7, -0.4), Eigen::Vector4d(1.1, -0.5, -1.6, 0.1)}) {
    const Eigen::VectorXd p = kronecker_passive_law(loop.passive_x(), loop.passive_y(), s);
    EXPECT_NEAR(p.sum(), 1.0, kLawTol);
    for (int k = 1; k <= 4; ++k) {
      const Eigen::VectorXd law = policy.law_after(p, k);
      const Eigen::SparseVector<double> ref = explicit_policy.law_after(to_sparse(p), k);
      EXPECT_LE(max_abs_diff(law, ref), kLawTol) << "k = " << k;
      EXPECT_NEAR(law.sum(), 1.0, kLawTol);
    }
  }
  // One step of an arbitrary law: z ⊙ (Pᵀ (p ⊘ P z)) = p P*.
  const Eigen::VectorXd p = random_positive(576, 11) / 300.0;
  EXPECT_LE(max_abs_diff(policy.step(p), explicit_policy.step(to_sparse(p))), kLawTol);
}

TEST(KroneckerPassiveLaw, IsTheRowOfTheExplicitProductChainAtGridStates) {
  const SmallAxes& a = small_axes();
  const QuadrotorOuterLoop loop(a.x, a.y, a.options, fast_loop_options());
  const TransitionMatrix P =
      kronecker_matrix({KroneckerFactor(a.x.chain.P), KroneckerFactor(a.y.chain.P)});
  const StateSet& s = loop.states();
  ASSERT_EQ(s.rows(), 576);
  int checked = 0;
  for (Eigen::Index n = 0; n < s.rows(); ++n) {
    const bool absorbing_x =
        std::find(a.x.absorbing.begin(), a.x.absorbing.end(), n / 24) != a.x.absorbing.end();
    const bool absorbing_y =
        std::find(a.y.absorbing.begin(), a.y.absorbing.end(), n % 24) != a.y.absorbing.end();
    if (absorbing_x || absorbing_y) {
      // An absorbing axis state has no admissible sample: the law is an error, not a self-loop.
      EXPECT_THROW(kronecker_passive_law(loop.passive_x(), loop.passive_y(), s.row(n)), InputError);
      continue;
    }
    const Eigen::VectorXd p = kronecker_passive_law(loop.passive_x(), loop.passive_y(), s.row(n));
    const Eigen::VectorXd row = Eigen::VectorXd(P.row(n).transpose());
    EXPECT_LE((p - row).cwiseAbs().maxCoeff(), kLawTol) << "state " << n;
    ++checked;
  }
  EXPECT_EQ(checked, static_cast<int>((24 - a.x.absorbing.size()) * (24 - a.y.absorbing.size())));
  EXPECT_GT(checked, 400);
  // Per-axis marginals: summing the product law over the y index gives p̄(·|x, v_x).
  const Eigen::Vector4d x(0.35, -0.25, -0.8, 0.6);
  const Eigen::VectorXd p = kronecker_passive_law(loop.passive_x(), loop.passive_y(), x);
  const Eigen::VectorXd px = Eigen::VectorXd(loop.passive_x()(Eigen::Vector2d(x[0], x[1])));
  const Eigen::Map<const Eigen::MatrixXd> grid(p.data(), 24, 24);  // (k, i)
  EXPECT_LE((grid.colwise().sum().transpose() - px).cwiseAbs().maxCoeff(), kLawTol);
}

TEST(QuadrotorOuterLoop, PerAxisControlsAreTheFourDimensionalMinimumEnergyControl) {
  const SmallAxes& a = small_axes();
  const QuadrotorOuterLoop loop(a.x, a.y, a.options, fast_loop_options());
  const KroneckerOptimalPropagator policy = loop.propagator(random_positive(576, 3));
  const Eigen::Vector4d s(-0.6, 0.3, 0.9, -0.2);
  const QuadrotorPlan plan = loop.plan(policy, s);
  // The 4-D block-diagonal system dr = v dt, dv = diag(g, −g) (u dt + σ dw).
  const double g = a.options.g, sigma = a.options.sigma;
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(4, 4), G = Eigen::MatrixXd::Zero(4, 2);
  A(0, 1) = A(2, 3) = 1;
  G(1, 0) = g;
  G(3, 1) = -g;
  const LinearDynamics four_d(A, Eigen::VectorXd::Zero(4), G, sigma);
  const ControlPlan full(four_d, s, plan.y_new, loop.tau());
  for (double t : {0.0, 0.1, 0.37, 0.8, loop.tau()}) {
    const Eigen::Vector2d u = plan.control(t);
    const Eigen::VectorXd uf = full.control(t);
    EXPECT_LE((u - uf).norm(), kControlTol * std::max(1.0, uf.norm())) << "t = " << t;
  }
  // Proposition 1 per axis: the controlled mean dμ/dt = A μ + G u reaches y_new at τ (RK4 is
  // exact here up to rounding: u* is affine in t, μ cubic).
  Eigen::Vector4d mu = s;
  const int steps = 2000;
  const double dt = loop.tau() / steps;
  const auto f = [&](const Eigen::Vector4d& m, double t) -> Eigen::Vector4d {
    const Eigen::Vector2d u = plan.control(std::min(t, loop.tau()));
    return Eigen::Vector4d(m[1], g * u[0], m[3], -g * u[1]);
  };
  for (int i = 0; i < steps; ++i) {
    const double t = i * dt;
    const Eigen::Vector4d k1 = f(mu, t), k2 = f(mu + dt / 2 * k1, t + dt / 2),
                          k3 = f(mu + dt / 2 * k2, t + dt / 2), k4 = f(mu + dt * k3, t + dt);
    mu += dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
  }
  EXPECT_LE((mu - plan.y_new).cwiseAbs().maxCoeff(), kMeanTol);
  // y_new is the law's mean over the product states.
  Eigen::Vector4d y = Eigen::Vector4d::Zero();
  for (Eigen::Index n = 0; n < plan.law.size(); ++n) y += plan.law[n] * loop.states().row(n);
  EXPECT_LE((y - plan.y_new).cwiseAbs().maxCoeff(), 1e-14);
}

TEST(PlanarRegion, SegmentsThatCrossOrTouchAreDetected) {
  const PlanarRegion b = PlanarRegion::box({-0.5, -0.5}, {0.5, 0.5});
  EXPECT_TRUE(b.segment_meets({-1, 0}, {1, 0}));       // straight through, both ends outside
  EXPECT_TRUE(b.segment_meets({-1, -1}, {0.6, 0.6}));  // diagonal
  EXPECT_FALSE(b.segment_meets({-1, 0.6}, {1, 0.6}));
  EXPECT_TRUE(b.segment_meets({0.5, 0.5}, {1, 1}));  // touching a corner (closed set)
  EXPECT_FALSE(b.segment_meets({0.6, -1}, {1.5, 0.4}));
  const PlanarRegion d = PlanarRegion::disk({0, 0}, 0.3);
  EXPECT_TRUE(d.segment_meets({-1, 0.2}, {1, 0.2}));
  EXPECT_FALSE(d.segment_meets({-1, 0.35}, {1, 0.35}));
  EXPECT_NEAR(b.distance({1.5, 0.5}), 1.0, 1e-15);
  EXPECT_NEAR(d.distance({0.0, 1.3}), 1.0, 1e-15);
  EXPECT_EQ(b.distance({0.1, 0.1}), 0.0);
}

// z for a task on the medium grid at full resolution (Arnoldi on Q (P̄ ⊗ P̃)).
Eigen::VectorXd full_resolution_z(const SmallAxes& a, const Task& task) {
  KroneckerPlannerOptions po;
  po.level = 0;
  po.coarsest = 0;
  po.solver = LevelSolver::arnoldi;
  po.tolerance = 1e-10;
  po.threads = 2;
  const PlanResult plan = plan_kronecker(a.x.chain.P, a.x.tree, a.y.chain.P, a.y.tree, task, po);
  EXPECT_EQ(plan.status, EigenStatus::converged) << plan.message;
  return plan.z;
}

QuadrotorScenario open_scenario() {
  QuadrotorScenario s;
  s.name = "open";
  s.start = {-1.2, -1.2};
  s.goal = PlanarRegion::disk({1.2, 1.2}, 0.4);
  return s;
}

TEST(QuadrotorClosedLoop, ReachesTheGoalAndIsBitIdenticalForOneAndTwoThreads) {
  const SmallAxes& a = medium_axes();
  QuadrotorLoopOptions o = fast_loop_options();
  o.threads = 1;
  const QuadrotorOuterLoop loop1(a.x, a.y, a.options, o);
  o.threads = 2;
  const QuadrotorOuterLoop loop2(a.x, a.y, a.options, o);
  const QuadrotorScenario scenario = open_scenario();
  const QuadrotorTask task =
      make_quadrotor_task(scenario, QuadrotorTaskCosts(), loop1.states(), loop1.h());
  const KroneckerOptimalPropagator policy = loop1.propagator(full_resolution_z(a, task.task));
  const QuadrotorLoopResult r1 = loop1.run_many(policy, scenario, 3, 42);
  const QuadrotorLoopResult r2 = loop2.run_many(policy, scenario, 3, 42);
  EXPECT_EQ(r1.stats.successes, 3);
  ASSERT_EQ(r1.runs.size(), r2.runs.size());
  for (std::size_t i = 0; i < r1.runs.size(); ++i) {
    const QuadrotorRun &a1 = r1.runs[i], &a2 = r2.runs[i];
    EXPECT_EQ(a1.outcome, QuadrotorOutcome::goal) << a1.message;
    EXPECT_GT(a1.replans, 1);
    // Time and path: at least the straight-line distance to the goal region, less than 3x it.
    const double straight = (scenario.goal.center - scenario.start).norm() - 0.4;
    EXPECT_GE(a1.path_length, straight);
    EXPECT_LE(a1.path_length, 3 * straight);
    EXPECT_EQ(a1.outcome, a2.outcome);
    EXPECT_EQ(a1.time, a2.time);
    EXPECT_EQ(a1.path_length, a2.path_length);
    EXPECT_EQ(a1.seed, a2.seed);
    ASSERT_EQ(a1.trajectory.size(), a2.trajectory.size());
    EXPECT_EQ(std::memcmp(a1.trajectory.data(), a2.trajectory.data(),
                          sizeof(double) * a1.trajectory.size()),
              0);
    EXPECT_EQ(std::memcmp(a1.final_state.data(), a2.final_state.data(), sizeof(double) * 12), 0);
    // The recorded trajectory starts at the start and ends at the final state, in the goal.
    EXPECT_EQ(a1.trajectory(0, 1), scenario.start.x());
    EXPECT_EQ(a1.trajectory(a1.trajectory.rows() - 1, 0), a1.time);
    EXPECT_TRUE(scenario.goal.contains(a1.final_state.head<2>()));
  }
  EXPECT_EQ(r1.stats.mean_time, r2.stats.mean_time);
  EXPECT_EQ(r1.stats.mean_path_length, r2.stats.mean_path_length);
}

TEST(QuadrotorClosedLoop, CrossingAnObstacleThatThePlanIgnoresIsDetected) {
  const SmallAxes& a = medium_axes();
  const QuadrotorOuterLoop loop(a.x, a.y, a.options, fast_loop_options());
  // Plan for the open task (no obstacle cost), run with a block on the straight line.
  const QuadrotorScenario open = open_scenario();
  const QuadrotorTask task =
      make_quadrotor_task(open, QuadrotorTaskCosts(), loop.states(), loop.h());
  const KroneckerOptimalPropagator policy = loop.propagator(full_resolution_z(a, task.task));
  QuadrotorScenario blocked = open;
  blocked.obstacles = {PlanarRegion::box({-0.4, -0.4}, {0.4, 0.4})};
  const QuadrotorLoopResult r = loop.run_many(policy, blocked, 2, 5);
  for (const QuadrotorRun& run : r.runs) {
    EXPECT_EQ(run.outcome, QuadrotorOutcome::obstacle) << run.outcome << " " << run.message;
    // Stopped on the step that entered: the final position is within one step of the box.
    EXPECT_LE(blocked.obstacles[0].distance(run.final_state.head<2>()), 0.01);
  }
  EXPECT_EQ(r.stats.obstacles, 2);
  EXPECT_EQ(r.stats.successes, 0);
  EXPECT_EQ(r.stats.mean_time, 0);
}

TEST(QuadrotorTasks, CostsFollowTheGeometryAndTheIndexConvention) {
  const SmallAxes& a = medium_axes();
  const QuadrotorOuterLoop loop(a.x, a.y, a.options, fast_loop_options());
  for (int which : {1, 2}) {
    const QuadrotorScenario s = quadrotor_scenario(which);
    s.validate(2.0);
    QuadrotorTaskCosts c;
    c.velocity = 0.5;
    const QuadrotorTask t = make_quadrotor_task(s, c, loop.states(), loop.h());
    ASSERT_EQ(t.task.q.size(), loop.states().rows());
    for (Eigen::Index n = 0; n < loop.states().rows(); n += 37) {
      const Eigen::RowVector4d x = loop.states().row(n);
      // Index n = i · ñ + k: x-axis state i = n / ñ, y-axis state k = n % ñ.
      const Eigen::Index nt = a.y.chain.states.rows();
      EXPECT_EQ(x[0], a.x.chain.states(n / nt, 0));
      EXPECT_EQ(x[2], a.y.chain.states(n % nt, 0));
      const Eigen::Vector2d p(x[0], x[2]);
      double expected = s.goal.contains(p) ? c.goal : c.free;
      for (const PlanarRegion& o : s.obstacles)
        if (o.distance(p) <= c.margin) {
          expected += c.obstacle;
          break;
        }
      expected += c.velocity * (x[1] * x[1] + x[3] * x[3]) + c.distance * s.goal.distance(p);
      const double h = loop.h();
      if (std::abs(x[0] + h * x[1]) > 2.0 || std::abs(x[2] + h * x[3]) > 2.0) expected += c.leaving;
      EXPECT_DOUBLE_EQ(t.task.q[n], expected);
    }
  }
}

TEST(QuadrotorOuterLoop, BadOptionsThrowNamingTheField) {
  const SmallAxes& a = small_axes();
  const auto expect_error = [&](QuadrotorLoopOptions o, const std::string& field) {
    try {
      const QuadrotorOuterLoop loop(a.x, a.y, a.options, o);
      ADD_FAILURE() << "no error for " << field;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  };
  QuadrotorLoopOptions o;
  o.replan_interval = 2.0;  // > τ = 1.2
  expect_error(o, "QuadrotorLoopOptions.replan_interval");
  o = QuadrotorLoopOptions();
  o.replan_interval = 0.2005;  // not a multiple of dt
  expect_error(o, "QuadrotorLoopOptions.replan_interval");
  o = QuadrotorLoopOptions();
  o.command_step = 0.5;
  expect_error(o, "QuadrotorLoopOptions.command_step");
  o = QuadrotorLoopOptions();
  o.max_tilt = 0;
  expect_error(o, "QuadrotorLoopOptions.max_tilt");
  o = QuadrotorLoopOptions();
  o.noise_scale = -1;
  expect_error(o, "QuadrotorLoopOptions.noise_scale");
  o = QuadrotorLoopOptions();
  o.threads = -1;
  expect_error(o, "QuadrotorLoopOptions.threads");
  o = QuadrotorLoopOptions();
  o.rhc.k_rhc = 0;
  expect_error(o, "k_rhc");
  o = QuadrotorLoopOptions();
  o.time_limit = std::nan("");
  expect_error(o, "QuadrotorLoopOptions.time_limit");
  // Axes in the wrong order.
  EXPECT_THROW(QuadrotorOuterLoop(a.y, a.x, a.options, QuadrotorLoopOptions()), InputError);

  const QuadrotorOuterLoop loop(a.x, a.y, a.options, QuadrotorLoopOptions());
  Eigen::VectorXd z = Eigen::VectorXd::Ones(576);
  z[17] = 0;
  try {
    loop.propagator(z);
    ADD_FAILURE() << "no error for z = 0";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("z[17]"), std::string::npos) << e.what();
  }
  EXPECT_THROW(loop.propagator(Eigen::VectorXd::Ones(5)), InputError);
  EXPECT_THROW(kronecker_passive_law(loop.passive_x(), loop.passive_y(),
                                     Eigen::Vector4d(std::nan(""), 0, 0, 0)),
               InputError);
  // A state no axis sample is reachable from: a planning error naming the axis.
  try {
    kronecker_passive_law(loop.passive_x(), loop.passive_y(), Eigen::Vector4d(0, 0, 30, 0));
    ADD_FAILURE() << "no error far outside the grid";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("y axis"), std::string::npos) << e.what();
  }
  const KroneckerOptimalPropagator policy = loop.propagator(Eigen::VectorXd::Ones(576));
  EXPECT_THROW(policy.law_after(Eigen::VectorXd::Ones(576) / 576, 0), InputError);
  QuadrotorScenario s = open_scenario();
  s.obstacles = {PlanarRegion::box({-1.5, -1.5}, {-1.0, -1.0})};  // covers the start
  EXPECT_THROW(loop.run(policy, s, 1), InputError);
  s = open_scenario();
  s.start = {3, 0};
  EXPECT_THROW(loop.run(policy, s, 1), InputError);
  EXPECT_THROW(loop.run_many(policy, open_scenario(), 0, 1), InputError);
  EXPECT_THROW(PlanarRegion::box({1, 0}, {0, 1}), InputError);
  EXPECT_THROW(PlanarRegion::disk({0, 0}, -1), InputError);
  EXPECT_THROW(quadrotor_scenario(3), InputError);
  QuadrotorTaskCosts c;
  c.goal = 2;  // > free
  try {
    c.validate();
    ADD_FAILURE() << "no error for goal > free";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("QuadrotorTaskCosts.goal"), std::string::npos);
  }
}

}  // namespace
}  // namespace dwplan
