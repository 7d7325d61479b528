// The sampled Markov chain (paper Section III-A, eq. approx_Gaussian) and its diagnostics.
#include "dwplan/chain/markov_chain.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>
#include <set>
#include <string>

#include "dwplan/error.hpp"
#include "dwplan/kernels/transition_assembly.hpp"
#include "dwplan/world/fractal_world.hpp"

namespace dwplan {
namespace {

constexpr double kRowSumTol = 1e-12;

StateSet random_points(std::int64_t n, const Eigen::Vector2d& lo, const Eigen::Vector2d& hi,
                       std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  StateSet x(n, 2);
  for (std::int64_t i = 0; i < n; ++i)
    for (int j = 0; j < 2; ++j) x(i, j) = std::uniform_real_distribution<double>(lo[j], hi[j])(rng);
  return x;
}

Box make_box(double x0, double y0, double x1, double y1) {
  return Box{Eigen::Vector2d(x0, y0), Eigen::Vector2d(x1, y1)};
}

// [0, 2] × [0, 1] split by a wall [0.95, 1.05] × [0, 1], optionally with a door at y ∈ [0.4, 0.6].
World wall_world(bool door) {
  std::vector<Box> walls;
  if (door) {
    walls.push_back(make_box(0.95, 0.0, 1.05, 0.4));
    walls.push_back(make_box(0.95, 0.6, 1.05, 1.0));
  } else {
    walls.push_back(make_box(0.95, 0.0, 1.05, 1.0));
  }
  return World(make_box(0, 0, 2, 1), {}, walls);
}

StateSet free_points(const World& w, std::int64_t n, std::uint64_t seed) {
  StateSet all = random_points(3 * n, Eigen::Vector2d(0, 0), Eigen::Vector2d(2, 1), seed);
  StateSet x(n, 2);
  std::int64_t k = 0;
  for (std::int64_t i = 0; i < all.rows() && k < n; ++i)
    if (w.is_free(all.row(i).data())) x.row(k++) = all.row(i);
  EXPECT_EQ(k, n);
  return x;
}

void expect_stochastic(const TransitionMatrix& p) {
  ASSERT_TRUE(p.isCompressed());
  for (Eigen::Index n = 0; n < p.rows(); ++n) {
    double sum = 0;
    int prev = -1;
    for (TransitionMatrix::InnerIterator it(p, n); it; ++it) {
      EXPECT_GE(it.value(), 0.0);
      EXPECT_GT(it.col(), prev) << "columns must be strictly ascending in row " << n;
      prev = static_cast<int>(it.col());
      sum += it.value();
    }
    EXPECT_NEAR(sum, 1.0, kRowSumTol) << "row " << n;
  }
}

void expect_bit_identical(const MarkovChain& a, const MarkovChain& b) {
  ASSERT_EQ(a.P.rows(), b.P.rows());
  ASSERT_EQ(a.P.nonZeros(), b.P.nonZeros());
  const auto nnz = static_cast<std::size_t>(a.P.nonZeros());
  EXPECT_EQ(std::memcmp(a.P.outerIndexPtr(), b.P.outerIndexPtr(), sizeof(int) * (a.P.rows() + 1)),
            0);
  EXPECT_EQ(std::memcmp(a.P.innerIndexPtr(), b.P.innerIndexPtr(), sizeof(int) * nnz), 0);
  EXPECT_EQ(std::memcmp(a.P.valuePtr(), b.P.valuePtr(), sizeof(double) * nnz), 0);
  ASSERT_EQ(a.density.size(), b.density.size());
  EXPECT_EQ(std::memcmp(a.density.data(), b.density.data(), sizeof(double) * a.density.size()), 0);
  EXPECT_EQ(a.summary.consistency.mean_error_all.median,
            b.summary.consistency.mean_error_all.median);
}

TEST(MarkovChain, RowsAreStochasticAndSummaryIsConsistent) {
  const StateSet x = random_points(3000, Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 1), 1);
  const SingleIntegrator dyn(2, 1.0);
  ChainOptions opt;
  opt.h = 0.001;
  const MarkovChain chain = build_markov_chain(x, dyn, nullptr, opt);
  expect_stochastic(chain.P);
  const ChainSummary& s = chain.summary;
  EXPECT_EQ(s.states, 3000);
  EXPECT_EQ(s.dim, 2);
  EXPECT_EQ(s.nnz, chain.P.nonZeros());
  EXPECT_EQ(s.removed_by_obstacles, 0);
  EXPECT_EQ(s.candidate_transitions, s.nnz);
  EXPECT_LE(s.nnz_row_min, s.nnz_row_median);
  EXPECT_LE(s.nnz_row_median, s.nnz_row_max);
  EXPECT_GT(s.nnz_row_min, 1);
  EXPECT_GT(s.kde_bandwidth, 0);
  EXPECT_EQ(chain.density.size(), 3000);
  EXPECT_EQ(s.consistency.mean_error_all.count, 3000);
  EXPECT_GT(s.consistency.mean_error_interior.count, 1000);
  EXPECT_GE(s.threads, 1);
}

// Dense reference of eq. approx_Gaussian, independent of the k-d tree and the assembly kernel.
Eigen::MatrixXd reference_chain(const StateSet& x, const Eigen::VectorXd& psi, double h,
                                double sigma, double r, const World* world) {
  const Eigen::Index n = x.rows();
  Eigen::MatrixXd p = Eigen::MatrixXd::Zero(n, n);
  const double var = h * sigma * sigma;
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index j = 0; j < n; ++j) {
      const double q = (x.row(j) - x.row(i)).squaredNorm() / var;
      if (q > r * r) continue;
      if (world && i != j && !world->segment_free(x.row(i).data(), x.row(j).data())) continue;
      p(i, j) = std::exp(-0.5 * q) / (psi.size() ? psi[j] : 1.0);
    }
    p.row(i) /= p.row(i).sum();
  }
  return p;
}

