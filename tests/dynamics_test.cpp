// Dynamics models and one-step moments (paper Section III-A, eqs. mean_dyn, Cov_dyn).
#include "dwplan/chain/dynamics.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "dwplan/error.hpp"

namespace dwplan {
namespace {

constexpr double kEps = std::numeric_limits<double>::epsilon();

double rel_diff(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).norm() / std::max(b.norm(), std::numeric_limits<double>::min());
}

TEST(Dynamics, SingleIntegratorEulerMoments) {
  for (int d : {1, 2, 5, 12}) {
    const SingleIntegrator dyn(d, 1.7);
    const Eigen::VectorXd x = Eigen::VectorXd::LinSpaced(d, -1.0, 2.0);
    const double h = 0.01;
    const Moments m = one_step_moments(dyn, x, h);
    EXPECT_EQ(m.mean, x);
    const Eigen::MatrixXd expected = h * 1.7 * 1.7 * Eigen::MatrixXd::Identity(d, d);
    EXPECT_LE(rel_diff(m.cov, expected), 4 * kEps) << "d = " << d;
  }
}

TEST(Dynamics, DoubleIntegratorClosedForm) {
  // Σ = g²σ² [[h³/3, h²/2], [h²/2, h]], μ = (r + h v, v), by the exact linearized moments.
  for (double g : {9.81, -2.0}) {
    for (double h : {0.01, 0.1, 1.0}) {
      const DoubleIntegrator dyn(g, 0.5);
      const Eigen::Vector2d x(0.3, -1.2);
      const Moments m = one_step_moments(dyn, x, h);
      Eigen::Matrix2d expected;
      expected << h * h * h / 3, h * h / 2, h * h / 2, h;
      expected *= g * g * 0.25;
      EXPECT_LE(rel_diff(m.cov, expected), 64 * kEps) << "g=" << g << " h=" << h;
      EXPECT_LE(rel_diff(m.mean, Eigen::Vector2d(0.3 - 1.2 * h, -1.2)), 16 * kEps);
      EXPECT_EQ(m.cov, m.cov.transpose());
    }
  }
}

// Independent reference: RK4 on dμ/dt = Aμ + c, dΣ/dt = AΣ + ΣAᵀ + BBᵀ with many steps.
Moments rk4_moments(const Eigen::MatrixXd& a, const Eigen::VectorXd& c, const Eigen::MatrixXd& bbt,
                    const Eigen::VectorXd& x0, double tau, int steps) {
  const Eigen::Index d = a.rows();
  Eigen::VectorXd mu = x0;
  Eigen::MatrixXd s = Eigen::MatrixXd::Zero(d, d);
  const double dt = tau / steps;
  auto fm = [&](const Eigen::VectorXd& m) -> Eigen::VectorXd { return a * m + c; };
  auto fs = [&](const Eigen::MatrixXd& S) -> Eigen::MatrixXd {
    return a * S + S * a.transpose() + bbt;
  };
  for (int k = 0; k < steps; ++k) {
    const Eigen::VectorXd k1 = fm(mu), k2 = fm(mu + 0.5 * dt * k1), k3 = fm(mu + 0.5 * dt * k2),
                          k4 = fm(mu + dt * k3);
    mu += dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
    const Eigen::MatrixXd l1 = fs(s), l2 = fs(s + 0.5 * dt * l1), l3 = fs(s + 0.5 * dt * l2),
                          l4 = fs(s + dt * l3);
    s += dt / 6 * (l1 + 2 * l2 + 2 * l3 + l4);
  }
  return {mu, s};
}

TEST(Dynamics, LinearSystemMatchesRk4) {
  Eigen::MatrixXd a(3, 3);
  a << -0.5, 1.0, 0.2, -1.0, -0.3, 0.0, 0.4, 0.1, -2.0;
  const Eigen::Vector3d c(0.3, -0.7, 1.1);
  Eigen::MatrixXd g(3, 1);
  g << 0.0, 0.0, 1.5;  // G Gᵀ singular → linearized moments
  const double sigma = 0.8, tau = 0.7;
  const LinearDynamics dyn(a, c, g, sigma);
  const Eigen::Vector3d x(1.0, -2.0, 0.5);
  const Moments m = one_step_moments(dyn, x, tau);
  const Moments ref = rk4_moments(a, c, sigma * sigma * g * g.transpose(), x, tau, 4000);
  // RK4 global error O(dt⁴) ≈ (1.75e-4)⁴ ≪ 1e-10.
  EXPECT_LE(rel_diff(m.mean, ref.mean), 1e-10);
  EXPECT_LE(rel_diff(m.cov, ref.cov), 1e-10);
  // Controllable (A, B): Σ(τ) is positive definite although G Gᵀ is singular.
  EXPECT_TRUE(has_full_rank(m.cov));
}

TEST(Dynamics, FullRankLinearSystemUsesEulerForm) {
  Eigen::MatrixXd a(2, 2);
  a << 0.0, 1.0, -4.0, -0.2;
  const Eigen::Vector2d c(0.1, 0.2);
  const Eigen::MatrixXd g = Eigen::MatrixXd::Identity(2, 2) * 0.5;
  const LinearDynamics dyn(a, c, g, 2.0);
  const Eigen::Vector2d x(0.4, -0.3);
  const double h = 0.05;
  const Moments m = one_step_moments(dyn, x, h);
  EXPECT_LE(rel_diff(m.mean, x + h * (a * x + c)), 4 * kEps);
  EXPECT_LE(rel_diff(m.cov, h * 4.0 * g * g.transpose()), 4 * kEps);
  // The exact linearized moments differ from Euler by O(h²).
  const Moments exact = linearized_moments(dyn, x, h);
  const Moments ref = rk4_moments(a, c, 4.0 * g * g.transpose(), x, h, 1000);
  EXPECT_LE(rel_diff(exact.cov, ref.cov), 1e-11);
  EXPECT_LE(rel_diff(exact.mean, ref.mean), 1e-11);
  EXPECT_GT(rel_diff(m.cov, exact.cov), 1e-4);
}

// A nonlinear model with an analytic Jacobian, to check the finite-difference default.
class Pendulum3 : public Dynamics {
 public:
  Pendulum3() : Dynamics(1.0) {}
  int state_dim() const override { return 3; }
  int input_dim() const override { return 1; }
  Eigen::VectorXd drift(const Eigen::VectorXd& x) const override {
    return Eigen::Vector3d(x[1], -std::sin(x[0]) - 0.1 * x[1] * x[2], std::exp(0.3 * x[0]));
  }
  Eigen::MatrixXd input_matrix(const Eigen::VectorXd&) const override {
    return Eigen::Vector3d(0, 1, 0);
  }
  Eigen::MatrixXd analytic_jacobian(const Eigen::VectorXd& x) const {
    Eigen::MatrixXd j(3, 3);
    j << 0, 1, 0, -std::cos(x[0]), -0.1 * x[2], -0.1 * x[1], 0.3 * std::exp(0.3 * x[0]), 0, 0;
    return j;
  }
};

TEST(Dynamics, FiniteDifferenceJacobianMatchesAnalytic) {
  const Pendulum3 dyn;
  for (const Eigen::Vector3d& x :
       {Eigen::Vector3d(0.3, -1.0, 2.0), Eigen::Vector3d(120.0, 5.0, -3.0)}) {
    const Eigen::MatrixXd fd = dyn.drift_jacobian(x);
    const Eigen::MatrixXd exact = dyn.analytic_jacobian(x);
    // Central differences: O(step²) truncation + O(ε/step) round-off ≈ 1e-9 relative here.
    EXPECT_LE((fd - exact).cwiseAbs().maxCoeff(), 1e-7 * std::max(1.0, exact.norm()))
        << fd << "\nvs\n"
        << exact;
  }
}

TEST(Dynamics, RankTest) {
  EXPECT_TRUE(has_full_rank(Eigen::MatrixXd::Identity(3, 3)));
  EXPECT_TRUE(has_full_rank(1e-200 * Eigen::MatrixXd::Identity(3, 3)));  // scale-invariant
  Eigen::MatrixXd s = Eigen::MatrixXd::Zero(2, 2);
  EXPECT_FALSE(has_full_rank(s));
  s(0, 0) = 1.0;
  EXPECT_FALSE(has_full_rank(s));
  s(1, 1) = 1e-17;  // below d·ε·λ_max
  EXPECT_FALSE(has_full_rank(s));
  s(1, 1) = 1e-12;
  EXPECT_TRUE(has_full_rank(s));
}

TEST(Dynamics, BadInputsThrow) {
  EXPECT_THROW(SingleIntegrator(2, 0.0), InputError);
  EXPECT_THROW(SingleIntegrator(2, -1.0), InputError);
  EXPECT_THROW(SingleIntegrator(2, std::nan("")), InputError);
  EXPECT_THROW(SingleIntegrator(2, std::numeric_limits<double>::infinity()), InputError);
  EXPECT_THROW(SingleIntegrator(0, 1.0), InputError);
  EXPECT_THROW(SingleIntegrator(13, 1.0), InputError);
  EXPECT_THROW(DoubleIntegrator(0.0, 1.0), InputError);
  EXPECT_THROW(DoubleIntegrator(1.0, 0.0), InputError);
  EXPECT_THROW(LinearDynamics(Eigen::MatrixXd::Zero(2, 3), Eigen::VectorXd::Zero(2),
                              Eigen::MatrixXd::Identity(2, 2), 1.0),
               InputError);
  EXPECT_THROW(LinearDynamics(Eigen::MatrixXd::Zero(2, 2), Eigen::VectorXd::Zero(3),
                              Eigen::MatrixXd::Identity(2, 2), 1.0),
               InputError);
  EXPECT_THROW(LinearDynamics(Eigen::MatrixXd::Zero(2, 2), Eigen::VectorXd::Zero(2),
                              Eigen::MatrixXd::Identity(3, 2), 1.0),
               InputError);

  const SingleIntegrator dyn(2, 1.0);
  const Eigen::Vector2d x(0, 0);
  EXPECT_THROW(one_step_moments(dyn, x, 0.0), InputError);
  EXPECT_THROW(one_step_moments(dyn, x, -0.1), InputError);
  EXPECT_THROW(one_step_moments(dyn, x, std::nan("")), InputError);
  EXPECT_THROW(one_step_moments(dyn, Eigen::Vector3d(0, 0, 0), 0.1), InputError);
  EXPECT_THROW(one_step_moments(dyn, Eigen::Vector2d(0, std::nan("")), 0.1), InputError);
  EXPECT_THROW(linearized_moments(dyn, x, 0.0), InputError);
  try {
    one_step_moments(dyn, x, -0.5);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("h = -0.5"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace dwplan
