#include "dwplan/planning/planning_metrics.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "dwplan/error.hpp"
#include "dwplan/kernels/parallel.hpp"

namespace dwplan {

ValueErrors value_errors(const Eigen::VectorXd& v, const Eigen::VectorXd& v_hat,
                         const std::vector<char>& include) {
  DWPLAN_REQUIRE(v.size() == v_hat.size(),
                 "value_errors: v has " << v.size() << " values, v_hat " << v_hat.size());
  DWPLAN_REQUIRE(
      include.empty() || include.size() == static_cast<std::size_t>(v.size()),
      "value_errors: include has " << include.size() << " flags for " << v.size() << " states");
  ValueErrors out;
  double sum = 0;
  for (Eigen::Index n = 0; n < v.size(); ++n) {
    if (!include.empty() && !include[n]) continue;
    DWPLAN_REQUIRE(std::isfinite(v[n]) && std::isfinite(v_hat[n]),
                   "value_errors: v[" << n << "] = " << v[n] << ", v_hat[" << n
                                      << "] = " << v_hat[n] << " must be finite");
    sum += v[n] - v_hat[n];
    ++out.states;
  }
  DWPLAN_REQUIRE(out.states > 0, "value_errors: no state is included");
  out.offset = sum / static_cast<double>(out.states);
  double squares = 0;
  for (Eigen::Index n = 0; n < v.size(); ++n) {
    if (!include.empty() && !include[n]) continue;
    const double d = v[n] - v_hat[n] - out.offset;
    squares += d * d;
    out.max = std::max(out.max, std::abs(d));
  }
  out.rms = std::sqrt(squares / static_cast<double>(out.states));
  return out;
}

double eigenvalue_relative_error(double lambda, double lambda_hat) {
  DWPLAN_REQUIRE(lambda > 0 && std::isfinite(lambda),
                 "eigenvalue_relative_error: lambda = " << lambda << " must be > 0");
  return std::abs(lambda_hat - lambda) / lambda;
}

double mean_policy_kl(const TransitionMatrix& P, const Eigen::VectorXd& v,
                      const Eigen::VectorXd& v_hat, int threads) {
  const Eigen::Index n = P.rows();
  DWPLAN_REQUIRE(v.size() == n && v_hat.size() == n,
                 "mean_policy_kl: " << n << " states but v has " << v.size() << " and v_hat "
                                    << v_hat.size() << " values");
  DWPLAN_REQUIRE(v.allFinite() && v_hat.allFinite(), "mean_policy_kl: v or v_hat is not finite");
  DWPLAN_REQUIRE(n > 0, "mean_policy_kl: empty chain");
  std::vector<double> kl(n, 0.0);
  kernels::parallel_for_chunks(n, 1024, threads, [&](std::int64_t b, std::int64_t e) {
    for (std::int64_t x = b; x < e; ++x) {
      // log π(m|x) = log P_xm − v_m − log Σ P_xm' e^{−v_m'}; shift by the row minimum of v.
      double vmin = std::numeric_limits<double>::infinity();
      double vhmin = std::numeric_limits<double>::infinity();
      for (TransitionMatrix::InnerIterator it(P, x); it; ++it) {
        if (it.value() <= 0) continue;
        vmin = std::min(vmin, v[it.col()]);
        vhmin = std::min(vhmin, v_hat[it.col()]);
      }
      if (!std::isfinite(vmin)) continue;  // an empty row contributes 0
      double g = 0, gh = 0;
      for (TransitionMatrix::InnerIterator it(P, x); it; ++it) {
        if (it.value() <= 0) continue;
        g += it.value() * std::exp(vmin - v[it.col()]);
        gh += it.value() * std::exp(vhmin - v_hat[it.col()]);
      }
      const double log_g = std::log(g) - vmin, log_gh = std::log(gh) - vhmin;
      double sum = 0;
      for (TransitionMatrix::InnerIterator it(P, x); it; ++it) {
        if (it.value() <= 0) continue;
        const double log_pi = std::log(it.value()) - v[it.col()] - log_g;
        const double log_pih = std::log(it.value()) - v_hat[it.col()] - log_gh;
        sum += std::exp(log_pi) * (log_pi - log_pih);
      }
      kl[x] = std::max(0.0, sum);  // KL ≥ 0; clamp roundoff below zero
    }
  });
  double total = 0;
  for (double k : kl) total += k;
  return total / static_cast<double>(n);
}

AccuracyReport accuracy_report(const TransitionMatrix& P, double lambda, const Eigen::VectorXd& v,
                               double lambda_hat, const Eigen::VectorXd& v_hat, int threads) {
  AccuracyReport report;
  report.value = value_errors(v, v_hat);
  report.lambda_relative_error = eigenvalue_relative_error(lambda, lambda_hat);
  report.mean_kl = mean_policy_kl(P, v, v_hat, threads);
  return report;
}

}  // namespace dwplan
