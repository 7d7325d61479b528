#include "dwplan/quadrotor/quadrotor.hpp"

#include <Eigen/Dense>

#include <cmath>

#include "dwplan/error.hpp"

namespace dwplan {
namespace {

using I = QuadrotorIndex;

void require_nonnegative(double value, const char* field) {
  DWPLAN_REQUIRE(std::isfinite(value) && value >= 0,
                 field << " = " << value << " must be finite and >= 0");
}

void require_positive(double value, const char* field) {
  DWPLAN_REQUIRE(std::isfinite(value) && value > 0,
                 field << " = " << value << " must be finite and > 0");
}

}  // namespace

void QuadrotorParameters::validate() const {
  require_positive(mass, "QuadrotorParameters.mass");
  require_positive(arm, "QuadrotorParameters.arm");
  require_nonnegative(moment, "QuadrotorParameters.moment");
  require_positive(inertia[0], "QuadrotorParameters.inertia[0]");
  require_positive(inertia[1], "QuadrotorParameters.inertia[1]");
  require_positive(inertia[2], "QuadrotorParameters.inertia[2]");
  require_positive(g, "QuadrotorParameters.g");
}

void InnerLoopGains::validate() const {
  require_nonnegative(kp_z, "InnerLoopGains.kp_z");
  require_nonnegative(kd_z, "InnerLoopGains.kd_z");
  require_nonnegative(kp_roll, "InnerLoopGains.kp_roll");
  require_nonnegative(kd_roll, "InnerLoopGains.kd_roll");
  require_nonnegative(kp_pitch, "InnerLoopGains.kp_pitch");
  require_nonnegative(kd_pitch, "InnerLoopGains.kd_pitch");
  require_nonnegative(kp_yaw, "InnerLoopGains.kp_yaw");
  require_nonnegative(kd_yaw, "InnerLoopGains.kd_yaw");
}

void QuadrotorSimOptions::validate() const {
  DWPLAN_REQUIRE(std::isfinite(dt) && dt > 0 && dt <= 0.01,
                 "QuadrotorSimOptions.dt = " << dt << " must be in (0, 0.01]");
  require_nonnegative(sigma_velocity, "QuadrotorSimOptions.sigma_velocity");
  require_nonnegative(sigma_rate, "QuadrotorSimOptions.sigma_rate");
}

QuadrotorInputs rotor_forces_to_inputs(const QuadrotorParameters& params,
                                       const Eigen::Vector4d& forces) {
  params.validate();
  Eigen::Matrix<double, 3, 4> mix;
  mix << 0, 1, 0, -1, -1, 0, 1, 0, params.moment, -params.moment, params.moment, -params.moment;
  QuadrotorInputs u;
  u.thrust = forces.sum();
  u.moments = params.arm * (mix * forces);
  return u;
}

QuadrotorState quadrotor_derivative(const QuadrotorParameters& params, const QuadrotorState& x,
                                    const QuadrotorInputs& u) {
  DWPLAN_REQUIRE(x.allFinite(), "quadrotor_derivative: the state is not finite");
  const double phi = x[I::roll], theta = x[I::pitch], psi = x[I::yaw];
  const double cphi = std::cos(phi), sphi = std::sin(phi);
  const double cth = std::cos(theta), sth = std::sin(theta);
  const double cpsi = std::cos(psi), spsi = std::sin(psi);
  DWPLAN_REQUIRE(std::abs(cphi) > 1e-9,
                 "quadrotor_derivative: roll = " << phi << " makes the Euler-rate map singular");
  QuadrotorState dx;
  dx.segment<3>(I::x) = x.segment<3>(I::vx);
  const Eigen::Vector3d thrust_dir(cpsi * sth + cth * sphi * spsi, spsi * sth - cpsi * cth * sphi,
                                   cphi * cth);
  dx.segment<3>(I::vx) = (u.thrust / params.mass) * thrust_dir;
  dx[I::vz] -= params.g;
  Eigen::Matrix3d W;
  W << cth, 0, -cphi * sth, 0, 1, sphi, sth, 0, cphi * cth;
  const Eigen::Vector3d omega = x.segment<3>(I::p);
  dx.segment<3>(I::roll) = W.partialPivLu().solve(omega);
  const Eigen::Vector3d I_omega = params.inertia.cwiseProduct(omega);
  dx.segment<3>(I::p) = (u.moments - omega.cross(I_omega)).cwiseQuotient(params.inertia);
  return dx;
}

QuadrotorInputs inner_loop(const QuadrotorParameters& params, const InnerLoopGains& gains,
                           const QuadrotorState& x, const AttitudeCommand& command) {
  QuadrotorInputs u;
  const double T_d = gains.kp_z * (command.altitude - x[I::z]) - gains.kd_z * x[I::vz];
  u.thrust = params.mass * params.g + T_d;
  const Eigen::Vector3d angular_acceleration(
      gains.kp_roll * (command.roll - x[I::roll]) - gains.kd_roll * x[I::p],
      gains.kp_pitch * (command.pitch - x[I::pitch]) - gains.kd_pitch * x[I::q],
      gains.kp_yaw * (command.yaw - x[I::yaw]) - gains.kd_yaw * x[I::r]);
  u.moments = params.inertia.cwiseProduct(angular_acceleration);
  return u;
}

QuadrotorSimulator::QuadrotorSimulator(QuadrotorParameters params, InnerLoopGains gains,
                                       QuadrotorSimOptions options, const QuadrotorState& initial)
    : params_(params), gains_(gains), options_(options), x_(initial), rng_(options.seed) {
  params_.validate();
  gains_.validate();
  options_.validate();
  DWPLAN_REQUIRE(initial.allFinite(), "QuadrotorSimulator: the initial state is not finite");
  DWPLAN_REQUIRE(
      std::abs(initial[I::roll]) < M_PI / 2,
      "QuadrotorSimulator: initial roll = " << initial[I::roll] << " must be in (-pi/2, pi/2)");
}

void QuadrotorSimulator::advance(const AttitudeCommand& command, double duration) {
  DWPLAN_REQUIRE(std::isfinite(duration) && duration >= 0,
                 "QuadrotorSimulator::advance: duration = " << duration << " must be >= 0");
  const double t_end = t_ + duration;
  while (t_ < t_end) {
    double h = options_.dt;
    if (t_ + h > t_end - 1e-12 * std::max(1.0, t_end)) h = t_end - t_;
    if (h <= 0) break;
    // The inner loop is part of the continuous closed loop: evaluated at every RK4 stage.
    auto f = [&](const QuadrotorState& x) {
      return quadrotor_derivative(params_, x, inner_loop(params_, gains_, x, command));
    };
    const QuadrotorState k1 = f(x_);
    const QuadrotorState k2 = f(x_ + 0.5 * h * k1);
    const QuadrotorState k3 = f(x_ + 0.5 * h * k2);
    const QuadrotorState k4 = f(x_ + h * k3);
    x_ += (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    if (options_.sigma_velocity > 0 || options_.sigma_rate > 0) {
      const double s = std::sqrt(h);
      for (int k = 0; k < 3; ++k) x_[I::vx + k] += options_.sigma_velocity * s * normal_(rng_);
      for (int k = 0; k < 3; ++k) x_[I::p + k] += options_.sigma_rate * s * normal_(rng_);
    }
    t_ += h;
    DWPLAN_REQUIRE(x_.allFinite() && std::abs(x_[I::roll]) < M_PI / 2,
                   "QuadrotorSimulator: the state left the model's domain at t = "
                       << t_ << " (roll = " << x_[I::roll] << ")");
  }
  t_ = t_end;
}

Eigen::Vector4d QuadrotorSimulator::planar_state() const {
  return Eigen::Vector4d(x_[I::x], x_[I::vx], x_[I::y], x_[I::vy]);
}

}  // namespace dwplan
