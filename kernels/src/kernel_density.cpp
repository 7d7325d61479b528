// Truncated Gaussian kernel density estimate (paper footnote, eq. KDE).
#include "dwplan/kernels/kernel_density.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#include "dwplan/error.hpp"
#include "dwplan/kernels/parallel.hpp"

namespace dwplan::kernels {

namespace {
constexpr std::int64_t kBandwidthSample = 20000;
constexpr double kPi = 3.14159265358979323846;

// 1 / (N h^d (2π)^{d/2}), the normalization of eq. KDE.
double kde_scale(std::int64_t n, int d, double h) {
  return 1.0 / (static_cast<double>(n) * std::pow(h, d) * std::pow(2.0 * kPi, 0.5 * d));
}
}  // namespace

void KdeOptions::validate() const {
  DWPLAN_REQUIRE(std::isfinite(bandwidth) && bandwidth >= 0,
                 "KdeOptions.bandwidth = " << bandwidth << " must be finite and >= 0 (0 = rule)");
  DWPLAN_REQUIRE(bandwidth_neighbours >= 1,
                 "KdeOptions.bandwidth_neighbours = " << bandwidth_neighbours << " must be >= 1");
  DWPLAN_REQUIRE(std::isfinite(truncation) && truncation > 0,
                 "KdeOptions.truncation = " << truncation << " must be finite and > 0");
  DWPLAN_REQUIRE(threads >= 0, "KdeOptions.threads = " << threads << " must be >= 0 (0 = all)");
}

double default_bandwidth(const NeighbourIndex& index, const KdeOptions& options) {
  options.validate();
  const StateSet& x = index.points();
  const std::int64_t n = x.rows();
  DWPLAN_REQUIRE(n >= 2, "kernel density: the default bandwidth rule needs at least 2 states, got "
                             << n << " (set KdeOptions.bandwidth)");
  const int k = static_cast<int>(std::min<std::int64_t>(options.bandwidth_neighbours, n - 1));
  const std::int64_t stride = (n + kBandwidthSample - 1) / kBandwidthSample;
  const std::int64_t m = (n + stride - 1) / stride;
  std::vector<double> dist(static_cast<std::size_t>(m));
  parallel_for_chunks(m, 256, options.threads, [&](std::int64_t begin, std::int64_t end) {
    std::vector<Neighbour> nb;
    for (std::int64_t i = begin; i < end; ++i) {
      index.knn_search(x.row(i * stride).data(), k + 1, nb);  // includes the state itself
      dist[static_cast<std::size_t>(i)] = std::sqrt(nb.back().distance_squared);
    }
  });
  const std::size_t mid = dist.size() / 2;
  std::nth_element(dist.begin(), dist.begin() + static_cast<std::ptrdiff_t>(mid), dist.end());
  double h = dist[mid];
  if (dist.size() % 2 == 0) {
    const double below =
        *std::max_element(dist.begin(), dist.begin() + static_cast<std::ptrdiff_t>(mid));
    h = 0.5 * (h + below);
  }
  DWPLAN_REQUIRE(h > 0, "kernel density: the default bandwidth is 0 (most states have more than "
                            << k << " duplicates); set KdeOptions.bandwidth");
  return h;
}

double default_bandwidth(const StateSet& states, const KdeOptions& options) {
  validate_states(states, "kernel density states");
  return default_bandwidth(NeighbourIndex(states), options);
}

KdeResult kernel_density(const NeighbourIndex& index, const KdeOptions& options) {
  options.validate();
  const StateSet& x = index.points();
  const std::int64_t n = x.rows();
  const int d = static_cast<int>(x.cols());
  KdeResult out;
  out.bandwidth = options.bandwidth > 0 ? options.bandwidth : default_bandwidth(index, options);
  const double h = out.bandwidth;
  const double scale = kde_scale(n, d, h);
  DWPLAN_REQUIRE(std::isfinite(scale) && scale > 0,
                 "kernel density: bandwidth " << h << " in dimension " << d << " with N = " << n
                                              << " gives a non-finite normalization");
  const double radius = options.truncation * h;
  const double inv_two_h2 = 1.0 / (2.0 * h * h);
  out.density.resize(n);
  double* density = out.density.data();
  parallel_for_chunks(n, 1024, options.threads, [&](std::int64_t begin, std::int64_t end) {
    thread_local std::vector<Neighbour> nb;
    thread_local std::vector<double> arg;
    for (std::int64_t i = begin; i < end; ++i) {
      index.radius_search(x.row(i).data(), radius, nb, NeighbourIndex::Order::traversal);
      if (arg.size() < nb.size()) arg.resize(2 * nb.size());
      for (std::size_t k = 0; k < nb.size(); ++k) arg[k] = -nb[k].distance_squared * inv_two_h2;
      // Eigen's vectorized exp (≤ 2 ulp) and sum; the order of the sum depends only on the
      // tree and this state, so any thread count gives the same bits.
      const Eigen::Map<const Eigen::ArrayXd> a(arg.data(), static_cast<Eigen::Index>(nb.size()));
      density[i] = a.exp().sum() * scale;
    }
  });
  return out;
}

KdeResult kernel_density(const StateSet& states, const KdeOptions& options) {
  options.validate();
  validate_states(states, "kernel density states");
  return kernel_density(NeighbourIndex(states), options);
}

Eigen::VectorXd kernel_density_exact(const StateSet& states, double bandwidth) {
  validate_states(states, "kernel density states");
  DWPLAN_REQUIRE(std::isfinite(bandwidth) && bandwidth > 0,
                 "kernel_density_exact: bandwidth = " << bandwidth << " must be finite and > 0");
  const std::int64_t n = states.rows();
  const int d = static_cast<int>(states.cols());
  const double scale = kde_scale(n, d, bandwidth);
  const double inv_two_h2 = 1.0 / (2.0 * bandwidth * bandwidth);
  Eigen::VectorXd density(n);
  const double* x = states.data();  // row-major
  for (std::int64_t i = 0; i < n; ++i) {
    double sum = 0;
    for (std::int64_t j = 0; j < n; ++j) {
      double d2 = 0;
      for (int k = 0; k < d; ++k) {
        const double diff = x[i * d + k] - x[j * d + k];
        d2 += diff * diff;
      }
      sum += std::exp(-d2 * inv_two_h2);
    }
    density[i] = sum * scale;
  }
  return density;
}

}  // namespace dwplan::kernels
