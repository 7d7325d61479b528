// Receding-horizon control (paper Section V): the optimal chain's k-step law from a continuous
// state (eqs. opt_tran1, opt_tran2), y_new, and the control of Proposition 1 (eq. opt_con).
#include "dwplan/control/receding_horizon.hpp"

#include <Eigen/Cholesky>
#include <unsupported/Eigen/MatrixFunctions>

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include "dwplan/error.hpp"

namespace dwplan {

// ---- OptimalPropagator ---------------------------------------------------------------------

OptimalPropagator::OptimalPropagator(const TransitionMatrix& P, Eigen::VectorXd z)
    : P_(P), z_(std::move(z)) {
  DWPLAN_REQUIRE(P_.rows() == P_.cols() && P_.rows() == z_.size(),
                 "optimal policy: P is " << P_.rows() << " x " << P_.cols() << " but z has "
                                         << z_.size() << " entries");
  for (Eigen::Index n = 0; n < z_.size(); ++n)
    DWPLAN_REQUIRE(std::isfinite(z_[n]) && z_[n] > 0,
                   "optimal policy: z[" << n << "] = " << z_[n]
                                        << " must be finite and > 0 (floor the desirability)");
  pz_ = P_ * z_;
  for (Eigen::Index n = 0; n < pz_.size(); ++n)
    DWPLAN_REQUIRE(std::isfinite(pz_[n]) && pz_[n] > 0, "optimal policy: (P z)["
                                                            << n << "] = " << pz_[n]
                                                            << " must be finite and > 0 (row " << n
                                                            << " of P is empty?)");
}

Eigen::SparseVector<double> OptimalPropagator::first_step(
    const Eigen::SparseVector<double>& passive) const {
  DWPLAN_REQUIRE(passive.size() == z_.size(), "optimal first step: the passive law has "
                                                  << passive.size() << " entries, z has "
                                                  << z_.size());
  Eigen::SparseVector<double> out = passive;
  double sum = 0;
  for (Eigen::SparseVector<double>::InnerIterator it(out); it; ++it) {
    DWPLAN_REQUIRE(it.value() >= 0 && std::isfinite(it.value()),
                   "optimal first step: passive law entry " << it.index() << " = " << it.value()
                                                            << " must be finite and >= 0");
    it.valueRef() *= z_[it.index()];
    sum += it.value();
  }
  DWPLAN_REQUIRE(sum > 0 && std::isfinite(sum),
                 "optimal first step: Σ p(y|x_cur) z(y) = " << sum << " must be finite and > 0");
  for (Eigen::SparseVector<double>::InnerIterator it(out); it; ++it) it.valueRef() /= sum;
  return out;
}

namespace {

// Scatter workspace for p ↦ p P*: a dense accumulator and marks over the states, reset after
// each step on the touched entries only (so a step costs O(touched nonzeros), not O(|X|)).
struct StepWorkspace {
  std::vector<double> acc;
  std::vector<char> mark;
  std::vector<int> touched;
  void ensure(Eigen::Index n) {
    if (static_cast<Eigen::Index>(acc.size()) < n) {
      acc.assign(static_cast<std::size_t>(n), 0.0);
      mark.assign(static_cast<std::size_t>(n), 0);
    }
  }
};

StepWorkspace& thread_workspace() {
  thread_local StepWorkspace ws;
  return ws;
}

}  // namespace

// (p P*)_m = z_m Σ_n p_n P_nm / (P z)_n: the rows of P that p touches are scattered in ascending
// n (and ascending m within a row), so each column's sum runs over n ascending — fixed by the
// inputs alone.
void OptimalPropagator::step_into(const std::vector<int>& idx, const std::vector<double>& val,
                                  std::vector<int>& out_idx, std::vector<double>& out_val) const {
  StepWorkspace& ws = thread_workspace();
  ws.ensure(z_.size());
  ws.touched.clear();
  const int* outer = P_.outerIndexPtr();
  const int* inner = P_.innerIndexPtr();
  const double* pv = P_.valuePtr();
  const int* nnz = P_.innerNonZeroPtr();  // null when compressed
  for (std::size_t j = 0; j < idx.size(); ++j) {
    const int n = idx[j];
    const double scale = val[j] / pz_[n];
    const int end = nnz ? outer[n] + nnz[n] : outer[n + 1];
    for (int k = outer[n]; k < end; ++k) {
      const int m = inner[k];
      if (!ws.mark[static_cast<std::size_t>(m)]) {
        ws.mark[static_cast<std::size_t>(m)] = 1;
        ws.touched.push_back(m);
      }
      ws.acc[static_cast<std::size_t>(m)] += scale * pv[k];
    }
  }
  std::sort(ws.touched.begin(), ws.touched.end());
  out_idx.clear();
  out_val.clear();
  for (const int m : ws.touched) {
    const double s = ws.acc[static_cast<std::size_t>(m)] * z_[m];
    ws.acc[static_cast<std::size_t>(m)] = 0.0;
    ws.mark[static_cast<std::size_t>(m)] = 0;
    if (s != 0) {
      out_idx.push_back(m);
      out_val.push_back(s);
    }
  }
}

namespace {
Eigen::SparseVector<double> to_sparse(Eigen::Index n, const std::vector<int>& idx,
                                      const std::vector<double>& val) {
  Eigen::SparseVector<double> out(n);
  out.reserve(static_cast<Eigen::Index>(idx.size()));
  for (std::size_t j = 0; j < idx.size(); ++j) out.insertBack(idx[j]) = val[j];
  return out;
}
}  // namespace

Eigen::SparseVector<double> OptimalPropagator::step(const Eigen::SparseVector<double>& p) const {
  DWPLAN_REQUIRE(p.size() == z_.size(),
                 "optimal step: the law has " << p.size() << " entries, z has " << z_.size());
  std::vector<int> idx, out_idx;
  std::vector<double> val, out_val;
  for (Eigen::SparseVector<double>::InnerIterator it(p); it; ++it) {
    idx.push_back(static_cast<int>(it.index()));
    val.push_back(it.value());
  }
  step_into(idx, val, out_idx, out_val);
  return to_sparse(z_.size(), out_idx, out_val);
}

Eigen::SparseVector<double> OptimalPropagator::law_after(const Eigen::SparseVector<double>& passive,
                                                         int k) const {
  DWPLAN_REQUIRE(k >= 1, "optimal law: k = " << k << " steps must be >= 1");
  const Eigen::SparseVector<double> first = first_step(passive);
  if (k == 1) return first;
  std::vector<int> idx, next_idx;
  std::vector<double> val, next_val;
  for (Eigen::SparseVector<double>::InnerIterator it(first); it; ++it) {
    idx.push_back(static_cast<int>(it.index()));
    val.push_back(it.value());
  }
  for (int i = 1; i < k; ++i) {
    step_into(idx, val, next_idx, next_val);
    idx.swap(next_idx);
    val.swap(next_val);
  }
  return to_sparse(z_.size(), idx, val);
}

TransitionMatrix OptimalPropagator::matrix() const {
  TransitionMatrix out = P_;
  out.makeCompressed();
  for (Eigen::Index n = 0; n < out.outerSize(); ++n)
    for (TransitionMatrix::InnerIterator it(out, n); it; ++it)
      it.valueRef() = it.value() * z_[it.col()] / pz_[n];
  return out;
}

Eigen::VectorXd expected_state(const StateSet& states, const Eigen::SparseVector<double>& law) {
  DWPLAN_REQUIRE(law.size() == states.rows(), "expected state: the law has "
                                                  << law.size() << " entries for " << states.rows()
                                                  << " states");
  Eigen::VectorXd y = Eigen::VectorXd::Zero(states.cols());
  for (Eigen::SparseVector<double>::InnerIterator it(law); it; ++it)
    y += it.value() * states.row(it.index()).transpose();
  return y;
}

// ---- ControlPlan ---------------------------------------------------------------------------

ControlPlan::ControlPlan(const Dynamics& dynamics, const Eigen::VectorXd& x_cur,
                         const Eigen::VectorXd& y_new, double tau)
    : tau_(tau), sigma_(dynamics.sigma()), x_cur_(x_cur), y_new_(y_new) {
  const int d = dynamics.state_dim();
  DWPLAN_REQUIRE(std::isfinite(tau) && tau > 0,
                 "control plan: tau = " << tau << " must be finite and > 0");
  DWPLAN_REQUIRE(
      y_new.size() == d && y_new.allFinite(),
      "control plan: y_new has " << y_new.size() << " entries (expected " << d << ", finite)");
  moments_ = linearized_moments(dynamics, x_cur, tau);  // validates x_cur, A, f, G
  a_ = dynamics.drift_jacobian(x_cur);
  g_ = dynamics.input_matrix(x_cur);
  c_ = dynamics.drift(x_cur) - a_ * x_cur;
  DWPLAN_REQUIRE(has_full_rank(moments_.cov),
                 "control plan: Σ(tau) (" << d << " x " << d << ", tau = " << tau
                                          << ") is singular, so the linearization (A, G) at x_cur "
                                             "is not controllable and eq. opt_con has no solution");
  const Eigen::LLT<Eigen::MatrixXd> llt(moments_.cov);
  DWPLAN_REQUIRE(llt.info() == Eigen::Success,
                 "control plan: Σ(tau) is not positive definite (tau = " << tau << ")");
  w_ = llt.solve(moments_.mean - y_new_);
  DWPLAN_REQUIRE(w_.allFinite(), "control plan: Σ(tau)⁻¹ (μ(tau) − y_new) is not finite");
  scaled_gt_ = -(sigma_ * sigma_) * g_.transpose();
  a_zero_ = (a_.array() == 0).all();
  if (a_zero_) constant_u_ = scaled_gt_ * w_;
}

void ControlPlan::control(double t, Eigen::VectorXd& u) const {
  const double slack = 1e-12 * tau_;
  DWPLAN_REQUIRE(t >= -slack && t <= tau_ + slack,
                 "control plan: t = " << t << " is outside [0, tau = " << tau_ << "]");
  if (a_zero_) {
    u = constant_u_;
    return;
  }
  const double s = tau_ - std::clamp(t, 0.0, tau_);
  const Eigen::MatrixXd e = (a_.transpose() * s).exp();
  u.noalias() = scaled_gt_ * (e * w_);
}

Eigen::VectorXd ControlPlan::control(double t) const {
  Eigen::VectorXd u;
  control(t, u);
  return u;
}

// ---- Planning step -------------------------------------------------------------------------

void RecedingHorizonOptions::validate() const {
  DWPLAN_REQUIRE(k_rhc >= 1, "RecedingHorizonOptions.k_rhc = " << k_rhc << " must be >= 1");
}

RecedingHorizonPlan plan_receding_horizon(const PassiveTransitionModel& passive,
                                          const OptimalPropagator& policy,
                                          const Eigen::VectorXd& x_cur,
                                          const RecedingHorizonOptions& options) {
  options.validate();
  DWPLAN_REQUIRE(policy.size() == passive.chain().P.rows(),
                 "receding horizon: the policy has " << policy.size() << " states, the chain "
                                                     << passive.chain().P.rows());
  const Eigen::SparseVector<double> p0 = passive(x_cur);
  Eigen::SparseVector<double> first = policy.first_step(p0);
  Eigen::SparseVector<double> law = policy.law_after(p0, options.k_rhc);
  const Eigen::VectorXd y_new = expected_state(passive.chain().states, law);
  const double tau = passive.options().h * options.k_rhc;
  return RecedingHorizonPlan{std::move(first), std::move(law),
                             ControlPlan(passive.dynamics(), x_cur, y_new, tau)};
}

}  // namespace dwplan
