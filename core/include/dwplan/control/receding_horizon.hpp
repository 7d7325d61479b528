#pragma once
// Phase (v): receding-horizon control in continuous time (paper Section V, Proposition 1).
//
// From the robot's continuous state x_cur and a desirability z on the samples:
//   1. the first-step law of the optimal policy (eq. opt_tran1)
//        Pr(x[1] = y | x_cur, π*) = p(y|x_cur) z(y) / Σ_y' p(y'|x_cur) z(y'),
//      with p(·|x_cur) from passive_transition.hpp;
//   2. k_RHC − 1 steps of the optimal chain P* = diag(P z)⁻¹ P diag(z) (eq. opt_tran2), as sparse
//      vector–matrix products (P* is never formed: (p P*)_m = z_m Σ_n p_n P_nm / (P z)_n);
//   3. the expected state y_new = Σ_y y Pr(x[k_RHC] = y | x_cur, π*);
//   4. the open-loop control of eq. opt_con, for t ∈ [0, τ], τ = h k_RHC,
//        u*(t) = −σ² Gᵀ e^{Aᵀ(τ−t)} Σ(τ)⁻¹ (μ(τ) − y_new),
//      with A = df/dx(x_cur), G = G(x_cur), c = f(x_cur) − A x_cur and μ(τ), Σ(τ) the solution of
//      the linearized moment dynamics (eqs. mean_dyn, Cov_dyn; linearized_moments). Under u* the
//      controlled mean of eq. con_mean_dyn, dμ_c/dt = A μ_c + G u + c, μ_c(0) = x_cur, reaches
//      μ_c(τ) = y_new (Proposition 1; eq. mean_sol). It is also the minimum-energy control
//      ∫ |u|²/(2σ²) dt between those two points (the paper's Remark).
#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <vector>

#include "dwplan/chain/dynamics.hpp"
#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/control/passive_transition.hpp"

namespace dwplan {

/// The optimal policy π* of eq. opt_pi on the samples for a desirability z:
/// P*_nm = P_nm z_m / (P z)_n (row-stochastic). Holds a reference to P (which must outlive it) and
/// copies z and P z; all methods are const and thread-safe.
class OptimalPropagator {
 public:
  /// Throws InputError unless P is square with z.size() rows, z is finite and > 0 everywhere
  /// (e.g. PlanResult::z, which the floor policy keeps ≥ z_floor), and every (P z)_n > 0 (true
  /// when z > 0 and P has no empty row).
  OptimalPropagator(const TransitionMatrix& P, Eigen::VectorXd z);

  const TransitionMatrix& P() const { return P_; }
  const Eigen::VectorXd& z() const { return z_; }
  const Eigen::VectorXd& Pz() const { return pz_; }  ///< (P z)_n, the normalizers of P*
  Eigen::Index size() const { return z_.size(); }

  /// eq. opt_tran1: the passive law p(·|x_cur) reweighted by z and renormalized (same support).
  /// Throws InputError unless `passive` has size() entries, nonnegative, with positive Σ p z.
  Eigen::SparseVector<double> first_step(const Eigen::SparseVector<double>& passive) const;

  /// eq. opt_tran2, one step: (p P*)_m = z_m Σ_n p_n P_nm / (P z)_n. The result's support is the
  /// union of the rows of P that p touches; each entry sums its terms over p's entries in
  /// ascending index order (deterministic; O(nonzeros touched) per step, no |X|-sized work
  /// after a thread's first call). Mass is conserved to rounding (Σ p P* = Σ p).
  Eigen::SparseVector<double> step(const Eigen::SparseVector<double>& p) const;

  /// Pr(x[k] = · | x_cur, π*): first_step(passive) followed by k − 1 steps (k ≥ 1).
  Eigen::SparseVector<double> law_after(const Eigen::SparseVector<double>& passive, int k) const;

  /// P* as an explicit matrix (tests, small chains): same pattern as P, rows summing to 1.
  TransitionMatrix matrix() const;