TEST(MarkovChain, MatchesDenseReferenceWithTruncationAndWall) {
  const World world = wall_world(/*door=*/true);
  const StateSet x = free_points(world, 600, 2);
  const SingleIntegrator dyn(2, 1.3);
  for (bool weights : {true, false}) {
    ChainOptions opt;
    opt.h = 0.004;
    opt.mahalanobis_radius = 2.5;
    opt.importance_weights = weights;
    const MarkovChain chain = build_markov_chain(x, dyn, &world, opt);
    const Eigen::MatrixXd ref =
        reference_chain(x, chain.density, opt.h, 1.3, opt.mahalanobis_radius, &world);
    const Eigen::MatrixXd got(chain.P);
    // Same pattern exactly: truncation radius and wall respected, nothing else dropped.
    EXPECT_TRUE(((got.array() > 0) == (ref.array() > 0)).all());
    EXPECT_LE((got - ref).cwiseAbs().maxCoeff(), 1e-14);
    EXPECT_GT(chain.summary.removed_by_obstacles, 0);
  }
}

TEST(MarkovChain, WallBlocksTransitionsAndDoorLetsThemThrough) {
  const SingleIntegrator dyn(2, 1.0);
  ChainOptions opt;
  opt.h = 0.003;
  for (bool door : {false, true}) {
    const World world = wall_world(door);
    const StateSet x = free_points(world, 2000, 3);
    const MarkovChain chain = build_markov_chain(x, dyn, &world, opt);
    expect_stochastic(chain.P);
    std::int64_t crossing = 0;
    for (Eigen::Index n = 0; n < chain.P.rows(); ++n)
      for (TransitionMatrix::InnerIterator it(chain.P, n); it; ++it)
        if ((x(n, 0) < 1.0) != (x(it.col(), 0) < 1.0)) {
          ++crossing;
          if (door) {  // through the gap only
            const double t = (1.0 - x(n, 0)) / (x(it.col(), 0) - x(n, 0));
            const double y = x(n, 1) + t * (x(it.col(), 1) - x(n, 1));
            EXPECT_GE(y, 0.4);
            EXPECT_LE(y, 0.6);
          }
        }
    if (door)
      EXPECT_GT(crossing, 0);
    else
      EXPECT_EQ(crossing, 0);
    EXPECT_GT(chain.summary.removed_by_obstacles, 0);
    // Without the world the same states do cross.
    if (!door) {
      const MarkovChain free_chain = build_markov_chain(x, dyn, nullptr, opt);
      EXPECT_GT(free_chain.summary.nnz, chain.summary.nnz);
      EXPECT_EQ(free_chain.summary.nnz - chain.summary.nnz, chain.summary.removed_by_obstacles);
    }
  }
}

