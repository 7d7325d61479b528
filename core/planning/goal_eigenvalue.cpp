// λ from the Dirichlet problems on balls around the goal (dwplan/planning/goal_eigenvalue.hpp).
#include "dwplan/planning/goal_eigenvalue.hpp"

#include <Eigen/SparseCore>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>
#include <limits>
#include <sstream>

#include "dwplan/error.hpp"
#include "dwplan/planning/mmatrix_solver.hpp"

namespace dwplan {
namespace {

/// Breadth-first order over P's pattern from the seeds (each seed first, in the given order).
std::vector<Eigen::Index> breadth_first(const TransitionMatrix& P,
                                        const std::vector<Eigen::Index>& seeds,
                                        std::int64_t limit) {
  const Eigen::Index N = P.rows();
  std::vector<char> seen(static_cast<std::size_t>(N), 0);
  std::vector<Eigen::Index> order;
  std::deque<Eigen::Index> frontier;
  for (Eigen::Index s : seeds)
    if (!seen[static_cast<std::size_t>(s)]) {
      seen[static_cast<std::size_t>(s)] = 1;
      order.push_back(s);
      frontier.push_back(s);
    }
  while (!frontier.empty() && static_cast<std::int64_t>(order.size()) < limit) {
    const Eigen::Index n = frontier.front();
    frontier.pop_front();
    for (TransitionMatrix::InnerIterator it(P, n); it; ++it) {
      char& mark = seen[static_cast<std::size_t>(it.index())];
      if (mark) continue;
      mark = 1;
      order.push_back(it.index());
      frontier.push_back(it.index());
    }
  }
  if (static_cast<std::int64_t>(order.size()) > limit)
    order.resize(static_cast<std::size_t>(limit));
  return order;
}

/// The Perron root of A = Q_F P_FF (F = the first m states of `order`) by shifted inverse
/// iteration from x (the previous ball's vector, padded with its least entry: the new states are
/// the farthest; empty = all ones); false when the factorization fails or the bounds do not
/// meet. x returns the vector. log_r: P's detailed-balance measure or empty (MMatrixSolver).
bool dirichlet_root(const TransitionMatrix& P, const Eigen::VectorXd& w,
                    const std::vector<Eigen::Index>& order, std::int64_t m,
                    const Eigen::VectorXd& log_r, double& lambda, Eigen::VectorXd& x) {
  const Eigen::Index N = P.rows();
  std::vector<Eigen::Index> pos(static_cast<std::size_t>(N), -1);
  for (std::int64_t i = 0; i < m; ++i) pos[static_cast<std::size_t>(order[i])] = i;
  std::vector<Eigen::Triplet<double>> t;
  for (std::int64_t i = 0; i < m; ++i) {
    const Eigen::Index n = order[static_cast<std::size_t>(i)];
    for (TransitionMatrix::InnerIterator it(P, n); it; ++it) {
      const Eigen::Index c = pos[static_cast<std::size_t>(it.index())];
      if (c >= 0 && it.value() != 0) t.emplace_back(i, c, w[n] * it.value());
    }
  }
  MMatrixSolver::RowMatrix A(m, m);
  A.setFromTriplets(t.begin(), t.end());
  A.makeCompressed();
  if (x.size() == 0) {
    x = Eigen::VectorXd::Ones(m);
  } else {
    const Eigen::Index before = x.size();
    const double least = x.minCoeff();
    x.conservativeResize(m);
    x.tail(m - before).setConstant(least);
  }
  // Collatz–Wielandt: min and max of (A x)_n / x_n bracket the root for x > 0.
  auto bounds = [&](const Eigen::VectorXd& y, double& lo, double& hi) {
    const Eigen::VectorXd Ay = A * y;
    lo = std::numeric_limits<double>::infinity();
    hi = 0;
    for (Eigen::Index k = 0; k < m; ++k) {
      const double ratio = Ay[k] / y[k];
      lo = std::min(lo, ratio);
      hi = std::max(hi, ratio);
    }
  };
  double lo = 0, hi = 0;
  bounds(x, lo, hi);
  // Shifts until the bracket is 1e-12 wide (the midpoint then errs by ≤ 5e-13, far below the
  // doubling tolerance); next to the root each solve gains ~ (σ − λ₁)/(σ − λ₂) ≈ 1e-7, so a few
  // shifts suffice, and a bracket that stops narrowing (round-off at the ball's tiny rim) ends it.
  double previous_width = std::numeric_limits<double>::infinity();
  const Eigen::VectorXd log_measure =
      log_r.size() == N ? bellman_log_measure(
                              log_r, w, std::vector<Eigen::Index>(order.begin(), order.begin() + m))
                        : Eigen::VectorXd();
  for (int shift = 0; shift < 12; ++shift) {
    const double sigma = hi * (1 + 1e-10) + 1e-300;  // just above the root: σ I − A nonsingular
    MMatrixSolver::RowMatrix S(m, m);
    S.setIdentity();
    S *= sigma;
    S -= A;
    S.makeCompressed();
    MMatrixSolver solver;
    if (!solver.factorize(std::move(S), log_measure)) return false;
    for (int k = 0; k < 8; ++k) {
      x = solver.solve(x);
      if (x.size() != m) return false;
      const double top = x.cwiseAbs().maxCoeff();
      if (!(top > 0) || !x.allFinite()) return false;
      x /= top;
    }
    if ((x.array() <= 0).any()) x = x.cwiseAbs().cwiseMax(1e-300);  // the Perron vector is > 0
    bounds(x, lo, hi);
    const double width = hi - lo;
    if (width <= 1e-12 * hi || (width <= 1e-9 * hi && width >= 0.5 * previous_width)) break;
    previous_width = width;
  }
  lambda = 0.5 * (lo + hi);
  return std::isfinite(lambda) && hi - lo <= 1e-10 * hi;
}

}  // namespace

void GoalEigenvalueOptions::validate() const {
  DWPLAN_REQUIRE(initial_states >= 1,
                 "GoalEigenvalueOptions.initial_states = " << initial_states << " must be >= 1");
  DWPLAN_REQUIRE(max_share > 0 && max_share <= 1,
                 "GoalEigenvalueOptions.max_share = " << max_share << " must be in (0, 1]");
  DWPLAN_REQUIRE(min_cap >= 1, "GoalEigenvalueOptions.min_cap = " << min_cap << " must be >= 1");
  DWPLAN_REQUIRE(std::isfinite(tolerance) && tolerance > 0,
                 "GoalEigenvalueOptions.tolerance = " << tolerance << " must be > 0");
}

GoalEigenvalue goal_region_eigenvalue(const TransitionMatrix& P, const Eigen::VectorXd& q_weights,
                                      const std::vector<Eigen::Index>& seeds,
                                      const GoalEigenvalueOptions& options,
                                      const Eigen::VectorXd& start, const Eigen::VectorXd& log_r) {
  const auto t0 = std::chrono::steady_clock::now();
  options.validate();
  const Eigen::Index N = P.rows();
  DWPLAN_REQUIRE(P.cols() == N && N > 0,
                 "goal_region_eigenvalue: P is " << P.rows() << "x" << P.cols());
  DWPLAN_REQUIRE(q_weights.size() == N, "goal_region_eigenvalue: q_weights has "
                                            << q_weights.size() << " entries, P has " << N
                                            << " states");
  DWPLAN_REQUIRE(q_weights.allFinite() && (q_weights.array() > 0).all(),
                 "goal_region_eigenvalue: q_weights must be positive and finite");
  DWPLAN_REQUIRE(!seeds.empty(), "goal_region_eigenvalue: no seed states");
  for (Eigen::Index s : seeds)
    DWPLAN_REQUIRE(s >= 0 && s < N,
                   "goal_region_eigenvalue: seed " << s << " out of range [0, " << N << ")");
  DWPLAN_REQUIRE(
      start.size() == 0 || (start.size() == N && start.allFinite() && (start.array() >= 0).all()),
      "goal_region_eigenvalue: start has " << start.size() << " entries for " << N
                                           << " states (finite, >= 0) or is empty");
  DWPLAN_REQUIRE(log_r.size() == 0 || log_r.size() == N, "goal_region_eigenvalue: log_r has "
                                                             << log_r.size() << " entries for " << N
                                                             << " states (or is empty)");
  const std::int64_t cap = std::min<std::int64_t>(
      N, std::max<std::int64_t>(options.min_cap, static_cast<std::int64_t>(std::floor(
                                                     options.max_share * static_cast<double>(N)))));
  const std::vector<Eigen::Index> order = breadth_first(P, seeds, cap);
  const std::int64_t reachable = static_cast<std::int64_t>(order.size());
  GoalEigenvalue out;
  double previous = -1;
  std::int64_t m = std::min(options.initial_states, reachable);
  Eigen::VectorXd x;  // the Perron vector of the last ball, the next one's start
  if (start.size() == N) {
    x.resize(m);
    const double top = start.maxCoeff();
    for (std::int64_t i = 0; i < m; ++i) {
      const double s = start[order[static_cast<std::size_t>(i)]];
      x[i] = top > 0 && s > 0 ? s / top : 1.0;
    }
  }
  for (;;) {
    double lambda = 0;
    if (!dirichlet_root(P, q_weights, order, m, log_r, lambda, x)) {
      std::ostringstream msg;
      msg << "the Dirichlet problem on " << m << " states did not converge";
      out.message = msg.str();
      break;
    }
    ++out.balls;
    out.lambda = lambda;
    out.states = m;
    out.ball.assign(order.begin(), order.begin() + m);
    out.perron = x / x.maxCoeff();
    if (previous > 0) {
      const double previous_change = out.change;
      out.change = (lambda - previous) / lambda;
      // The tail of the rising bounds, as estimated in the header (10 × the geometric tail).
      const double r = out.balls > 2 && previous_change != 0
                           ? std::abs(out.change / previous_change)
                           : std::numeric_limits<double>::infinity();
      out.error_estimate = r < 1 ? 10 * std::abs(out.change) * r / (1 - r) : std::abs(out.change);
      if (out.error_estimate <= options.tolerance) {
        out.converged = true;
        out.message = "converged";
        break;
      }
    }
    previous = lambda;
    if (m >= reachable) {
      out.converged = m == N;  // the whole chain: λ_F = λ
      out.message = m == N ? "the ball is the whole chain"
                           : "the ball reached max_share (or every reachable state) first";
      break;
    }
    m = std::min(2 * m, reachable);
  }
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

std::vector<Eigen::Index> least_value_states(const Eigen::VectorXd& v, double margin) {
  DWPLAN_REQUIRE(v.size() > 0 && v.allFinite(), "least_value_states: v must be finite, non-empty");
  DWPLAN_REQUIRE(std::isfinite(margin) && margin >= 0,
                 "least_value_states: margin = " << margin << " must be >= 0");
  const double low = v.minCoeff() + margin;
  std::vector<Eigen::Index> out;
  for (Eigen::Index n = 0; n < v.size(); ++n)
    if (v[n] <= low) out.push_back(n);
  return out;
}

}  // namespace dwplan
