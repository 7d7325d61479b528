// Dynamics models and their one-step moments (paper Section III-A, eqs. mean_dyn, Cov_dyn).
#include "dwplan/chain/dynamics.hpp"

#include <Eigen/Eigenvalues>
#include <unsupported/Eigen/MatrixFunctions>

#include <cmath>
#include <limits>

#include "dwplan/error.hpp"
#include "dwplan/world/state_set.hpp"

namespace dwplan {

Dynamics::Dynamics(double sigma) : sigma_(sigma) {
  DWPLAN_REQUIRE(std::isfinite(sigma) && sigma > 0,
                 "Dynamics: sigma = " << sigma << " must be finite and > 0");
}

Eigen::MatrixXd Dynamics::drift_jacobian(const Eigen::VectorXd& x) const {
  const int d = state_dim();
  Eigen::MatrixXd jac(d, d);
  Eigen::VectorXd xp = x, xm = x;
  for (int i = 0; i < d; ++i) {
    const double step = 1e-6 * std::max(1.0, std::abs(x[i]));
    xp[i] = x[i] + step;
    xm[i] = x[i] - step;
    // Divide by the step actually taken (xp − xm is exact in floating point only up to rounding).
    jac.col(i) = (drift(xp) - drift(xm)) / (xp[i] - xm[i]);
    xp[i] = x[i];
    xm[i] = x[i];
  }
  return jac;
}

bool has_full_rank(const Eigen::MatrixXd& s) {
  DWPLAN_DEMAND(s.rows() == s.cols() && s.rows() > 0, "rows=" << s.rows() << " cols=" << s.cols());
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(s, Eigen::EigenvaluesOnly);
  if (eig.info() != Eigen::Success) return false;
  const Eigen::VectorXd& lambda = eig.eigenvalues();  // ascending
  const double lmax = lambda[lambda.size() - 1];
  const double tol = static_cast<double>(s.rows()) * std::numeric_limits<double>::epsilon() * lmax;
  return lmax > 0 && lambda[0] > tol;
}

namespace {

void check_step_and_state(const Dynamics& dynamics, const Eigen::VectorXd& x, double h,
                          const char* what, const char* step_name) {
  DWPLAN_REQUIRE(std::isfinite(h) && h > 0,
                 what << ": " << step_name << " = " << h << " must be finite and > 0");
  DWPLAN_REQUIRE(x.size() == dynamics.state_dim(), what << ": state has " << x.size()
                                                        << " entries, the dynamics' state_dim is "
                                                        << dynamics.state_dim());
  for (Eigen::Index i = 0; i < x.size(); ++i)
    DWPLAN_REQUIRE(std::isfinite(x[i]),
                   what << ": state entry " << i << " = " << x[i] << " is not finite");
}

Eigen::MatrixXd checked_input_matrix(const Dynamics& dynamics, const Eigen::VectorXd& x,
                                     const char* what) {
  Eigen::MatrixXd g = dynamics.input_matrix(x);
  DWPLAN_REQUIRE(g.rows() == dynamics.state_dim() && g.cols() == dynamics.input_dim(),
                 what << ": input_matrix is " << g.rows() << " x " << g.cols() << ", expected "
                      << dynamics.state_dim() << " x " << dynamics.input_dim());
  DWPLAN_REQUIRE(g.allFinite(), what << ": input_matrix has non-finite entries");
  return g;
}

}  // namespace

Moments linearized_moments(const Dynamics& dynamics, const Eigen::VectorXd& x, double tau) {
  check_step_and_state(dynamics, x, tau, "linearized_moments", "tau");
  const int d = dynamics.state_dim();
  const Eigen::MatrixXd a = dynamics.drift_jacobian(x);
  DWPLAN_REQUIRE(a.rows() == d && a.cols() == d && a.allFinite(),
                 "linearized_moments: drift_jacobian is " << a.rows() << " x " << a.cols()
                                                          << " (expected " << d << " x " << d
                                                          << ", finite)");
  const Eigen::VectorXd f = dynamics.drift(x);
  DWPLAN_REQUIRE(f.size() == d && f.allFinite(), "linearized_moments: drift has "
                                                     << f.size() << " entries (expected " << d
                                                     << ", finite)");
  const Eigen::MatrixXd g = checked_input_matrix(dynamics, x, "linearized_moments");
  const Eigen::MatrixXd b = dynamics.sigma() * g;
  const Eigen::VectorXd c = f - a * x;

  // Mean: exp([[A, c], [0, 0]] τ).
  Eigen::MatrixXd m = Eigen::MatrixXd::Zero(d + 1, d + 1);
  m.topLeftCorner(d, d) = a * tau;
  m.topRightCorner(d, 1) = c * tau;
  const Eigen::MatrixXd em = m.exp();
  Moments out;
  out.mean = em.topLeftCorner(d, d) * x + em.topRightCorner(d, 1);

  // Covariance (Van Loan 1978): exp([[−A, B Bᵀ], [0, Aᵀ]] τ) = [[F11, F12], [0, F22]],
  // F22 = e^{Aᵀτ}, F12 = e^{−Aτ} Σ(τ)  →  Σ(τ) = F22ᵀ F12.
  Eigen::MatrixXd v = Eigen::MatrixXd::Zero(2 * d, 2 * d);
  v.topLeftCorner(d, d) = -a * tau;
  v.topRightCorner(d, d) = (b * b.transpose()) * tau;
  v.bottomRightCorner(d, d) = a.transpose() * tau;
  const Eigen::MatrixXd ev = v.exp();
  const Eigen::MatrixXd sigma = ev.bottomRightCorner(d, d).transpose() * ev.topRightCorner(d, d);
  out.cov = 0.5 * (sigma + sigma.transpose());
  DWPLAN_REQUIRE(
      out.mean.allFinite() && out.cov.allFinite(),
      "linearized_moments: non-finite moments for tau = " << tau << " (is ‖A τ‖ too large?)");
  return out;
}

Moments one_step_moments(const Dynamics& dynamics, const Eigen::VectorXd& x, double h) {
  check_step_and_state(dynamics, x, h, "one_step_moments", "h");
  const Eigen::MatrixXd g = checked_input_matrix(dynamics, x, "one_step_moments");
  Eigen::MatrixXd ggt = g * g.transpose();
  if (!has_full_rank(ggt)) return linearized_moments(dynamics, x, h);
  const Eigen::VectorXd f = dynamics.drift(x);
  DWPLAN_REQUIRE(f.size() == dynamics.state_dim() && f.allFinite(),
                 "one_step_moments: drift has " << f.size() << " entries (expected "
                                                << dynamics.state_dim() << ", finite)");
  Moments out;
  out.mean = x + h * f;
  out.cov = (h * dynamics.sigma() * dynamics.sigma()) * ggt;
  return out;
}

// ---- SingleIntegrator ----------------------------------------------------------------------

SingleIntegrator::SingleIntegrator(int dim, double sigma) : Dynamics(sigma), dim_(dim) {
  DWPLAN_REQUIRE(dim >= 1 && dim <= kMaxStateDim,
                 "SingleIntegrator: dim = " << dim << " must be in 1.." << kMaxStateDim);
}
Eigen::VectorXd SingleIntegrator::drift(const Eigen::VectorXd& x) const {
  return Eigen::VectorXd::Zero(x.size());
}
Eigen::MatrixXd SingleIntegrator::drift_jacobian(const Eigen::VectorXd&) const {
  return Eigen::MatrixXd::Zero(dim_, dim_);
}
Eigen::MatrixXd SingleIntegrator::input_matrix(const Eigen::VectorXd&) const {
  return Eigen::MatrixXd::Identity(dim_, dim_);
}

// ---- DoubleIntegrator ----------------------------------------------------------------------

DoubleIntegrator::DoubleIntegrator(double gain, double sigma) : Dynamics(sigma), gain_(gain) {
  DWPLAN_REQUIRE(std::isfinite(gain) && gain != 0,
                 "DoubleIntegrator: gain = " << gain << " must be finite and nonzero");
}
Eigen::VectorXd DoubleIntegrator::drift(const Eigen::VectorXd& x) const {
  return Eigen::Vector2d(x[1], 0.0);
}
Eigen::MatrixXd DoubleIntegrator::drift_jacobian(const Eigen::VectorXd&) const {
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(2, 2);
  a(0, 1) = 1.0;
  return a;
}
Eigen::MatrixXd DoubleIntegrator::input_matrix(const Eigen::VectorXd&) const {
  Eigen::MatrixXd g(2, 1);
  g << 0.0, gain_;
  return g;
}

// ---- LinearDynamics ------------------------------------------------------------------------

LinearDynamics::LinearDynamics(Eigen::MatrixXd a, Eigen::VectorXd c, Eigen::MatrixXd g,
                               double sigma)
    : Dynamics(sigma), a_(std::move(a)), c_(std::move(c)), g_(std::move(g)) {
  const Eigen::Index d = a_.rows();
  DWPLAN_REQUIRE(d >= 1 && d <= kMaxStateDim && a_.cols() == d,
                 "LinearDynamics: A is " << a_.rows() << " x " << a_.cols()
                                         << ", must be square with 1.." << kMaxStateDim << " rows");
  DWPLAN_REQUIRE(c_.size() == d,
                 "LinearDynamics: c has " << c_.size() << " entries, A has " << d << " rows");
  DWPLAN_REQUIRE(g_.rows() == d && g_.cols() >= 1,
                 "LinearDynamics: G is " << g_.rows() << " x " << g_.cols() << ", must have " << d
                                         << " rows and at least one column");
  DWPLAN_REQUIRE(a_.allFinite() && c_.allFinite() && g_.allFinite(),
                 "LinearDynamics: A, c and G must be finite");
}
Eigen::VectorXd LinearDynamics::drift(const Eigen::VectorXd& x) const { return a_ * x + c_; }
Eigen::MatrixXd LinearDynamics::drift_jacobian(const Eigen::VectorXd&) const { return a_; }
Eigen::MatrixXd LinearDynamics::input_matrix(const Eigen::VectorXd&) const { return g_; }

}  // namespace dwplan
