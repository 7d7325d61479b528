#pragma once
// Control-affine stochastic dynamics  dx = f(x) dt + G(x) (u dt + σ dw)   (paper eq. conti_dyn)
// and the one-step moments μ(h), Σ(h) of the passive (u = 0) process that the Markov chain
// matches (paper Section III-A).
#include <Eigen/Core>

#include <memory>

namespace dwplan {

/// A model of dx = f(x) dt + G(x) (u dt + σ dw). Implementations must be thread-safe for const
/// calls (the chain builder evaluates them in parallel).
class Dynamics {
 public:
  explicit Dynamics(double sigma);  ///< throws InputError unless sigma > 0 and finite
  virtual ~Dynamics() = default;

  virtual int state_dim() const = 0;
  virtual int input_dim() const = 0;
  /// Drift f(x).
  virtual Eigen::VectorXd drift(const Eigen::VectorXd& x) const = 0;
  /// A = df/dx at x. Default: central finite differences with step 1e-6·max(1, |x_i|)
  /// (truncation error O(step²)·|f'''|, round-off O(ε·|f| / step) ≈ 1e-10·|f|).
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

/// True when the symmetric positive semidefinite matrix S (d × d) has full numerical rank:
/// λ_min(S) > d · ε · λ_max(S) (ε = machine epsilon, the usual rank tolerance) and λ_max > 0.
bool has_full_rank(const Eigen::MatrixXd& s);

/// One-step moments used for the chain (eq. approx_Gaussian):
///  - G Gᵀ of full rank (has_full_rank): the Euler form μ = x + h f(x), Σ = h σ² G Gᵀ;
///  - otherwise (e.g. input_dim < state_dim): the linearized moment dynamics (eqs. mean_dyn,
///    Cov_dyn) integrated exactly, linearized_moments(dynamics, x, h).
/// Throws InputError unless h > 0 and finite, x has state_dim finite entries and G is
/// state_dim × input_dim.
Moments one_step_moments(const Dynamics& dynamics, const Eigen::VectorXd& x, double h);

/// Exact solution at time tau of the linearized moment dynamics at x (eqs. mean_dyn, Cov_dyn):
/// dμ/dt = A μ + c, dΣ/dt = A Σ + Σ Aᵀ + B Bᵀ, μ(0) = x, Σ(0) = 0, with A = df/dx(x),
/// c = f(x) − A x, B = σ G(x), by Van Loan's block matrix exponentials:
///   exp([[A, c], [0, 0]] τ) = [[e^{Aτ}, ∫₀^τ e^{As} ds c], [0, 1]]  →  μ = e^{Aτ} x + ∫ e^{As} ds
///   c, exp([[−A, B Bᵀ], [0, Aᵀ]] τ) = [[F11, F12], [0, F22]]             →  Σ = F22ᵀ F12,
/// symmetrized. Accurate to a few ulps × cond for ‖A τ‖ of order 1 (Eigen's Padé scaling and
/// squaring). Exact for linear f. Throws InputError like one_step_moments (tau in place of h).
Moments linearized_moments(const Dynamics& dynamics, const Eigen::VectorXd& x, double tau);

/// f = 0, G = I_d: the fractal example's robot (Section VI-A). Σ(h) = h σ² I.
class SingleIntegrator : public Dynamics {
 public:
  SingleIntegrator(int dim, double sigma);  ///< throws InputError unless 1 ≤ dim ≤ 12
  int state_dim() const override { return dim_; }
  int input_dim() const override { return dim_; }
  Eigen::VectorXd drift(const Eigen::VectorXd& x) const override;
  Eigen::MatrixXd drift_jacobian(const Eigen::VectorXd& x) const override;
  Eigen::MatrixXd input_matrix(const Eigen::VectorXd& x) const override;

 private:
  int dim_;
};

/// State (r, v): dr = v dt, dv = gain (u dt + σ dw) — one axis of the quadrotor's reduced model
/// (Section VI-B, gain = ±g). G Gᵀ is singular, so the chain uses the linearized moments:
/// μ(h) = (r + h v, v), Σ(h) = gain² σ² [[h³/3, h²/2], [h²/2, h]].
class DoubleIntegrator : public Dynamics {
 public:
  DoubleIntegrator(double gain, double sigma);  ///< throws InputError unless gain ≠ 0, finite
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
  /// Throws InputError unless a is d × d with 1 ≤ d ≤ 12, c has d entries, g has d rows and at
  /// least one column, and all entries are finite.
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