TEST(MarkovChain, OneAndTwoThreadsBitIdentical) {
  const World world = wall_world(true);
  const StateSet x = free_points(world, 3000, 4);
  const SingleIntegrator dyn(2, 1.0);
  ChainOptions opt;
  opt.h = 0.002;
  for (const World* w : {static_cast<const World*>(nullptr), &world}) {
    opt.threads = 1;
    const MarkovChain a = build_markov_chain(x, dyn, w, opt);
    opt.threads = 2;
    const MarkovChain b = build_markov_chain(x, dyn, w, opt);
    EXPECT_EQ(a.summary.threads, 1);
    EXPECT_EQ(b.summary.threads, 2);
    expect_bit_identical(a, b);
  }
  // The kernel alone, with chunks of one row (many tasks) against one chunk.
  const kernels::NeighbourIndex index(x);
  kernels::CovarianceSet cov(x.rows(), 4);
  cov.setZero();
  cov.col(0).setConstant(0.002);
  cov.col(3).setConstant(0.003);
  kernels::AssemblyOptions aopt;
  aopt.threads = 1;
  aopt.rows_per_chunk = x.rows();
  const auto a = kernels::assemble_transitions(index, x, cov, nullptr, &world, aopt);
  aopt.threads = 2;
  aopt.rows_per_chunk = 1;
  const auto b = kernels::assemble_transitions(index, x, cov, nullptr, &world, aopt);
  ASSERT_EQ(a.P.nonZeros(), b.P.nonZeros());
  EXPECT_EQ(std::memcmp(a.P.valuePtr(), b.P.valuePtr(), sizeof(double) * a.P.nonZeros()), 0);
  EXPECT_EQ(std::memcmp(a.P.innerIndexPtr(), b.P.innerIndexPtr(), sizeof(int) * a.P.nonZeros()), 0);
  EXPECT_EQ(a.removed_by_obstacles, b.removed_by_obstacles);
}

TEST(MarkovChain, UnderestimatedCapacityGrowsAndMatchesPermutedChain) {
  // P's arrays are sized from every 2nd row here (N = 10,000): put isolated states at even
  // indices and a dense cluster at odd ones, so the estimate is ~100× too small and the arrays
  // must grow many times; the permuted set (cluster at even indices) is estimated well. Both
  // must give the same chain up to the permutation (column order, hence rounding, differs).
  const std::int64_t n = 10000;
  const StateSet cluster =
      random_points(n / 2, Eigen::Vector2d(0, 0), Eigen::Vector2d(0.3, 0.3), 11);
  StateSet a(n, 2), b(n, 2);
  for (std::int64_t i = 0; i < n / 2; ++i) {
    const Eigen::RowVector2d far(10.0 + 10.0 * static_cast<double>(i), -50.0);
    a.row(2 * i) = far;
    a.row(2 * i + 1) = cluster.row(i);
    b.row(2 * i) = cluster.row(i);
    b.row(2 * i + 1) = far;
  }
  const SingleIntegrator dyn(2, 1.0);
  ChainOptions opt;
  opt.h = 1e-4;
  opt.allow_self_loops = true;
  opt.importance_weights = false;
  const MarkovChain ca = build_markov_chain(a, dyn, nullptr, opt);
  const MarkovChain cb = build_markov_chain(b, dyn, nullptr, opt);
  expect_stochastic(ca.P);
  EXPECT_EQ(ca.summary.self_loops_added, n / 2);
  EXPECT_GT(ca.summary.nnz, 50 * n);
  ASSERT_EQ(ca.summary.nnz, cb.summary.nnz);
  auto swap_parity = [](Eigen::Index i) { return i % 2 == 0 ? i + 1 : i - 1; };
  double worst = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    ASSERT_EQ(ca.P.row(i).nonZeros(), cb.P.row(swap_parity(i)).nonZeros());
    for (TransitionMatrix::InnerIterator it(ca.P, i); it; ++it)
      worst =
          std::max(worst, std::abs(it.value() - cb.P.coeff(swap_parity(i), swap_parity(it.col()))));
  }
  EXPECT_LE(worst, 1e-15);
}