 private:
  void step_into(const std::vector<int>& idx, const std::vector<double>& val,
                 std::vector<int>& out_idx, std::vector<double>& out_val) const;
  const TransitionMatrix& P_;
  Eigen::VectorXd z_;
  Eigen::VectorXd pz_;
};

/// y = Σ_n p_n x_n for a law p over the states (InputError on a size mismatch).
Eigen::VectorXd expected_state(const StateSet& states, const Eigen::SparseVector<double>& law);

/// The open-loop control u*(t) of eq. opt_con on [0, τ], with everything but e^{Aᵀ(τ−t)}
/// precomputed: w = Σ(τ)⁻¹ (μ(τ) − y_new) by a Cholesky factorization. When A = 0 exactly (e.g.
/// the single integrator) u* is the constant −σ² Gᵀ w. Otherwise each evaluation takes one
/// d × d matrix exponential (Eigen's Padé scaling and squaring, unsupported/MatrixFunctions).
class ControlPlan {
 public:
  /// Linearizes `dynamics` at x_cur and solves the moment dynamics over tau (linearized_moments).
  /// Throws InputError unless tau > 0 is finite, x_cur and y_new have state_dim finite entries,
  /// and Σ(τ) is nonsingular (has_full_rank) — which holds iff (A, G) is controllable; the message
  /// says so and gives Σ(τ)'s size and tau.
  ControlPlan(const Dynamics& dynamics, const Eigen::VectorXd& x_cur, const Eigen::VectorXd& y_new,
              double tau);

  /// u*(t) (input_dim values). Throws InputError unless 0 ≤ t ≤ τ (1e-12 τ of slack at both
  /// ends, which are clamped). Thread-safe.
  Eigen::VectorXd control(double t) const;
  /// As above into `u` (resized to input_dim); allocation-free when A = 0 and u has the size.
  void control(double t, Eigen::VectorXd& u) const;

  double tau() const { return tau_; }
  double sigma() const { return sigma_; }
  const Eigen::VectorXd& x_cur() const { return x_cur_; }
  const Eigen::VectorXd& y_new() const { return y_new_; }
  const Eigen::MatrixXd& A() const { return a_; }                        ///< df/dx at x_cur
  const Eigen::MatrixXd& G() const { return g_; }                        ///< G(x_cur)
  const Eigen::VectorXd& c() const { return c_; }                        ///< f(x_cur) − A x_cur
  const Eigen::VectorXd& passive_mean() const { return moments_.mean; }  ///< μ(τ)
  const Eigen::MatrixXd& passive_cov() const { return moments_.cov; }    ///< Σ(τ)
  /// Σ(τ)⁻¹ (μ(τ) − y_new).
  const Eigen::VectorXd& weight() const { return w_; }

 private:
  double tau_ = 0, sigma_ = 0;
  Eigen::VectorXd x_cur_, y_new_, c_, w_;
  Eigen::MatrixXd a_, g_;
  Eigen::MatrixXd scaled_gt_;  // −σ² Gᵀ
  Eigen::VectorXd constant_u_;
  bool a_zero_ = false;
  Moments moments_;
};

struct RecedingHorizonOptions {
  int k_rhc = 10;  ///< k_RHC ≥ 1 chain steps; τ = h k_RHC (the paper leaves it open; default 10)
  /// Throws InputError naming the field, its value and the bound.
  void validate() const;
};

/// One receding-horizon planning step: the laws and the plan.
struct RecedingHorizonPlan {
  Eigen::SparseVector<double> first_step;  ///< Pr(x[1] = · | x_cur, π*)  (eq. opt_tran1)
  Eigen::SparseVector<double> law;         ///< Pr(x[k_RHC] = · | x_cur, π*)  (eq. opt_tran2)
  ControlPlan control;                     ///< u*(t) on [0, τ], τ = h k_RHC, towards y_new
  const Eigen::VectorXd& y_new() const { return control.y_new(); }
};

/// Steps 1–4 at the top of this header. `passive` gives p(·|x_cur) (and the chain, dynamics, h);
/// `policy` must be built on passive.chain().P. Throws InputError as its parts do (x_cur with no
/// admissible sample, uncontrollable linearization, sizes).
RecedingHorizonPlan plan_receding_horizon(const PassiveTransitionModel& passive,
                                          const OptimalPropagator& policy,
                                          const Eigen::VectorXd& x_cur,
                                          const RecedingHorizonOptions& options);

}  // namespace dwplan
