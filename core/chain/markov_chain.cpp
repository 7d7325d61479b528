// The sampled Markov chain of the passive dynamics (paper Section III-A, eq. approx_Gaussian)
// and its local-consistency diagnostics.
#include "dwplan/chain/markov_chain.hpp"

#include <Eigen/Cholesky>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "dwplan/error.hpp"
#include "dwplan/kernels/neighbour_index.hpp"
#include "dwplan/kernels/parallel.hpp"
#include "dwplan/kernels/transition_assembly.hpp"

namespace dwplan {

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

using StackMatrix =
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxStateDim, kMaxStateDim>;
using StackVector = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxStateDim, 1>;

struct StateMoments {
  StateSet means;               // N × d
  kernels::CovarianceSet covs;  // N × d²
};

StateMoments compute_moments(const StateSet& states, const Dynamics& dynamics, double h,
                             int threads) {
  const std::int64_t n = states.rows();
  const int d = static_cast<int>(states.cols());
  StateMoments out;
  out.means.resize(n, d);
  out.covs.resize(n, d * d);
  kernels::parallel_for_chunks(n, 512, threads, [&](std::int64_t begin, std::int64_t end) {
    Eigen::VectorXd x(d);
    for (std::int64_t i = begin; i < end; ++i) {
      x = states.row(i).transpose();
      const Moments m = one_step_moments(dynamics, x, h);
      DWPLAN_REQUIRE(m.mean.size() == d && m.cov.rows() == d && m.cov.cols() == d,
                     "one-step moments of state " << i << " have the wrong size");
      out.means.row(i) = m.mean.transpose();
      for (int r = 0; r < d; ++r)
        for (int c = 0; c < d; ++c) out.covs(i, r * d + c) = m.cov(r, c);
    }
  });
  return out;
}

void check_inputs(const StateSet& states, const Dynamics& dynamics, const World* world,
                  const ChainOptions& options) {
  options.validate();
  validate_states(states, "Markov chain states");
  DWPLAN_REQUIRE(states.cols() == dynamics.state_dim(),
                 "Markov chain: states have dimension d = " << states.cols()
                                                            << " but the dynamics' state_dim is "
                                                            << dynamics.state_dim());
  DWPLAN_REQUIRE(world == nullptr || world->dim() == states.cols(),
                 "Markov chain: states have dimension d = "
                     << states.cols() << " but the world's is " << world->dim());
}

LocalConsistency consistency_from_moments(const StateSet& x, const TransitionMatrix& p,
                                          const StateMoments& mom, const World* world, double r,
                                          int threads) {
  const std::int64_t n = x.rows();
  const int d = static_cast<int>(x.cols());
  DWPLAN_REQUIRE(p.rows() == n && p.cols() == n, "consistency: P is " << p.rows() << " x "
                                                                      << p.cols() << " for " << n
                                                                      << " states");
  DWPLAN_REQUIRE(p.isCompressed(), "consistency: P must be compressed");
  LocalConsistency out;
  out.mean_error.resize(n);
  out.cov_error.resize(n);
  out.diffusion_ratio.resize(n);
  out.interior.assign(static_cast<std::size_t>(n), 0);
  Eigen::RowVectorXd lo, hi;
  if (world == nullptr) {
    lo = x.colwise().minCoeff();
    hi = x.colwise().maxCoeff();
  }
  std::vector<std::int64_t> bad(static_cast<std::size_t>(n), 0);
  const int* outer = p.outerIndexPtr();
  const int* inner = p.innerIndexPtr();
  const double* val = p.valuePtr();
  kernels::parallel_for_chunks(n, 1024, threads, [&](std::int64_t begin, std::int64_t end) {
    StackMatrix sigma(d, d), c(d, d);
    StackVector ybar(d), diff(d);
    for (std::int64_t i = begin; i < end; ++i) {
      for (int a = 0; a < d; ++a)
        for (int b = 0; b < d; ++b) sigma(a, b) = mom.covs(i, a * d + b);
      ybar.setZero();
      for (int k = outer[i]; k < outer[i + 1]; ++k) ybar += val[k] * x.row(inner[k]).transpose();
      c.setZero();
      for (int k = outer[i]; k < outer[i + 1]; ++k) {
        diff = x.row(inner[k]).transpose() - ybar;
        c.noalias() += val[k] * diff * diff.transpose();
      }
      const Eigen::LLT<StackMatrix> llt(sigma);
      if (llt.info() != Eigen::Success) {
        bad[static_cast<std::size_t>(i)] = 1;
        continue;
      }
      diff = ybar - mom.means.row(i).transpose();
      out.mean_error[i] = llt.matrixL().solve(diff).norm();
      out.cov_error[i] = (c - sigma).norm() / sigma.norm();
      out.diffusion_ratio[i] = c.trace() / sigma.trace();
      bool inside = true;
      if (world != nullptr) {
        // The truncation ball around μ_n, seen from x_n, lies in free space.
        const double ball = r * std::sqrt(kernels::max_eigenvalue_symmetric(&mom.covs(i, 0), d)) +
                            (mom.means.row(i) - x.row(i)).norm();
        inside = world->clearance(x.row(i).data()) >= ball;
      } else {
        // The truncation ellipsoid's bounding box, μ_i ± r sqrt(Σ_ii), lies in the states' box.
        for (int a = 0; a < d; ++a) {
          const double half = r * std::sqrt(sigma(a, a));
          inside = inside && mom.means(i, a) - half >= lo[a] && mom.means(i, a) + half <= hi[a];
        }
      }
      out.interior[static_cast<std::size_t>(i)] = inside ? 1 : 0;
    }
  });
  for (std::int64_t i = 0; i < n; ++i)
    DWPLAN_REQUIRE(
        !bad[static_cast<std::size_t>(i)],
        "consistency: the one-step covariance of state " << i << " is not positive definite");
  return out;
}

ConsistencyReport summarize(const LocalConsistency& lc) {
  ConsistencyReport rep;
  rep.mean_error_all = error_stats(lc.mean_error, nullptr);
  rep.cov_error_all = error_stats(lc.cov_error, nullptr);
  rep.diffusion_ratio_all = error_stats(lc.diffusion_ratio, nullptr);
  rep.mean_error_interior = error_stats(lc.mean_error, &lc.interior);
  rep.cov_error_interior = error_stats(lc.cov_error, &lc.interior);
  rep.diffusion_ratio_interior = error_stats(lc.diffusion_ratio, &lc.interior);
  return rep;
}

}  // namespace