TEST(MarkovChain, AnisotropicDoubleIntegratorMatchesSigmaInTheInterior) {
  // h = 0.1, gain 1, σ = 1: Σ = [[h³/3, h²/2], [h²/2, h]], correlation √3/2, std (0.018, 0.32).
  const double h = 0.1;
  const StateSet x = grid_states(Eigen::Vector2d(-0.15, -2.0), Eigen::Vector2d(0.15, 2.0),
                                 {61, 81});  // spacing (0.005, 0.05)
  const DoubleIntegrator dyn(1.0, 1.0);
  ChainOptions opt;
  opt.h = h;
  opt.mahalanobis_radius = 4.0;
  opt.allow_self_loops = true;  // states whose μ leaves the grid (its corners) have no neighbour
  const MarkovChain chain = build_markov_chain(x, dyn, nullptr, opt);
  expect_stochastic(chain.P);
  const LocalConsistency lc = local_consistency(chain, dyn, nullptr, opt);
  Eigen::Matrix2d sigma;
  sigma << h * h * h / 3, h * h / 2, h * h / 2, h;
  int interior = 0;
  for (Eigen::Index n = 0; n < x.rows(); ++n) {
    const Eigen::Vector2d mu(x(n, 0) + h * x(n, 1), x(n, 1));
    // Independent interior test: the 4.5-std box around μ lies inside the grid.
    if (std::abs(mu[0]) + 4.5 * std::sqrt(sigma(0, 0)) > 0.15 ||
        std::abs(mu[1]) + 4.5 * std::sqrt(sigma(1, 1)) > 2.0)
      continue;
    ++interior;
    EXPECT_EQ(lc.interior[n], 1) << "state " << n;
    // Chain covariance by hand.
    Eigen::Vector2d ybar = Eigen::Vector2d::Zero();
    for (TransitionMatrix::InnerIterator it(chain.P, n); it; ++it)
      ybar += it.value() * x.row(it.col()).transpose();
    Eigen::Matrix2d c = Eigen::Matrix2d::Zero();
    for (TransitionMatrix::InnerIterator it(chain.P, n); it; ++it) {
      const Eigen::Vector2d e = x.row(it.col()).transpose() - ybar;
      c += it.value() * e * e.transpose();
    }
    // r = 4 keeps 99.97 % of the mass: Σ within 3 % entrywise (relative to each std product),
    // correlation within 0.02 of √3/2, mean within 0.05 std.
    EXPECT_NEAR(c(0, 0) / sigma(0, 0), 1.0, 0.03) << "state " << n;
    EXPECT_NEAR(c(1, 1) / sigma(1, 1), 1.0, 0.03) << "state " << n;
    EXPECT_NEAR(c(0, 1) / std::sqrt(c(0, 0) * c(1, 1)), std::sqrt(3.0) / 2, 0.02);
    EXPECT_LE(lc.mean_error[n], 0.05);
    EXPECT_LE(lc.cov_error[n], 0.03);
    EXPECT_NEAR(lc.diffusion_ratio[n], 1.0, 0.03);
  }
  EXPECT_GT(interior, 300);
}

