#pragma once
// Control-affine stochastic dynamics  dx = f(x) dt + G(x) (u dt + σ dw)   (paper eq. conti_dyn)
// and the one-step moments μ(h), Σ(h) of the passive (u = 0) process that the Markov chain
// matches (paper Section III-A).
#include <Eigen/Core>

#include <memory>

namespace dwplan {

class Dynamics {
 public:
  explicit Dynamics(double sigma);  ///< throws InputError unless sigma > 0 and finite
  virtual ~Dynamics() = default;

  virtual int state_dim() const = 0;
  virtual int input_dim() const = 0;
  /// Drift f(x).
  virtual Eigen::VectorXd drift(const Eigen::VectorXd& x) const = 0;
  /// A = df/dx at x. Default: central finite differences with step 1e-6·max(1, |x_i|).
  virtual Eigen::MatrixXd drift_jacobian(const Eigen::VectorXd& x) const;
  /// Input matrix G(x), state_dim × input_dim.
  virtual Eigen::MatrixXd input_matrix(const Eigen::VectorXd& x) const = 0;

  double sigma() const { return sigma_; }

 private:
  double sigma_;
};

/// Mean and covariance of the state after a time step.
struct Moments {
  Eigen::VectorXd mean;
  Eigen::MatrixXd cov;
};

/// One-step moments used for the chain (eq. approx_Gaussian):
///  - G Gᵀ nonsingular: the Euler form μ = x + h f(x), Σ = h σ² G Gᵀ;
///  - otherwise: the linearized moment dynamics (eqs. mean_dyn, Cov_dyn) integrated exactly.
/// Throws InputError unless h > 0.
Moments one_step_moments(const Dynamics& dynamics, const Eigen::VectorXd& x, double h);

/// Exact solution at time tau of the linearized moment dynamics at x (eqs. mean_dyn, Cov_dyn):
/// dμ/dt = A μ + c, dΣ/dt = A Σ + Σ Aᵀ + σ² G Gᵀ, μ(0) = x, Σ(0) = 0, with A = df/dx(x),
/// c = f(x) − A x, by Van Loan's block matrix exponential.
Moments linearized_moments(const Dynamics& dynamics, const Eigen::VectorXd& x, double tau);

/// f = 0, G = I_d: the fractal example's robot (Section VI-A).
class SingleIntegrator : public Dynamics {
 public:
  SingleIntegrator(int dim, double sigma);
  int state_dim() const override { return dim_; }
  int input_dim() const override { return dim_; }
  Eigen::VectorXd drift(const Eigen::VectorXd& x) const override;
  Eigen::MatrixXd drift_jacobian(const Eigen::VectorXd& x) const override;
  Eigen::MatrixXd input_matrix(const Eigen::VectorXd& x) const override;

 private:
  int dim_;
};

/// State (r, v): dr = v dt, dv = gain (u dt + σ dw) — one axis of the quadrotor's reduced model
/// (Section VI-B, gain = ±g). G Gᵀ is singular, so the chain uses the linearized moments.
class DoubleIntegrator : public Dynamics {
 public:
  DoubleIntegrator(double gain, double sigma);
  int state_dim() const override { return 2; }
  int input_dim() const override { return 1; }
  Eigen::VectorXd drift(const Eigen::VectorXd& x) const override;
  Eigen::MatrixXd drift_jacobian(const Eigen::VectorXd& x) const override;
  Eigen::MatrixXd input_matrix(const Eigen::VectorXd& x) const override;
  double gain() const { return gain_; }

 private:
  double gain_;
};

/// f(x) = A x + c, constant G: the linear system of Proposition 1's tests.
class LinearDynamics : public Dynamics {
 public:
  LinearDynamics(Eigen::MatrixXd a, Eigen::VectorXd c, Eigen::MatrixXd g, double sigma);
  int state_dim() const override { return static_cast<int>(a_.rows()); }
  int input_dim() const override { return static_cast<int>(g_.cols()); }
  Eigen::VectorXd drift(const Eigen::VectorXd& x) const override;
  Eigen::MatrixXd drift_jacobian(const Eigen::VectorXd& x) const override;
  Eigen::MatrixXd input_matrix(const Eigen::VectorXd& x) const override;

 private:
  Eigen::MatrixXd a_;
  Eigen::VectorXd c_;
  Eigen::MatrixXd g_;
};

}  // namespace dwplan