void ChainOptions::validate() const {
  DWPLAN_REQUIRE(std::isfinite(h) && h > 0, "ChainOptions.h = " << h << " must be finite and > 0");
  DWPLAN_REQUIRE(
      std::isfinite(mahalanobis_radius) && mahalanobis_radius > 0,
      "ChainOptions.mahalanobis_radius = " << mahalanobis_radius << " must be finite and > 0");
  DWPLAN_REQUIRE(threads >= 0,
                 "ChainOptions.threads = " << threads << " must be >= 0 (0 = all cores)");
  kde.validate();
}

ErrorStats error_stats(const Eigen::VectorXd& values, const std::vector<std::uint8_t>* mask) {
  DWPLAN_DEMAND(mask == nullptr || static_cast<Eigen::Index>(mask->size()) == values.size(),
                "mask " << mask->size() << " values " << values.size());
  std::vector<double> v;
  v.reserve(static_cast<std::size_t>(values.size()));
  for (Eigen::Index i = 0; i < values.size(); ++i)
    if (mask == nullptr || (*mask)[static_cast<std::size_t>(i)]) v.push_back(values[i]);
  ErrorStats s;
  s.count = static_cast<std::int64_t>(v.size());
  if (v.empty()) return s;
  // Nearest rank: the ceil(q·count)-th smallest value (selection, O(count)).
  auto rank = [&](double q) {
    const auto k = static_cast<std::size_t>(std::ceil(q * static_cast<double>(v.size())));
    const auto it = v.begin() + static_cast<std::ptrdiff_t>(std::max<std::size_t>(k, 1) - 1);
    std::nth_element(v.begin(), it, v.end());
    return *it;
  };
  s.median = rank(0.5);
  s.p95 = rank(0.95);
  s.max = *std::max_element(v.begin(), v.end());
  return s;
}

