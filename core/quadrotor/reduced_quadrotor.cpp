#include "dwplan/quadrotor/reduced_quadrotor.hpp"

#include <cmath>

#include "dwplan/chain/dynamics.hpp"
#include "dwplan/error.hpp"

namespace dwplan {

const char* to_string(QuadrotorAxis axis) {
  switch (axis) {
    case QuadrotorAxis::x:
      return "x";
    case QuadrotorAxis::y:
      return "y";
    case QuadrotorAxis::z:
      return "z";
  }
  return "?";
}

ChainOptions ReducedAxisOptions::default_chain() {
  ChainOptions c;
  c.h = 0.6;
  c.allow_self_loops = true;
  return c;
}

TreeOptions ReducedAxisOptions::default_tree() {
  TreeOptions t;
  t.precision = 4e-4;
  return t;
}

void ReducedAxisOptions::validate() const {
  DWPLAN_REQUIRE(positions >= 2, "ReducedAxisOptions.positions = " << positions << " must be >= 2");
  DWPLAN_REQUIRE(velocities >= 2,
                 "ReducedAxisOptions.velocities = " << velocities << " must be >= 2");
  DWPLAN_REQUIRE(static_cast<std::int64_t>(positions) * velocities <= 100000,
                 "ReducedAxisOptions: positions x velocities = "
                     << static_cast<std::int64_t>(positions) * velocities << " must be <= 100000");
  DWPLAN_REQUIRE(
      std::isfinite(position_half_width) && position_half_width > 0,
      "ReducedAxisOptions.position_half_width = " << position_half_width << " must be > 0");
  DWPLAN_REQUIRE(
      std::isfinite(velocity_half_width) && velocity_half_width > 0,
      "ReducedAxisOptions.velocity_half_width = " << velocity_half_width << " must be > 0");
  DWPLAN_REQUIRE(std::isfinite(g) && g > 0, "ReducedAxisOptions.g = " << g << " must be > 0");
  DWPLAN_REQUIRE(std::isfinite(sigma) && sigma > 0,
                 "ReducedAxisOptions.sigma = " << sigma << " must be > 0");
  chain.validate();
  tree.validate();
}

double axis_gain(QuadrotorAxis axis, double g) { return axis == QuadrotorAxis::y ? -g : g; }

StateSet reduced_axis_grid(const ReducedAxisOptions& options) {
  options.validate();
  return grid_states(Eigen::Vector2d(-options.position_half_width, -options.velocity_half_width),
                     Eigen::Vector2d(options.position_half_width, options.velocity_half_width),
                     {options.positions, options.velocities});
}

ReducedAxis build_reduced_axis(QuadrotorAxis axis, const ReducedAxisOptions& options) {
  options.validate();
  ReducedAxis out;
  out.axis = axis;
  out.gain = axis_gain(axis, options.g);
  const StateSet states = reduced_axis_grid(options);
  const DoubleIntegrator dynamics(out.gain, options.sigma);
  out.chain = build_markov_chain(states, dynamics, nullptr, options.chain);
  for (Eigen::Index n = 0; n < out.chain.P.rows(); ++n) {
    if (out.chain.P.row(n).nonZeros() == 1 && out.chain.P.coeff(n, n) == 1.0)
      out.absorbing.push_back(n);
  }
  const Eigen::MatrixXd coordinates = out.chain.states;
  out.tree = DiffusionWaveletTree::build(out.chain.P, options.tree, &coordinates);
  return out;
}

}  // namespace dwplan
