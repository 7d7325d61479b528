// The quadrotor's reduced model (per-axis chains and trees, Section VI-B).
#include <gtest/gtest.h>

#include <cmath>

#include "dwplan/error.hpp"
#include "dwplan/quadrotor/quadrotor.hpp"
#include "dwplan/quadrotor/reduced_quadrotor.hpp"

namespace dwplan {
namespace {

TEST(ReducedQuadrotor, AxisChainsOnThePaperGrid) {
  ReducedAxisOptions o;
  o.chain.threads = 2;
  o.tree.threads = 2;
  const ReducedAxis x = build_reduced_axis(QuadrotorAxis::x, o);
  const ReducedAxis y = build_reduced_axis(QuadrotorAxis::y, o);
  EXPECT_EQ(x.gain, 9.81);
  EXPECT_EQ(y.gain, -9.81);
  ASSERT_EQ(x.chain.P.rows(), 200);
  ASSERT_EQ(x.chain.states.cols(), 2);
  // The grid: 20 positions × 10 velocities on [−2, 2] × [−1, 1], positions slowest.
  EXPECT_EQ(x.chain.states(0, 0), -2.0);
  EXPECT_EQ(x.chain.states(0, 1), -1.0);
  EXPECT_EQ(x.chain.states(9, 1), 1.0);
  EXPECT_EQ(x.chain.states(10, 0), -2.0 + 4.0 / 19);
  EXPECT_EQ(x.chain.states(199, 0), 2.0);
  for (Eigen::Index n = 0; n < 200; ++n) EXPECT_NEAR(x.chain.P.row(n).sum(), 1.0, 1e-12);
  // The covariance depends on gain² only: both axes have the same chain.
  EXPECT_EQ((Eigen::MatrixXd(x.chain.P) - Eigen::MatrixXd(y.chain.P)).cwiseAbs().maxCoeff(), 0);
  // A few corner states leave the arena (absorbing), not more than the fast boundary ones.
  EXPECT_LE(x.absorbing.size(), 10u);
  for (std::int64_t n : x.absorbing) {
    EXPECT_EQ(std::abs(x.chain.states(n, 0)), 2.0) << "state " << n;
    EXPECT_GT(x.chain.states(n, 0) * x.chain.states(n, 1), 0) << "moving outward, state " << n;
  }
  // Interior rows are well connected (≥ 10 neighbours) and the tree compresses to a few dozen
  // bases per axis at level 4 (the paper's 1,444 = 38² product bases).
  EXPECT_GE(x.chain.summary.nnz_row_median, 10);
  ASSERT_GE(x.tree.levels(), 5);
  EXPECT_GE(x.tree.dim(4), 30);
  EXPECT_LE(x.tree.dim(4), 45);
}

TEST(ReducedQuadrotor, BadOptionsThrowNamingTheField) {
  ReducedAxisOptions o;
  o.positions = 1;
  EXPECT_THROW(build_reduced_axis(QuadrotorAxis::x, o), InputError);
  o = ReducedAxisOptions();
  o.sigma = -1;
  try {
    o.validate();
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("ReducedAxisOptions.sigma"), std::string::npos);
  }
}

// ---- The 12-D model and its inner loop ------------------------------------------------------

using Q = QuadrotorIndex;

TEST(Quadrotor, HoverIsAnEquilibrium) {
  const QuadrotorParameters params;
  const InnerLoopGains gains;
  const QuadrotorState hover = QuadrotorState::Zero();
  const QuadrotorInputs u = inner_loop(params, gains, hover, AttitudeCommand());
  EXPECT_DOUBLE_EQ(u.thrust, params.mass * params.g);
  EXPECT_EQ(u.moments.norm(), 0.0);
  EXPECT_LE(quadrotor_derivative(params, hover, u).norm(), 1e-15);
  // Rotor forces: four equal forces m g / 4 give u1 = m g and no moment.
  const QuadrotorInputs r =
      rotor_forces_to_inputs(params, Eigen::Vector4d::Constant(params.mass * params.g / 4));
  EXPECT_NEAR(r.thrust, params.mass * params.g, 1e-15);
  EXPECT_LE(r.moments.norm(), 1e-15);
}

TEST(Quadrotor, HoverIsStableFromAPerturbation) {
  QuadrotorState x0 = QuadrotorState::Zero();
  x0[Q::z] = 0.3;
  x0[Q::vz] = -0.2;
  x0[Q::roll] = 0.1;
  x0[Q::pitch] = -0.08;
  x0[Q::yaw] = 0.05;
  x0[Q::p] = 0.5;
  x0[Q::q] = -0.4;
  QuadrotorSimulator sim(QuadrotorParameters(), InnerLoopGains(), QuadrotorSimOptions(), x0);
  sim.advance(AttitudeCommand(), 5.0);
  const QuadrotorState& x = sim.state();
  EXPECT_NEAR(sim.time(), 5.0, 1e-12);
  // Attitude (ω_n = 20) and altitude (ω_n = 4, ζ = 0.8) loops have decayed by e^{-16} or more.
  EXPECT_LE(x.segment<3>(Q::roll).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LE(x.segment<3>(Q::p).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LE(std::abs(x[Q::z]), 1e-4);
  EXPECT_LE(std::abs(x[Q::vz]), 1e-4);
  // x, y drift only while the attitude settles (no position feedback in the inner loop).
  EXPECT_LE(std::abs(x[Q::vx]) + std::abs(x[Q::vy]), 0.2);

  // With process noise the hover stays bounded (seeded, reproducible).
  QuadrotorSimOptions noisy;
  noisy.sigma_velocity = 0.05;
  noisy.sigma_rate = 0.1;
  noisy.seed = 7;
  QuadrotorSimulator a(QuadrotorParameters(), InnerLoopGains(), noisy, QuadrotorState::Zero());
  QuadrotorSimulator b(QuadrotorParameters(), InnerLoopGains(), noisy, QuadrotorState::Zero());
  double worst_angle = 0, worst_z = 0;
  for (int k = 0; k < 100; ++k) {
    a.advance(AttitudeCommand(), 0.1);
    b.advance(AttitudeCommand(), 0.1);
    worst_angle = std::max(worst_angle, a.state().segment<2>(Q::roll).cwiseAbs().maxCoeff());
    worst_z = std::max(worst_z, std::abs(a.state()[Q::z]));
  }
  EXPECT_EQ(a.state(), b.state());
  EXPECT_LE(worst_angle, 0.02);
  EXPECT_LE(worst_z, 0.1);
}

TEST(Quadrotor, CommandedPitchAndRollGiveTheReducedModelAccelerations) {
  const double g = QuadrotorParameters().g;
  for (const double angle : {0.05, -0.1}) {
    // Pitch θ_d: ẍ ≈ g θ_d (exactly g tan θ_d in steady state with the altitude held).
    AttitudeCommand pitch;
    pitch.pitch = angle;
    QuadrotorSimulator sim(QuadrotorParameters(), InnerLoopGains(), QuadrotorSimOptions(),
                           QuadrotorState::Zero());
    sim.advance(pitch, 2.0);  // attitude and altitude transients have decayed
    const double v1 = sim.state()[Q::vx];
    sim.advance(pitch, 1.0);
    const double ax = sim.state()[Q::vx] - v1;
    EXPECT_NEAR(ax / (g * std::tan(angle)), 1.0, 1e-3) << "pitch " << angle;
    EXPECT_NEAR(ax / (g * angle), 1.0, 0.01) << "pitch " << angle;
    EXPECT_LE(std::abs(sim.state()[Q::vy]), 1e-9);
    EXPECT_LE(std::abs(sim.state()[Q::z]), 0.01);  // PD altitude: small steady sag
    // Roll φ_d: ÿ ≈ −g φ_d (the sign of the paper's reduced model).
    AttitudeCommand roll;
    roll.roll = angle;
    QuadrotorSimulator rs(QuadrotorParameters(), InnerLoopGains(), QuadrotorSimOptions(),
                          QuadrotorState::Zero());
    rs.advance(roll, 2.0);
    const double w1 = rs.state()[Q::vy];
    rs.advance(roll, 1.0);
    EXPECT_NEAR((rs.state()[Q::vy] - w1) / (-g * angle), 1.0, 0.01) << "roll " << angle;
  }
}

TEST(Quadrotor, Rk4IsFourthOrder) {
  // A manoeuvre with large angles; dt and dt/2 agree to O(dt^4).
  QuadrotorState x0 = QuadrotorState::Zero();
  x0[Q::roll] = 0.4;
  x0[Q::q] = 2.0;
  x0[Q::r] = 1.0;
  AttitudeCommand cmd;
  cmd.pitch = 0.3;
  cmd.yaw = 0.5;
  cmd.altitude = 1.0;
  auto run = [&](double dt) {
    QuadrotorSimOptions o;
    o.dt = dt;
    QuadrotorSimulator s(QuadrotorParameters(), InnerLoopGains(), o, x0);
    s.advance(cmd, 0.5);
    return s.state();
  };
  const QuadrotorState a = run(4e-3), b = run(2e-3), c = run(1e-3);
  const double e1 = (a - c).norm(), e2 = (b - c).norm();
  EXPECT_GT(e1 / e2, 10.0);  // (4^4 − 1) / (2^4 − 1) = 17 for a 4th-order method
  EXPECT_LE(e2, 1e-7);
}

TEST(Quadrotor, BadInputsThrowNamingTheField) {
  QuadrotorParameters p;
  p.mass = 0;
  EXPECT_THROW(
      QuadrotorSimulator(p, InnerLoopGains(), QuadrotorSimOptions(), QuadrotorState::Zero()),
      InputError);
  QuadrotorSimOptions o;
  o.dt = 0.1;
  try {
    QuadrotorSimulator(QuadrotorParameters(), InnerLoopGains(), o, QuadrotorState::Zero());
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("QuadrotorSimOptions.dt"), std::string::npos);
  }
  QuadrotorSimulator s(QuadrotorParameters(), InnerLoopGains(), QuadrotorSimOptions(),
                       QuadrotorState::Zero());
  EXPECT_THROW(s.advance(AttitudeCommand(), -1.0), InputError);
  QuadrotorState bad = QuadrotorState::Zero();
  bad[Q::roll] = M_PI / 2;
  EXPECT_THROW(quadrotor_derivative(QuadrotorParameters(), bad, QuadrotorInputs()), InputError);
}

}  // namespace
}  // namespace dwplan
