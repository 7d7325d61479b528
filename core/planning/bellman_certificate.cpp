#include "dwplan/planning/bellman_certificate.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "dwplan/error.hpp"
#include "dwplan/kernels/parallel.hpp"

namespace dwplan {
namespace {

constexpr std::int64_t kRowGrain = 2048;

}  // namespace

BellmanCertificate bellman_certificate(const TransitionMatrix& P, const Task& task,
                                       const Eigen::VectorXd& v, int threads) {
  DWPLAN_REQUIRE(P.rows() == P.cols(),
                 "bellman_certificate: P must be square, got " << P.rows() << " x " << P.cols());
  const std::int64_t n = P.rows();
  task.validate(n);
  DWPLAN_REQUIRE(v.size() == n,
                 "bellman_certificate: v has " << v.size() << " entries, P has " << n << " states");
  for (std::int64_t i = 0; i < n; ++i)
    DWPLAN_REQUIRE(std::isfinite(v[i]),
                   "bellman_certificate: v[" << i << "] = " << v[i] << " is not finite");
  for (std::int64_t i = 0; i < n; ++i)
    DWPLAN_REQUIRE(P.outerIndexPtr()[i + 1] > P.outerIndexPtr()[i],
                   "bellman_certificate: row " << i << " of P is empty");

  // a_n = v_n − h q_n + log Σ_m P_nm e^{−v_m}, with the log-sum-exp shifted by the row's min v_m:
  // log Σ_m P_nm e^{−v_m} = −v_min + log Σ_m P_nm e^{−(v_m − v_min)}. Writing a_n as
  // (v_n − v_min) + log(...) − h q_n keeps the large v_n and v_min from cancelling late.
  BellmanCertificate out;
  out.residual.resize(n);
  const int* outer = P.outerIndexPtr();
  const int* inner = P.innerIndexPtr();
  const double* value = P.valuePtr();
  kernels::parallel_for_chunks(n, kRowGrain, threads, [&](std::int64_t begin, std::int64_t end) {
    for (std::int64_t i = begin; i < end; ++i) {
      double v_min = std::numeric_limits<double>::infinity();
      for (int k = outer[i]; k < outer[i + 1]; ++k) v_min = std::min(v_min, v[inner[k]]);
      double sum = 0;
      for (int k = outer[i]; k < outer[i + 1]; ++k)
        sum += value[k] * std::exp(-(v[inner[k]] - v_min));
      out.residual[i] = (v[i] - v_min) + std::log(sum) - task.h * task.q[i];
    }
  });
  for (std::int64_t i = 0; i < n; ++i)
    DWPLAN_REQUIRE(std::isfinite(out.residual[i]),
                   "bellman_certificate: row " << i << " of P has no positive finite entry");
  // Serial, in state order: the same bits for any thread count.
  double mean = 0;
  for (std::int64_t i = 0; i < n; ++i) mean += out.residual[i];
  mean /= static_cast<double>(n);
  out.c = mean;
  double squares = 0;
  for (std::int64_t i = 0; i < n; ++i) {
    const double r = out.residual[i] - mean;
    out.residual[i] = r;
    squares += r * r;
    if (std::abs(r) > out.max_abs) {
      out.max_abs = std::abs(r);
      out.worst_state = i;
    }
  }
  out.rms = std::sqrt(squares / static_cast<double>(n));
  return out;
}

}  // namespace dwplan