MarkovChain build_markov_chain(const StateSet& states, const Dynamics& dynamics, const World* world,
                               const ChainOptions& options) {
  check_inputs(states, dynamics, world, options);
  const int threads = kernels::resolve_threads(options.threads);
  MarkovChain chain;
  chain.states = states;
  ChainSummary& s = chain.summary;
  s.states = states.rows();
  s.dim = states.cols();
  s.threads = threads;

  auto t0 = Clock::now();
  const StateMoments mom = compute_moments(states, dynamics, options.h, threads);
  s.moments_seconds = seconds_since(t0);

  t0 = Clock::now();
  const kernels::NeighbourIndex index(states);
  if (options.importance_weights) {
    kernels::KdeOptions kde = options.kde;
    kde.threads = threads;
    kernels::KdeResult k = kernels::kernel_density(index, kde);
    chain.density = std::move(k.density);
    s.kde_bandwidth = k.bandwidth;
  }
  s.kde_seconds = seconds_since(t0);  // includes building the shared k-d tree

  t0 = Clock::now();
  kernels::AssemblyOptions aopt;
  aopt.mahalanobis_radius = options.mahalanobis_radius;
  aopt.allow_self_loops = options.allow_self_loops;
  aopt.threads = threads;
  kernels::AssemblyResult a = kernels::assemble_transitions(
      index, mom.means, mom.covs, options.importance_weights ? &chain.density : nullptr, world,
      aopt);
  chain.P.swap(a.P);  // Eigen 3.4 sparse matrices have no move assignment: avoid a copy
  s.assembly_seconds = seconds_since(t0);
  s.candidate_transitions = a.candidates;
  s.removed_by_obstacles = a.removed_by_obstacles;
  s.self_loops_added = a.self_loops_added;

  s.nnz = chain.P.nonZeros();
  {
    Eigen::VectorXd counts(s.states);
    const int* outer = chain.P.outerIndexPtr();
    for (std::int64_t i = 0; i < s.states; ++i) counts[i] = outer[i + 1] - outer[i];
    const ErrorStats c = error_stats(counts, nullptr);
    s.nnz_row_min = static_cast<std::int64_t>(counts.minCoeff());
    s.nnz_row_median = static_cast<std::int64_t>(c.median);
    s.nnz_row_max = static_cast<std::int64_t>(c.max);
  }

  t0 = Clock::now();
  s.consistency = summarize(
      consistency_from_moments(states, chain.P, mom, world, options.mahalanobis_radius, threads));
  s.consistency_seconds = seconds_since(t0);
  return chain;
}

LocalConsistency local_consistency(const MarkovChain& chain, const Dynamics& dynamics,
                                   const World* world, const ChainOptions& options) {
  check_inputs(chain.states, dynamics, world, options);
  const StateMoments mom = compute_moments(chain.states, dynamics, options.h, options.threads);
  return consistency_from_moments(chain.states, chain.P, mom, world, options.mahalanobis_radius,
                                  options.threads);
}

ConsistencyReport consistency_report(const MarkovChain& chain, const Dynamics& dynamics,
                                     const World* world, const ChainOptions& options) {
  return summarize(local_consistency(chain, dynamics, world, options));
}

void validate_transition_matrix(const TransitionMatrix& P) {
  DWPLAN_REQUIRE(P.rows() == P.cols() && P.rows() > 0, "transition matrix P is "
                                                           << P.rows() << " x " << P.cols()
                                                           << ", expected square and non-empty");
  for (Eigen::Index i = 0; i < P.outerSize(); ++i) {
    double sum = 0;
    for (TransitionMatrix::InnerIterator it(P, i); it; ++it) {
      DWPLAN_REQUIRE(std::isfinite(it.value()) && it.value() >= 0,
                     "transition matrix P(" << i << ", " << it.index() << ") = " << it.value()
                                            << " must be finite and >= 0");
      sum += it.value();
    }
    DWPLAN_REQUIRE(std::abs(sum - 1.0) <= 1e-8,
                   "transition matrix row " << i << " sums to " << sum << ", expected 1 (±1e-8)");
  }
}

}  // namespace dwplan
