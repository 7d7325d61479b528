// Kernel density estimate (paper footnote, eq. KDE) and the k-d tree neighbour index.
#include "dwplan/kernels/kernel_density.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>

#include "dwplan/error.hpp"
#include "dwplan/kernels/neighbour_index.hpp"

namespace dwplan::kernels {
namespace {

StateSet random_points(std::int64_t n, int d, std::uint64_t seed, double scale = 1.0) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, scale);
  StateSet x(n, d);
  for (std::int64_t i = 0; i < n; ++i)
    for (int j = 0; j < d; ++j) x(i, j) = u(rng);
  return x;
}

TEST(NeighbourIndex, RadiusSearchMatchesBruteForceSorted) {
  for (int d : {1, 2, 3, 7, 12}) {
    StateSet x = random_points(1500, d, 10 + d);
    // Put exact duplicates and a point exactly on a sphere to check the closed ball.
    x.row(5) = x.row(4);
    const NeighbourIndex index(x);
    EXPECT_EQ(index.dim(), d);
    EXPECT_EQ(index.size(), 1500);
    const double radius = 0.25 * std::sqrt(static_cast<double>(d));
    std::vector<NeighbourIndex::Index> got;
    std::vector<Neighbour> got_nb;
    for (std::int64_t q = 0; q < 1500; q += 37) {
      index.radius_search(x.row(q).data(), radius, got);
      std::vector<NeighbourIndex::Index> expected;
      for (std::int64_t m = 0; m < 1500; ++m)
        if ((x.row(m) - x.row(q)).squaredNorm() <= radius * radius)
          expected.push_back(static_cast<NeighbourIndex::Index>(m));
      EXPECT_EQ(got, expected) << "d=" << d << " q=" << q;
      EXPECT_TRUE(std::is_sorted(got.begin(), got.end()));
      index.radius_search(x.row(q).data(), radius, got_nb, NeighbourIndex::Order::traversal);
      EXPECT_EQ(got_nb.size(), expected.size());
    }
    // Radius 0 finds the point itself (and its duplicate).
    index.radius_search(x.row(4).data(), 0.0, got);
    EXPECT_EQ(got, (std::vector<NeighbourIndex::Index>{4, 5}));
  }
}

TEST(NeighbourIndex, ClosedBallIncludesPointsOnTheSphere) {
  StateSet x(4, 2);
  x << 0, 0, 1, 0, 0, 1, 1, 1;
  const NeighbourIndex index(x);
  std::vector<NeighbourIndex::Index> got;
  index.radius_search(x.row(0).data(), 1.0, got);
  EXPECT_EQ(got, (std::vector<NeighbourIndex::Index>{0, 1, 2}));
}

TEST(NeighbourIndex, KnnMatchesBruteForce) {
  const StateSet x = random_points(800, 3, 3);
  const NeighbourIndex index(x);
  std::vector<Neighbour> got;
  for (std::int64_t q = 0; q < 800; q += 53) {
    index.knn_search(x.row(q).data(), 9, got);
    std::vector<std::pair<double, int>> all;
    for (int m = 0; m < 800; ++m) all.push_back({(x.row(m) - x.row(q)).squaredNorm(), m});
    std::sort(all.begin(), all.end());
    ASSERT_EQ(got.size(), 9u);
    for (int k = 0; k < 9; ++k) {
      EXPECT_EQ(got[k].index, all[k].second);
      EXPECT_EQ(got[k].distance_squared, all[k].first);
    }
  }
  index.knn_search(x.row(0).data(), 5000, got);  // k > N: all points
  EXPECT_EQ(got.size(), 800u);
  EXPECT_THROW(index.knn_search(x.row(0).data(), 0, got), InputError);
}

TEST(NeighbourIndex, BadInputsThrow) {
  EXPECT_THROW(NeighbourIndex(StateSet(0, 2)), InputError);
  EXPECT_THROW(NeighbourIndex(StateSet::Zero(3, 13)), InputError);
  EXPECT_THROW(NeighbourIndex(StateSet::Zero(3, 2), 0), InputError);
}

double max_relative_error(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  return ((a - b).array().abs() / b.array().abs()).maxCoeff();
}

TEST(KernelDensity, TruncatedMatchesExactOn2000Points) {
  // Required accuracy: 1e-6 relative at every state (issue 2, section 3).
  for (int d : {2, 3}) {
    const StateSet x = random_points(2000, d, 42 + d);
    KdeOptions opt;
    const KdeResult kde = kernel_density(x, opt);
    ASSERT_GT(kde.bandwidth, 0);
    const Eigen::VectorXd exact = kernel_density_exact(x, kde.bandwidth);
    EXPECT_LE(max_relative_error(kde.density, exact), 1e-6) << "d = " << d;
    // A user bandwidth large enough that truncation matters within the unit cube.
    opt.bandwidth = 0.1;
    const KdeResult wide = kernel_density(x, opt);
    EXPECT_EQ(wide.bandwidth, 0.1);
    const Eigen::VectorXd wide_exact = kernel_density_exact(x, 0.1);
    EXPECT_LE(max_relative_error(wide.density, wide_exact), 1e-6);
    // A too-small truncation radius is visibly worse (the test can fail).
    opt.truncation = 2.0;
    EXPECT_GT(max_relative_error(kernel_density(x, opt).density, wide_exact), 1e-3);
  }
}