TEST(MarkovChain, BadInputsThrowNamingTheField) {
  const StateSet x = random_points(200, Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 1), 5);
  const SingleIntegrator dyn(2, 1.0);
  auto expect_error = [&](const StateSet& states, const Dynamics& d, const World* w,
                          const ChainOptions& o, const std::string& needle) {
    try {
      build_markov_chain(states, d, w, o);
      ADD_FAILURE() << "no error, expected one mentioning '" << needle << "'";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  ChainOptions opt;
  StateSet bad = x;
  bad(17, 1) = std::nan("");
  expect_error(bad, dyn, nullptr, opt, "17");
  bad(17, 1) = std::numeric_limits<double>::infinity();
  expect_error(bad, dyn, nullptr, opt, "17");
  for (double h : {0.0, -0.01, std::nan("")}) {
    opt = ChainOptions();
    opt.h = h;
    expect_error(x, dyn, nullptr, opt, "ChainOptions.h");
  }
  for (double r : {0.0, -1.0, std::numeric_limits<double>::infinity()}) {
    opt = ChainOptions();
    opt.mahalanobis_radius = r;
    expect_error(x, dyn, nullptr, opt, "ChainOptions.mahalanobis_radius");
  }
  opt = ChainOptions();
  opt.threads = -2;
  expect_error(x, dyn, nullptr, opt, "ChainOptions.threads");
  opt = ChainOptions();
  opt.kde.bandwidth = -1;
  expect_error(x, dyn, nullptr, opt, "KdeOptions.bandwidth");
  EXPECT_THROW(SingleIntegrator(2, 0.0), InputError);  // σ ≤ 0
  EXPECT_THROW(SingleIntegrator(2, -1.0), InputError);
  opt = ChainOptions();
  expect_error(x, SingleIntegrator(3, 1.0), nullptr, opt, "state_dim");  // d mismatch
  const World w3(Box{Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones()}, {}, {});
  expect_error(x, dyn, &w3, opt, "world");
  expect_error(StateSet(0, 2), dyn, nullptr, opt, "");  // empty set
  EXPECT_THROW(build_markov_chain(StateSet(0, 2), dyn, nullptr, opt), InputError);
  opt.h = -1;
  EXPECT_THROW(opt.validate(), InputError);
}

TEST(MarkovChain, IsolatedStatesErrorOrSelfLoop) {
  // A cluster plus two far-away states (indices 3 and 41 after placement).
  StateSet x = random_points(60, Eigen::Vector2d(0, 0), Eigen::Vector2d(0.3, 0.3), 6);
  x.row(3) << 5.0, 5.0;
  x.row(41) << -5.0, 2.0;
  const SingleIntegrator dyn(2, 1.0);
  ChainOptions opt;
  try {
    build_markov_chain(x, dyn, nullptr, opt);
    ADD_FAILURE() << "isolated states accepted";
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("2 of 60 states"), std::string::npos) << msg;
    EXPECT_NE(msg.find("first indices: 3 41"), std::string::npos) << msg;
  }
  opt.allow_self_loops = true;
  const MarkovChain chain = build_markov_chain(x, dyn, nullptr, opt);
  expect_stochastic(chain.P);
  EXPECT_EQ(chain.summary.self_loops_added, 2);
  EXPECT_EQ(chain.P.coeff(3, 3), 1.0);
  EXPECT_EQ(chain.P.coeff(41, 41), 1.0);
  EXPECT_EQ(chain.P.row(3).nonZeros(), 1);
  // More than 10: the message lists only the first 10.
  StateSet sparse(30, 2);
  for (int i = 0; i < 30; ++i) sparse.row(i) << 10.0 * i, 0.0;
  opt.allow_self_loops = false;
  try {
    build_markov_chain(sparse, dyn, nullptr, opt);
    ADD_FAILURE();
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("30 of 30 states"), std::string::npos) << msg;
    EXPECT_NE(msg.find("first indices: 0 1 2 3 4 5 6 7 8 9."), std::string::npos) << msg;
  }
}

// ---- The fractal rooms world (depth 2, the paper's 25 rooms) ---------------------------------

// Strongly connected ⇔ every state is reachable from 0 in the graph of P and in its transpose.
bool strongly_connected(const TransitionMatrix& p) {
  const Eigen::Index n = p.rows();
  const TransitionMatrix pt = p.transpose();
  for (const TransitionMatrix* g : {&p, &pt}) {
    std::vector<char> seen(static_cast<std::size_t>(n), 0);
    std::vector<Eigen::Index> stack{0};
    seen[0] = 1;
    Eigen::Index count = 1;
    while (!stack.empty()) {
      const Eigen::Index v = stack.back();
      stack.pop_back();
      for (TransitionMatrix::InnerIterator it(*g, v); it; ++it)
        if (it.value() > 0 && !seen[static_cast<std::size_t>(it.col())]) {
          seen[static_cast<std::size_t>(it.col())] = 1;
          ++count;
          stack.push_back(it.col());
        }
    }
    if (count != n) return false;
  }
  return true;
}

TEST(MarkovChain, StronglyConnectedCheckCanFail) {
  TransitionMatrix p(3, 3);
  p.insert(0, 1) = 1;
  p.insert(1, 0) = 1;
  p.insert(2, 0) = 1;
  p.makeCompressed();
  EXPECT_FALSE(strongly_connected(p));
  p.insert(1, 2) = 0.5;
  p.makeCompressed();
  EXPECT_TRUE(strongly_connected(p));
}

TEST(MarkovChain, FractalDepth2ChainIsIrreducibleWithEveryDoorwayUsed) {
  const SingleIntegrator dyn(2, 1.0);
  ChainOptions opt;  // h = 0.01, r = 3: the fractal setting
  for (std::uint64_t seed : {1, 2, 3}) {
    FractalOptions fo;
    fo.depth = 2;
    fo.seed = seed;
    const FractalWorld fw = make_fractal_world(fo);
    const MarkovChain chain = build_markov_chain(fw.states, dyn, &fw.world, opt);
    expect_stochastic(chain.P);
    EXPECT_EQ(chain.summary.states, 2500);
    EXPECT_GT(chain.summary.removed_by_obstacles, 0);
    EXPECT_TRUE(strongly_connected(chain.P)) << "seed " << seed;
    // Every doorway carries transitions both ways between the two rooms it joins, and there are
    // no transitions between rooms no door joins.
    std::set<std::pair<int, int>> used;
    for (Eigen::Index n = 0; n < chain.P.rows(); ++n)
      for (TransitionMatrix::InnerIterator it(chain.P, n); it; ++it)
        if (it.value() > 0 && fw.room[n] != fw.room[it.col()])
          used.insert({fw.room[n], fw.room[it.col()]});
    ASSERT_EQ(fw.doors.size(), 24u);
    for (const FractalDoor& door : fw.doors) {
      EXPECT_TRUE(used.count({door.room_a, door.room_b}))
          << "seed " << seed << " door " << door.room_a << "-" << door.room_b;
      EXPECT_TRUE(used.count({door.room_b, door.room_a}));
    }
    std::set<std::pair<int, int>> doors;
    for (const FractalDoor& door : fw.doors) {
      doors.insert({door.room_a, door.room_b});
      doors.insert({door.room_b, door.room_a});
    }
    for (const auto& pair : used)
      EXPECT_TRUE(doors.count(pair)) << pair.first << "-" << pair.second;
    // Local consistency (interior states, away from walls): the chain's one-step mean is within
    // a fraction of a step's std of μ and it diffuses at a sane fraction of h σ².
    const ConsistencyReport& c = chain.summary.consistency;
    EXPECT_GT(c.mean_error_interior.count, 100);
    EXPECT_LT(c.mean_error_interior.median, 0.25);
    EXPECT_GT(c.diffusion_ratio_interior.median, 0.6);
    EXPECT_LT(c.diffusion_ratio_interior.median, 1.05);
    EXPECT_LT(c.cov_error_interior.median, 0.5);
    // Walls truncate the rows of border states: they diffuse less than interior ones.
    EXPECT_LT(c.diffusion_ratio_all.median, c.diffusion_ratio_interior.median);
    // Recomputing the report gives the same figures.
    const ConsistencyReport again = consistency_report(chain, dyn, &fw.world, opt);
    EXPECT_EQ(again.mean_error_all.p95, c.mean_error_all.p95);
    EXPECT_EQ(again.diffusion_ratio_interior.count, c.diffusion_ratio_interior.count);
    // 1 and 2 threads: the same bits on the real world too.
    if (seed == 1) {
      ChainOptions o1 = opt, o2 = opt;
      o1.threads = 1;
      o2.threads = 2;
      expect_bit_identical(build_markov_chain(fw.states, dyn, &fw.world, o1),
                           build_markov_chain(fw.states, dyn, &fw.world, o2));
    }
  }
}

TEST(MarkovChain, MoveKeepsTheSameArrays) {
  const StateSet x = random_points(500, Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 1), 12);
  MarkovChain a = build_markov_chain(x, SingleIntegrator(2, 1.0), nullptr, ChainOptions());
  const double* values = a.P.valuePtr();
  const MarkovChain b(std::move(a));
  EXPECT_EQ(b.P.valuePtr(), values);  // no deep copy
  MarkovChain c;
  c = build_markov_chain(x, SingleIntegrator(2, 1.0), nullptr, ChainOptions());
  expect_bit_identical(b, c);
}

TEST(MarkovChain, ErrorStatsNearestRank) {
  Eigen::VectorXd v(5);
  v << 5, 1, 4, 2, 3;
  const ErrorStats s = error_stats(v, nullptr);
  EXPECT_EQ(s.count, 5);
  EXPECT_EQ(s.median, 3);
  EXPECT_EQ(s.p95, 5);
  EXPECT_EQ(s.max, 5);
  const std::vector<std::uint8_t> mask{1, 1, 0, 0, 0};
  const ErrorStats m = error_stats(v, &mask);
  EXPECT_EQ(m.count, 2);
  EXPECT_EQ(m.median, 1);
  EXPECT_EQ(m.max, 5);
  EXPECT_EQ(error_stats(Eigen::VectorXd(), nullptr).count, 0);
}

}  // namespace
}  // namespace dwplan