TEST(KernelDensity, ExactKdeIntegratesToOne) {
  // Ψ is a probability density: its mean over a fine grid on a wide box ≈ 1 / box volume.
  StateSet x(3, 1);
  x << 0.0, 0.5, 2.0;
  const double h = 0.3;
  const Eigen::VectorXd grid = Eigen::VectorXd::LinSpaced(20001, -5.0, 7.0);
  double integral = 0;
  for (Eigen::Index i = 0; i < grid.size(); ++i) {
    double s = 0;
    for (int m = 0; m < 3; ++m)
      s += std::exp(-0.5 * std::pow((grid[i] - x(m, 0)) / h, 2)) / std::sqrt(2 * M_PI);
    integral += s / (3 * h) * (12.0 / 20000);
  }
  EXPECT_NEAR(integral, 1.0, 1e-6);
  const Eigen::VectorXd psi = kernel_density_exact(x, h);
  const double expected0 =
      (1 + std::exp(-0.5 * std::pow(0.5 / h, 2)) + std::exp(-0.5 * std::pow(2.0 / h, 2))) /
      (3 * h * std::sqrt(2 * M_PI));
  EXPECT_NEAR(psi[0], expected0, 1e-15);
}

TEST(KernelDensity, DefaultBandwidthRule) {
  const StateSet x = random_points(2000, 2, 7);
  KdeOptions opt;
  opt.bandwidth_neighbours = 8;
  // Brute force: median over states of the distance to the 8-th nearest other state.
  std::vector<double> kth;
  for (int q = 0; q < 2000; ++q) {
    std::vector<double> dist;
    for (int m = 0; m < 2000; ++m)
      if (m != q) dist.push_back((x.row(m) - x.row(q)).norm());
    std::nth_element(dist.begin(), dist.begin() + 7, dist.end());
    kth.push_back(dist[7]);
  }
  std::sort(kth.begin(), kth.end());
  const double median = 0.5 * (kth[999] + kth[1000]);
  EXPECT_DOUBLE_EQ(default_bandwidth(x, opt), median);
  EXPECT_EQ(kernel_density(x, opt).bandwidth, default_bandwidth(x, opt));
  // Local rule: doubling the coordinates (exact in binary) doubles the bandwidth.
  const StateSet x2 = 2.0 * x;
  EXPECT_EQ(default_bandwidth(x2, opt), 2.0 * default_bandwidth(x, opt));
  // Same sampling density on a 4× larger area (and strided median for N > 20,000): same h.
  const StateSet big = random_points(32000, 2, 8, 4.0);
  EXPECT_NEAR(default_bandwidth(big, opt) / default_bandwidth(x, opt), 1.0, 0.05);
  // Expected value for a Poisson process of intensity λ = 2000: the 8-th neighbour distance
  // has median ≈ sqrt(7.67 / (π λ)) ≈ 0.0349.
  EXPECT_NEAR(default_bandwidth(x, opt), std::sqrt(7.67 / (M_PI * 2000)), 0.004);
}

TEST(KernelDensity, OneAndTwoThreadsBitIdentical) {
  const StateSet x = random_points(12000, 2, 9);
  KdeOptions opt;
  opt.threads = 1;
  const KdeResult a = kernel_density(x, opt);
  opt.threads = 2;
  const KdeResult b = kernel_density(x, opt);
  ASSERT_EQ(a.bandwidth, b.bandwidth);
  ASSERT_EQ(a.density.size(), b.density.size());
  EXPECT_EQ(std::memcmp(a.density.data(), b.density.data(), sizeof(double) * a.density.size()), 0);
}

TEST(KernelDensity, BadInputsThrow) {
  const StateSet x = random_points(50, 2, 1);
  KdeOptions opt;
  opt.bandwidth = -1;
  EXPECT_THROW(kernel_density(x, opt), InputError);
  opt.bandwidth = std::nan("");
  EXPECT_THROW(kernel_density(x, opt), InputError);
  opt = KdeOptions();
  opt.truncation = 0;
  EXPECT_THROW(kernel_density(x, opt), InputError);
  opt = KdeOptions();
  opt.bandwidth_neighbours = 0;
  EXPECT_THROW(kernel_density(x, opt), InputError);
  opt = KdeOptions();
  opt.threads = -1;
  EXPECT_THROW(kernel_density(x, opt), InputError);
  StateSet bad = x;
  bad(3, 1) = std::numeric_limits<double>::infinity();
  EXPECT_THROW(kernel_density(bad, KdeOptions()), InputError);
  EXPECT_THROW(kernel_density(StateSet(0, 2), KdeOptions()), InputError);
  EXPECT_THROW(kernel_density(StateSet::Zero(1, 2), KdeOptions()), InputError);   // rule needs 2
  EXPECT_THROW(kernel_density(StateSet::Zero(20, 2), KdeOptions()), InputError);  // h = 0
  opt = KdeOptions();
  opt.bandwidth = 0.5;
  EXPECT_NO_THROW(kernel_density(StateSet::Zero(1, 2), opt));
  EXPECT_THROW(kernel_density_exact(x, 0.0), InputError);
}

}  // namespace
}  // namespace dwplan::kernels
