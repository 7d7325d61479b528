#include "dwplan/local/local_planner.hpp"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <Eigen/SparseLU>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "dwplan/chain/dynamics.hpp"
#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/error.hpp"
#include "dwplan/planning/linear_operator.hpp"
#include "dwplan/planning/multiscale_planner.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "dwplan/planning/planning_metrics.hpp"
#include "dwplan/world/fractal_world.hpp"
#include "fractal_task_fixture.hpp"
#include "planning_test_chains.hpp"

namespace dwplan {
namespace {

constexpr double kEps = std::numeric_limits<double>::epsilon();
constexpr double kRowSumTolerance = 1e-12;      // rows of P*, Σ occupancy
constexpr double kBruteForceTolerance = 1e-12;  // sparse vs dense brute force (relative)
constexpr double kAllWaveletsTolerance = 1e-8;  // ẑ with every wavelet vs the Perron vector
// ‖d_compressed − d_full‖₁ on the 16 × 16 wall grid below, measured 0.084, 0.157, 0.220 at
// l = 1, 2, 3 with k_LP = 4 · 2^l (the projection on V_l plus averaging every 2^l-th step).
constexpr double kCompressedL1Bound = 0.5;

// A Gaussian random walk on an n × n grid of the unit square split by a wall at x = 0.5 with a
// door at y ∈ [0.4, 0.6] (P_nm ∝ exp(−d²/2σ²), d ≤ 3σ, no edge crossing the wall elsewhere).
struct WallGrid {
  Eigen::MatrixXd X;
  TransitionMatrix P;
};

bool crosses_wall(const Eigen::RowVector2d& a, const Eigen::RowVector2d& b) {
  if ((a.x() - 0.5) * (b.x() - 0.5) >= 0) return false;
  const double t = (0.5 - a.x()) / (b.x() - a.x());
  const double y = a.y() + t * (b.y() - a.y());
  return y < 0.4 || y > 0.6;
}

WallGrid wall_grid(int n, double sigma) {
  WallGrid c;
  c.X.resize(n * n, 2);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      c.X.row(i * n + j) << (i + 0.5) / n, (j + 0.5) / n;  // never on the wall x = 0.5
  const Eigen::Index N = c.X.rows();
  std::vector<Eigen::Triplet<double>> trip;
  for (Eigen::Index a = 0; a < N; ++a) {
    std::vector<std::pair<Eigen::Index, double>> row;
    double sum = 0;
    for (Eigen::Index b = 0; b < N; ++b) {
      const double d2 = (c.X.row(a) - c.X.row(b)).squaredNorm();
      if (d2 > 9 * sigma * sigma || crosses_wall(c.X.row(a), c.X.row(b))) continue;
      row.emplace_back(b, std::exp(-d2 / (2 * sigma * sigma)));
      sum += row.back().second;
    }
    for (auto& [b, w] : row) trip.emplace_back(a, b, w / sum);
  }
  c.P.resize(N, N);
  c.P.setFromTriplets(trip.begin(), trip.end());
  c.P.makeCompressed();
  return c;
}

// Goal disk on the right of the wall; the robot starts in the left room. A mild cost (v range
// 2.3): with 5.0 (v range 11, z down to 1e-5 like the fractal) the Galerkin solutions on partial
// bases have nonpositive ẑ where z is tiny, and the log-domain errors say little.
constexpr double kFreeCost = 0.3;
Task goal_task(const Eigen::MatrixXd& X, double h) {
  Task t;
  t.h = h;
  t.q.resize(X.rows());
  for (Eigen::Index n = 0; n < X.rows(); ++n)
    t.q[n] = (X.row(n) - Eigen::RowVector2d(0.85, 0.85)).norm() < 0.15 ? 0.0 : kFreeCost;
  return t;
}

Eigen::Index nearest_state(const Eigen::MatrixXd& X, const Eigen::RowVector2d& x) {
  Eigen::Index best = 0;
  (X.rowwise() - x).rowwise().squaredNorm().minCoeff(&best);
  return best;
}

Eigen::SparseVector<double> row_of(const TransitionMatrix& P, Eigen::Index n) {
  Eigen::SparseVector<double> r(P.cols());
  for (TransitionMatrix::InnerIterator it(P, n); it; ++it) r.insert(it.index()) = it.value();
  return r;
}

class LocalPlannerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    chain_ = new WallGrid(wall_grid(16, 0.06));
    TreeOptions to;
    to.precision = 1e-7;
    to.threads = 1;
    tree_ = new DiffusionWaveletTree(DiffusionWaveletTree::build(chain_->P, to, &chain_->X));
    task_ = new Task(goal_task(chain_->X, 0.1));
    QPOperator A(chain_->P, weights_ = task_->weights(), 1);
    EigenOptions eo;
    eo.tolerance = 1e-13;
    reference_ = new EigenResult(shift_invert(A, eo));
  }
  static void TearDownTestSuite() {
    delete chain_;
    delete tree_;
    delete task_;
    delete reference_;
  }
  // A level with wavelets below it and a few bases (|X_l| well below |X|).
  static int test_level() {
    for (int l = 1; l <= tree_->levels(); ++l)
      if (tree_->dim(l) <= tree_->dim(0) / 4) return l;
    return tree_->levels();
  }
  static PlanResult global_plan(int level) {
    PlannerOptions po;
    po.level = level;
    po.tolerance = 1e-11;
    po.threads = 1;
    return plan_multiscale(*tree_, chain_->P, *task_, po);
  }
  static Eigen::VectorXd robot_first_step(const Eigen::VectorXd& z) {
    const Eigen::Index n = nearest_state(chain_->X, Eigen::RowVector2d(0.15, 0.15));
    return optimal_first_step(row_of(chain_->P, n), z);
  }
  static WallGrid* chain_;
  static DiffusionWaveletTree* tree_;
  static Task* task_;
  static Eigen::VectorXd weights_;
  static EigenResult* reference_;
};
WallGrid* LocalPlannerTest::chain_ = nullptr;
DiffusionWaveletTree* LocalPlannerTest::tree_ = nullptr;
Task* LocalPlannerTest::task_ = nullptr;
Eigen::VectorXd LocalPlannerTest::weights_;
EigenResult* LocalPlannerTest::reference_ = nullptr;

TEST_F(LocalPlannerTest, FixtureHasSeveralLevelsWithWavelets) {
  ASSERT_TRUE(reference_->ok()) << reference_->message;
  ASSERT_GE(tree_->levels(), 3);
  const int l = test_level();
  EXPECT_GE(l, 2);
  EXPECT_LT(tree_->dim(l), tree_->dim(0) / 3);
}

TEST(OptimalTransition, RowsSumToOneAndPatternIsThatOfP) {
  const TransitionMatrix P = testing::random_chain(60, 4, 7);
  Eigen::VectorXd z(60);
  for (int n = 0; n < 60; ++n) z[n] = 0.55 + 0.45 * std::sin(1.7 * n);  // in [0.1, 1]
  z[5] = 1e-12;  // a floored entry: its transitions stay in the pattern
  const OptimalTransition opt = optimal_transition(P, z);
  ASSERT_EQ(opt.P_star.nonZeros(), P.nonZeros());
  for (Eigen::Index n = 0; n < P.rows(); ++n) {
    TransitionMatrix::InnerIterator a(P, n), b(opt.P_star, n);
    double sum = 0;
    for (; a && b; ++a, ++b) {
      EXPECT_EQ(a.index(), b.index());
      EXPECT_NEAR(b.value(), a.value() * z[a.index()] / opt.expected_z[n], 4 * kEps);
      EXPECT_GT(b.value(), 0);
      sum += b.value();
    }
    EXPECT_FALSE(a || b) << "row " << n << " has a different pattern";
    EXPECT_NEAR(sum, 1.0, kRowSumTolerance) << "row " << n;
  }
  const Eigen::MatrixXd t(opt.P_star_t), s(opt.P_star);
  EXPECT_EQ((t - s.transpose()).cwiseAbs().maxCoeff(), 0.0);
}

TEST(OptimalTransition, RejectsBadDesirability) {
  const TransitionMatrix P = testing::random_chain(20, 2, 3);
  Eigen::VectorXd z = Eigen::VectorXd::Ones(20);
  z[4] = 0;
  EXPECT_THROW(optimal_transition(P, z), InputError);
  z[4] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(optimal_transition(P, z), InputError);
  EXPECT_THROW(optimal_transition(P, Eigen::VectorXd::Ones(19)), InputError);
}

TEST(OptimalFirstStep, IsPassiveRowTimesDesirabilityNormalized) {
  Eigen::SparseVector<double> p(6);
  p.insert(1) = 0.2;
  p.insert(3) = 0.5;
  p.insert(4) = 0.3;
  Eigen::VectorXd z(6);
  z << 1, 0.5, 1, 0.25, 2, 1;
  const Eigen::VectorXd p1 = optimal_first_step(p, z);
  const double sum = 0.2 * 0.5 + 0.5 * 0.25 + 0.3 * 2;
  Eigen::VectorXd expected = Eigen::VectorXd::Zero(6);
  expected[1] = 0.1 / sum;
  expected[3] = 0.125 / sum;
  expected[4] = 0.6 / sum;
  EXPECT_LE((p1 - expected).cwiseAbs().maxCoeff(), 4 * kEps);
  EXPECT_NEAR(p1.sum(), 1.0, kRowSumTolerance);
  Eigen::SparseVector<double> bad(6);
  bad.insert(2) = -0.1;
  EXPECT_THROW(optimal_first_step(bad, z), InputError);
  EXPECT_THROW(optimal_first_step(Eigen::SparseVector<double>(6), z), InputError);  // sum 0
  EXPECT_THROW(optimal_first_step(p, Eigen::VectorXd::Ones(5)), InputError);
}

TEST(Occupancy, FullMatchesDenseBruteForceAndIsADistribution) {
  const TransitionMatrix P = testing::random_chain(40, 3, 11);
  const Eigen::VectorXd z = Eigen::VectorXd::LinSpaced(40, 0.05, 1.0);
  const OptimalTransition opt = optimal_transition(P, z);
  Eigen::SparseVector<double> row(40);
  row.insert(3) = 0.5;
  row.insert(17) = 0.5;
  const Eigen::VectorXd p1 = optimal_first_step(row, z);
  const int k_lp = 37;
  const Eigen::VectorXd d = occupancy_full(opt, p1, k_lp, 1);
  // Brute force: d = (1/k) Σ_{k=1}^{k_LP} p1ᵀ (P*)^{k−1}, dense matrices.
  const Eigen::MatrixXd Ps(opt.P_star);
  Eigen::RowVectorXd p = p1.transpose(), acc = Eigen::RowVectorXd::Zero(40);
  for (int k = 1; k <= k_lp; ++k) {
    acc += p;
    p = p * Ps;
  }
  acc /= k_lp;
  EXPECT_LE((d - acc.transpose()).cwiseAbs().maxCoeff(), kBruteForceTolerance);
  EXPECT_NEAR(d.sum(), 1.0, kRowSumTolerance);
  EXPECT_GE(d.minCoeff(), 0.0);
  EXPECT_TRUE((occupancy_full(opt, p1, k_lp, 2).array() == d.array()).all());
  EXPECT_THROW(occupancy_full(opt, p1, 0), InputError);
}

TEST_F(LocalPlannerTest, CompressedOccupancyAtLevelZeroEqualsFullExactly) {
  const PlanResult plan = global_plan(test_level());
  const OptimalTransition opt = optimal_transition(chain_->P, plan.z);
  const Eigen::VectorXd p1 = robot_first_step(plan.z);
  const Eigen::VectorXd full = occupancy_full(opt, p1, 24, 1);
  const Eigen::VectorXd compressed = occupancy_compressed(*tree_, opt, p1, 0, 24, 1);
  EXPECT_TRUE((full.array() == compressed.array()).all());
}

TEST_F(LocalPlannerTest, CompressedChainMatchesDenseBruteForce) {
  const PlanResult plan = global_plan(test_level());
  const OptimalTransition opt = optimal_transition(chain_->P, plan.z);
  const Eigen::MatrixXd Ps(opt.P_star);
  for (int l = 1; l <= std::min(3, tree_->levels()); ++l) {
    SCOPED_TRACE(l);
    const CompressedOptimalChain c1 = compress_optimal_chain(*tree_, opt, l, 1);
    const CompressedOptimalChain c2 = compress_optimal_chain(*tree_, opt, l, 2);
    const Eigen::MatrixXd phi(tree_->scaling_functions(l));
    Eigen::MatrixXd Y = phi;
    for (int k = 0; k < (1 << l); ++k) Y = Ps * Y;
    const Eigen::MatrixXd expected = phi.transpose() * Y;
    const Eigen::MatrixXd got(c1.P_bar);
    EXPECT_LE((got - expected).cwiseAbs().maxCoeff(), kBruteForceTolerance);
    EXPECT_EQ(c1.steps, 1 << l);
    EXPECT_TRUE((Eigen::MatrixXd(c2.P_bar).array() == got.array()).all()) << "thread-dependent";
    EXPECT_EQ(Eigen::MatrixXd(c1.P_bar_t), got.transpose());
  }
}

TEST_F(LocalPlannerTest, CompressedOccupancyIsCloseToFull) {
  const PlanResult plan = global_plan(test_level());
  const OptimalTransition opt = optimal_transition(chain_->P, plan.z);
  const Eigen::VectorXd p1 = robot_first_step(plan.z);
  for (int l = 1; l <= std::min(3, tree_->levels()); ++l) {
    SCOPED_TRACE(l);
    const int k_lp = 4 << l;
    const Eigen::VectorXd full = occupancy_full(opt, p1, k_lp, 1);
    const Eigen::VectorXd d = occupancy_compressed(*tree_, opt, p1, l, k_lp, 1);
    const double l1 = (d - full).lpNorm<1>();
    RecordProperty("l1_level_" + std::to_string(l), std::to_string(l1));
    EXPECT_LE(l1, kCompressedL1Bound);
    EXPECT_NEAR(d.sum(), 1.0, 0.1);  // the projection keeps most of the mass
    EXPECT_TRUE((occupancy_compressed(*tree_, opt, p1, l, k_lp, 2).array() == d.array()).all());
  }
}

TEST_F(LocalPlannerTest, CompressedOccupancyRequiresAMultipleOfTwoToTheL) {
  const PlanResult plan = global_plan(test_level());
  const OptimalTransition opt = optimal_transition(chain_->P, plan.z);
  const Eigen::VectorXd p1 = robot_first_step(plan.z);
  try {
    occupancy_compressed(*tree_, opt, p1, 2, 6, 1);
    FAIL() << "k_lp = 6 at l = 2 must throw";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("k_lp = 6"), std::string::npos) << what;
    EXPECT_NE(what.find("2^l = 4"), std::string::npos) << what;
  }
  EXPECT_THROW(occupancy_compressed(*tree_, opt, p1, 2, 0, 1), InputError);
  LocalPlanOptions o;
  o.k_lp = 12;
  EXPECT_THROW(o.resolved_k_lp(3), InputError);
  EXPECT_EQ(o.resolved_k_lp(2), 12);
  o.k_lp = 0;
  EXPECT_EQ(o.resolved_k_lp(3), 32);
}

TEST_F(LocalPlannerTest, ScoresMatchDenseBruteForce) {
  const int l = test_level();
  const WaveletDictionary dict = wavelet_dictionary(*tree_, l);
  ASSERT_EQ(dict.psi.cols(), tree_->dim(0) - tree_->dim(l));
  ASSERT_EQ(dict.ids.size(), static_cast<std::size_t>(dict.psi.cols()));
  Eigen::MatrixXd dense(tree_->dim(0), 0);
  for (int j = 0; j < l; ++j) {
    const Eigen::MatrixXd psi_j(tree_->wavelet_functions(j));
    Eigen::MatrixXd grown(dense.rows(), dense.cols() + psi_j.cols());
    grown << dense, psi_j;
    dense = grown;
    EXPECT_EQ(dict.level_offset[j + 1] - dict.level_offset[j], psi_j.cols());
  }
  const Eigen::VectorXd d = Eigen::VectorXd::LinSpaced(tree_->dim(0), 0.0, 1.0);
  const Eigen::VectorXd s = wavelet_scores(dict, d, 1);
  const Eigen::VectorXd expected = dense.cwiseAbs().transpose() * d;
  EXPECT_LE((s - expected).cwiseAbs().maxCoeff(), kBruteForceTolerance * expected.maxCoeff());
  EXPECT_TRUE((wavelet_scores(dict, d, 2).array() == s.array()).all());
  for (std::size_t c = 0; c < dict.ids.size(); ++c) {
    const WaveletId id = dict.ids[c];
    ASSERT_GE(id.level, 0);
    ASSERT_LT(id.level, l);
    EXPECT_EQ(dict.level_offset[id.level] + id.column, static_cast<std::int64_t>(c));
  }
  // [Φ_l, Ψ_{0:l−1}] is an orthonormal basis of V_0.
  const Eigen::MatrixXd phi(tree_->scaling_functions(l));
  Eigen::MatrixXd B(phi.rows(), phi.cols() + dense.cols());
  B << phi, dense;
  EXPECT_LE(
      (B.transpose() * B - Eigen::MatrixXd::Identity(B.cols(), B.cols())).cwiseAbs().maxCoeff(),
      1e-9);
}

TEST(SelectWavelets, TopKPicksTheLargestAndThresholdIsRelative) {
  Eigen::VectorXd s(8);
  s << 0.1, 0.9, 0.3, 0.9, 0.0, 0.5, 0.05, 0.7;
  LocalPlanOptions o;
  o.top_k = 3;
  EXPECT_EQ(select_wavelets(s, o), (std::vector<std::int64_t>{1, 3, 7}));
  o.top_k = 100;  // capped at the number of wavelets
  EXPECT_EQ(select_wavelets(s, o).size(), 8u);
  o.top_k = 0;  // default 5 % → at least 1
  EXPECT_EQ(select_wavelets(s, o), (std::vector<std::int64_t>{1}));
  o.selection = WaveletSelection::threshold;
  o.score_threshold = 0.5;  // s ≥ 0.45
  EXPECT_EQ(select_wavelets(s, o), (std::vector<std::int64_t>{1, 3, 7, 5}));
  o.max_wavelets = 2;
  EXPECT_EQ(select_wavelets(s, o), (std::vector<std::int64_t>{1, 3}));
  o.max_wavelets = 0;
  o.score_threshold = 1.0;
  EXPECT_EQ(select_wavelets(s, o), (std::vector<std::int64_t>{1, 3}));
  EXPECT_TRUE(select_wavelets(Eigen::VectorXd(0), o).empty());
  EXPECT_TRUE(select_wavelets(Eigen::VectorXd::Zero(4), o).empty());  // no positive score
  EXPECT_EQ(parse_wavelet_selection("threshold"), WaveletSelection::threshold);
  EXPECT_STREQ(to_string(WaveletSelection::top_k), "top_k");
  EXPECT_THROW(parse_wavelet_selection("best"), InputError);
}

TEST_F(LocalPlannerTest, AllWaveletsReproduceTheFullResolutionPerronVector) {
  const int l = test_level();
  const PlanResult plan = global_plan(l);
  const WaveletDictionary dict = wavelet_dictionary(*tree_, l);
  std::vector<std::int64_t> all(static_cast<std::size_t>(dict.psi.cols()));
  for (std::size_t c = 0; c < all.size(); ++c) all[c] = static_cast<std::int64_t>(c);
  LocalPlanOptions o;
  o.tolerance = 1e-12;
  o.threads = 1;
  const AugmentedSolution dense =
      solve_augmented(*tree_, chain_->P, *task_, dict, all, plan.at(l).w, o);
  ASSERT_EQ(dense.status, EigenStatus::converged) << dense.message;
  EXPECT_EQ(dense.method, "dense");
  EXPECT_EQ(dense.dim, tree_->dim(0));
  EXPECT_EQ(dense.nonpositive, 0);
  const Eigen::VectorXd& z = reference_->z;  // max 1
  EXPECT_LE((dense.z - z).cwiseAbs().maxCoeff(), kAllWaveletsTolerance);
  EXPECT_NEAR(dense.lambda, reference_->lambda, kAllWaveletsTolerance * reference_->lambda);
  // The same by power iteration from [w_l; 0].
  o.dense_max_size = 0;
  o.tolerance = 1e-13;
  o.cold_start_reference = true;
  const AugmentedSolution power =
      solve_augmented(*tree_, chain_->P, *task_, dict, all, plan.at(l).w, o);
  ASSERT_EQ(power.status, EigenStatus::converged) << power.message;
  EXPECT_EQ(power.method, "power");
  EXPECT_GT(power.warm_iterations, 0);
  EXPECT_GT(power.cold_iterations, 0);
  EXPECT_LE((power.z - z).cwiseAbs().maxCoeff(), kAllWaveletsTolerance);
}

// Adding wavelets does NOT reduce the error monotonically: M = Bᵀ Q P B is a Galerkin projection
// of a non-symmetric operator, so neither λ̂ nor ẑ improves monotonically with nested bases
// (measured on this fixture, K = 10, 20, …: d-weighted error 0.085 (global) → 0.088, 0.071,
// 0.092, 0.096, 0.099, 0.096, 0.077, 0.080, 0.059, …, 0.004 at K = 190, 0 with all). What holds,
// and is tested: once half of the wavelets (the best scored) are in, the error is below the
// global plan's and keeps below it, and with all of them it vanishes.
TEST_F(LocalPlannerTest, WeightedErrorFallsBelowTheGlobalOneWithHalfTheWavelets) {
  const int l = test_level();
  const PlanResult plan = global_plan(l);
  LocalPlanOptions o;
  o.threads = 1;
  o.tolerance = 1e-11;
  const LocalPlanner planner(*tree_, chain_->P, *task_, plan, o);
  const Eigen::Index start = nearest_state(chain_->X, Eigen::RowVector2d(0.15, 0.15));
  const LocalPlanResult base = planner.plan(row_of(chain_->P, start), true);
  ASSERT_GT(base.candidate_wavelets, 40);
  const Eigen::VectorXd v = value_from_desirability(reference_->z);
  const Eigen::VectorXd weight = base.occupancy.cwiseMax(0.0);
  // Nested selections: the K best wavelets by score.
  LocalPlanOptions all = o;
  all.top_k = base.candidate_wavelets;
  const std::vector<std::int64_t> order = select_wavelets(base.scores, all);
  ASSERT_EQ(static_cast<std::int64_t>(order.size()), base.candidate_wavelets);
  const double before = weighted_value_error(v, plan.v, weight).mean_abs_offset;
  EXPECT_GT(before, 1e-2);  // the global plan has something to fix
  double last = before;
  for (std::size_t k = order.size() / 2; k <= order.size(); k += 10) {
    const std::vector<std::int64_t> subset(order.begin(), order.begin() + k);
    const AugmentedSolution s =
        solve_augmented(*tree_, chain_->P, *task_, planner.dictionary(), subset, plan.at(l).w, o);
    ASSERT_EQ(s.status, EigenStatus::converged) << s.message;
    last = weighted_value_error(v, s.v, weight).mean_abs_offset;
    EXPECT_LT(last, before) << "K = " << k;
  }
  const AugmentedSolution full =
      solve_augmented(*tree_, chain_->P, *task_, planner.dictionary(), order, plan.at(l).w, o);
  EXPECT_LT(weighted_value_error(v, full.v, weight).mean_abs_offset, 1e-6);
}

TEST_F(LocalPlannerTest, LocalPlannerReducesTheErrorWhereTheRobotGoes) {
  const int l = test_level();
  const PlanResult plan = global_plan(l);
  LocalPlanOptions o;
  o.threads = 1;
  o.top_k = (tree_->dim(0) - tree_->dim(l)) / 2;  // see the test above for why not 10 %
  const LocalPlanner planner(*tree_, chain_->P, *task_, plan, o);
  EXPECT_EQ(planner.k_lp(), 4 << l);
  const Eigen::Index start = nearest_state(chain_->X, Eigen::RowVector2d(0.15, 0.15));
  const LocalPlanResult r = planner.plan(row_of(chain_->P, start), true);
  ASSERT_EQ(r.solution.status, EigenStatus::converged) << r.solution.message;
  EXPECT_EQ(r.selected.size(), static_cast<std::size_t>(o.top_k));
  EXPECT_EQ(r.solution.dim, tree_->dim(l) + o.top_k);
  EXPECT_NEAR(r.first_step.sum(), 1.0, kRowSumTolerance);
  EXPECT_LE(r.occupancy_l1_difference, kCompressedL1Bound);
  EXPECT_NEAR(r.occupancy_sum, 1.0, 0.1);
  const Eigen::VectorXd v = value_from_desirability(reference_->z);
  const Eigen::VectorXd weight = r.occupancy.cwiseMax(0.0);
  const double before = weighted_value_error(v, plan.v, weight).mean_abs_offset;
  const double after = weighted_value_error(v, r.solution.v, weight).mean_abs_offset;
  RecordProperty("before", std::to_string(before));
  RecordProperty("after", std::to_string(after));
  EXPECT_LT(after, before);
  EXPECT_TRUE(r.solution.v.allFinite());
  EXPECT_DOUBLE_EQ(r.solution.z.maxCoeff(), 1.0);
  // Thread count does not change anything.
  LocalPlanOptions o2 = o;
  o2.threads = 2;
  const LocalPlanner planner2(*tree_, chain_->P, *task_, plan, o2);
  const LocalPlanResult r2 = planner2.plan(row_of(chain_->P, start), true);
  EXPECT_TRUE((r2.occupancy.array() == r.occupancy.array()).all());
  EXPECT_TRUE((r2.scores.array() == r.scores.array()).all());
  EXPECT_EQ(r2.selected, r.selected);
  EXPECT_TRUE((r2.solution.z.array() == r.solution.z.array()).all());
}

// LocalMethod::bellman_region: the most visited states are re-solved from the Bellman equation
// with the global ẑ as boundary values; positive, within the region cap, and better where the
// robot goes.
TEST_F(LocalPlannerTest, BellmanRegionReducesTheErrorWhereTheRobotGoes) {
  const int l = test_level();
  const PlanResult plan = global_plan(l);
  LocalPlanOptions o;
  o.threads = 1;
  o.method = LocalMethod::bellman_region;
  o.max_region_share = 0.2;
  const LocalPlanner planner(*tree_, chain_->P, *task_, plan, o);
  const Eigen::Index start = nearest_state(chain_->X, Eigen::RowVector2d(0.15, 0.15));
  const LocalPlanResult r = planner.plan(row_of(chain_->P, start), false);
  ASSERT_EQ(r.solution.status, EigenStatus::converged) << r.solution.message;
  EXPECT_EQ(r.solution.method, "bellman_region");
  EXPECT_TRUE(r.selected.empty());
  EXPECT_GE(r.region_states, 1);
  EXPECT_LE(r.region_states, static_cast<std::int64_t>(0.2 * static_cast<double>(tree_->dim(0))));
  EXPECT_GT(r.solution.z.minCoeff(), 0.0);
  EXPECT_DOUBLE_EQ(r.solution.z.maxCoeff(), 1.0);
  const Eigen::VectorXd v = value_from_desirability(reference_->z);
  const Eigen::VectorXd weight = r.occupancy.cwiseMax(0.0);
  const double before = weighted_value_error(v, plan.v, weight).mean_abs_offset;
  const double after = weighted_value_error(v, r.solution.v, weight).mean_abs_offset;
  RecordProperty("before", std::to_string(before));
  RecordProperty("after", std::to_string(after));
  EXPECT_LT(after, before);
  LocalPlanOptions bad = o;
  bad.region_mass = 0;
  EXPECT_THROW(bad.validate(), InputError);
  EXPECT_THROW(parse_local_method("wavelets"), InputError);
}

// solve_region_galerkin: with the whole state set as region it is the full-resolution problem;
// with no region it is the level-l Galerkin problem; on a partial region its rows are the linear
// Bellman equation there (the region is solved at full resolution, coupled to Φ_l elsewhere).
constexpr double kRegionBellmanTolerance = 1e-9;  // relative residual of λ̂ z_n = (Q P z)_n
TEST_F(LocalPlannerTest, RegionGalerkinSpansTheCoarsePlanAndTheRegion) {
  const int l = test_level();
  const PlanResult plan = global_plan(l);
  LocalPlanOptions o;
  o.threads = 1;
  o.tolerance = 1e-12;
  std::vector<Eigen::Index> all(static_cast<std::size_t>(tree_->states()));
  for (std::size_t n = 0; n < all.size(); ++n) all[n] = static_cast<Eigen::Index>(n);
  const AugmentedSolution whole = solve_region_galerkin(*tree_, chain_->P, *task_, l, all, o);
  ASSERT_EQ(whole.status, EigenStatus::converged) << whole.message;
  EXPECT_EQ(whole.method, "region_galerkin");
  EXPECT_EQ(whole.dim, tree_->states());  // every scaling function lies inside the region
  EXPECT_LE((whole.z - reference_->z).cwiseAbs().maxCoeff(), kAllWaveletsTolerance);
  EXPECT_NEAR(whole.lambda, reference_->lambda, kAllWaveletsTolerance);

  const AugmentedSolution none = solve_region_galerkin(*tree_, chain_->P, *task_, l, {}, o);
  ASSERT_EQ(none.status, EigenStatus::converged) << none.message;
  EXPECT_EQ(none.dim, tree_->dim(l));
  EXPECT_NEAR(none.lambda, plan.at(l).lambda, kAllWaveletsTolerance);

  // A region of 40 states around the goal: its rows satisfy the Bellman equation exactly.
  const Eigen::Index goal = nearest_state(chain_->X, Eigen::RowVector2d(0.85, 0.85));
  std::vector<Eigen::Index> region(all);
  std::stable_sort(region.begin(), region.end(), [&](Eigen::Index a, Eigen::Index b) {
    return (chain_->X.row(a) - chain_->X.row(goal)).squaredNorm() <
           (chain_->X.row(b) - chain_->X.row(goal)).squaredNorm();
  });
  region.resize(40);
  const AugmentedSolution part = solve_region_galerkin(*tree_, chain_->P, *task_, l, region, o);
  ASSERT_EQ(part.status, EigenStatus::converged) << part.message;
  ASSERT_EQ(part.nonpositive, 0);
  EXPECT_LE(part.dim, tree_->dim(l) + 40);
  const Eigen::VectorXd qpz = qp_matrix(chain_->P, weights_) * part.z;
  for (const Eigen::Index n : region)
    EXPECT_NEAR(part.lambda * part.z[n], qpz[n], kRegionBellmanTolerance * part.z[n]) << n;
  // The goal region carries the eigenvalue: λ̂ is closer to λ than the level-l plan's.
  EXPECT_LT(std::abs(part.lambda - reference_->lambda),
            std::abs(plan.at(l).lambda - reference_->lambda));

  std::vector<Eigen::Index> twice = {3, 5, 3};
  EXPECT_THROW(solve_region_galerkin(*tree_, chain_->P, *task_, l, twice, o), InputError);
  EXPECT_THROW(solve_region_galerkin(*tree_, chain_->P, *task_, l, {tree_->states()}, o),
               InputError);
}

TEST_F(LocalPlannerTest, CompressedStationaryLawAtLevelZeroIsThatOfTheOptimalChain) {
  const PlanResult plan = global_plan(0);
  const OptimalTransition opt = optimal_transition(chain_->P, plan.z);
  const CompressedOptimalChain chain = compress_optimal_chain(*tree_, opt, 0, 1);
  const Eigen::VectorXd mu = compressed_stationary_law(*tree_, chain);
  EXPECT_NEAR(mu.sum(), 1.0, kRowSumTolerance);
  EXPECT_GE(mu.minCoeff(), 0.0);
  const Eigen::VectorXd next = opt.P_star_t * mu;  // μ P*
  EXPECT_LE((next - mu).lpNorm<1>(), 1e-10);
}

// Expected number of steps to the goal set from `start` on the optimal chain of z (the chain's
// version of the closed loop's time to goal): (I − P*) t = 1 off the goal, t = 0 on it.
template <class InGoal>
double expected_steps_to(const TransitionMatrix& P, const Eigen::VectorXd& z, InGoal in_goal,
                         Eigen::Index start) {
  const OptimalTransition opt = optimal_transition(P, z);
  const Eigen::Index N = P.rows();
  std::vector<Eigen::Index> pos(static_cast<std::size_t>(N), -1);
  Eigen::Index m = 0;
  for (Eigen::Index n = 0; n < N; ++n)
    if (!in_goal(n)) pos[n] = m++;
  std::vector<Eigen::Triplet<double>> trip;
  for (Eigen::Index n = 0; n < N; ++n) {
    if (pos[n] < 0) continue;
    trip.emplace_back(pos[n], pos[n], 1.0);
    for (TransitionMatrix::InnerIterator it(opt.P_star, n); it; ++it)
      if (pos[it.index()] >= 0) trip.emplace_back(pos[n], pos[it.index()], -it.value());
  }
  Eigen::SparseMatrix<double> A(m, m);
  A.setFromTriplets(trip.begin(), trip.end());
  Eigen::SparseLU<Eigen::SparseMatrix<double>> lu(A);
  const Eigen::VectorXd t = lu.solve(Eigen::VectorXd::Ones(m));
  return pos[start] < 0 ? 0.0 : t[pos[start]];
}

// The stationary refinement (LocalPlanOptions::stationary_share): where the optimal chain settles
// (the goal) is re-solved first, and the refined ẑ, λ̂ replace the global plan's. On this mild
// fixture the level-l plan is already good (measured, 10 % of the states: |λ̂ − λ| 1.2e-5 →
// 2.9e-6, RMS v error 0.106 → 0.094); the fractal test below shows the effect that matters.
TEST_F(LocalPlannerTest, StationaryRefinementFixesTheGlobalPlanWhereTheChainSettles) {
  const int l = test_level();
  const PlanResult plan = global_plan(l);
  LocalPlanOptions o;
  o.threads = 1;
  o.method = LocalMethod::bellman_region;
  o.max_region_share = 0.05;
  o.stationary_share = 0.1;
  const LocalPlanner planner(*tree_, chain_->P, *task_, plan, o);
  const AugmentedSolution& ref = planner.refinement();
  ASSERT_EQ(ref.status, EigenStatus::converged) << ref.message;
  const auto share = static_cast<std::size_t>(0.1 * static_cast<double>(tree_->states()));
  ASSERT_EQ(planner.stationary_states().size(), share);
  // The states of largest stationary mass are at the goal disk (q = 0) or next to it.
  for (const Eigen::Index n : planner.stationary_states())
    EXPECT_LT((chain_->X.row(n) - Eigen::RowVector2d(0.85, 0.85)).norm(), 0.3) << n;
  EXPECT_TRUE((planner.global_z().array() == ref.z.array()).all());
  EXPECT_EQ(planner.global_lambda(), ref.lambda);
  const double lambda_error = std::abs(ref.lambda - reference_->lambda);
  const double global_lambda_error = std::abs(plan.lambda - reference_->lambda);
  RecordProperty("lambda_error", std::to_string(lambda_error));
  RecordProperty("global_lambda_error", std::to_string(global_lambda_error));
  EXPECT_LT(lambda_error, 0.5 * global_lambda_error);
  const Eigen::VectorXd v = value_from_desirability(reference_->z);
  const double rms_global = value_errors(v, plan.v).rms, rms_refined = value_errors(v, ref.v).rms;
  RecordProperty("rms_global", std::to_string(rms_global));
  RecordProperty("rms_refined", std::to_string(rms_refined));
  EXPECT_LT(rms_refined, rms_global);

  const Eigen::Index start = nearest_state(chain_->X, Eigen::RowVector2d(0.15, 0.15));
  const LocalPlanResult r = planner.plan(row_of(chain_->P, start));
  ASSERT_EQ(r.solution.status, EigenStatus::converged);
  EXPECT_TRUE(r.scores.size() == 0);  // bellman_region does not score wavelets
  LocalPlanOptions bad = o;
  bad.stationary_share = 1;
  EXPECT_THROW(bad.validate(), InputError);
}

// The stationary refinement on issue 5's small fractal (depth 1: 5 rooms, 500 states, h = 0.01,
// σ = 1, the paper's level 8 = 20 bases): the level-8 plan's λ̂ is too low (its per-step cost too
// high), which flattens v̂ everywhere; re-solving where the optimal chain settles (the goal room)
// fixes λ̂ and v̂ far from the goal too, and the robot's optimal chain (the chain's version of the
// closed loop) reaches the goal closer to the exact plan's time. Measured (share 0.1 = 50 states):
// |λ̂ − λ| 4.2e-4 → 1.2e-4, RMS v error 0.215 → 0.164, expected steps to the goal from the start
// room's centre 625 (exact), 892 (global), 720 (refined + Bellman region).
TEST(StationaryRefinement, FractalDepthOneFixesTheValueScale) {
  const std::unique_ptr<FractalTask> f = make_fractal_task(1, 1);
  const FractalWorld& fw = f->world;
  const MarkovChain& chain = f->chain;
  const Task& task = f->task;
  const EigenResult& exact = f->exact;
  ASSERT_TRUE(exact.ok()) << exact.message;
  TreeOptions to;
  to.threads = 1;
  const Eigen::MatrixXd coordinates = chain.states;
  const DiffusionWaveletTree tree = DiffusionWaveletTree::build(chain.P, to, &coordinates);
  ASSERT_GE(tree.levels(), 8);
  PlannerOptions po;
  po.level = 8;
  po.threads = 1;
  const PlanResult plan = plan_multiscale(tree, chain.P, task, po);
  LocalPlanOptions o;
  o.threads = 1;
  o.method = LocalMethod::bellman_region;
  o.k_lp = 256;
  o.max_region_share = 0.06;
  o.stationary_share = 0.1;
  const LocalPlanner planner(tree, chain.P, task, plan, o);
  const AugmentedSolution& ref = planner.refinement();
  ASSERT_EQ(ref.status, EigenStatus::converged) << ref.message;
  for (const Eigen::Index n : planner.stationary_states()) EXPECT_EQ(fw.room[n], fw.goal_room);
  const double lambda_error = std::abs(ref.lambda - exact.lambda);
  const double global_lambda_error = std::abs(plan.lambda - exact.lambda);
  const Eigen::VectorXd v = value_from_desirability(exact.z);
  const double rms_global = value_errors(v, plan.v).rms, rms_refined = value_errors(v, ref.v).rms;

  Eigen::Index start = 0;
  (chain.states.rowwise() - fw.start.transpose()).rowwise().squaredNorm().minCoeff(&start);
  const LocalPlanResult r = planner.plan(row_of(chain.P, start));
  const auto in_goal = [&](Eigen::Index n) {
    return (chain.states.row(n).transpose() - fw.goal_center).norm() <= fw.options.goal_radius;
  };
  const double t_exact = expected_steps_to(chain.P, exact.z, in_goal, start);
  const double t_global = expected_steps_to(chain.P, plan.z, in_goal, start);
  const double t_local = expected_steps_to(chain.P, r.solution.z, in_goal, start);
  RecordProperty("lambda_error",
                 std::to_string(global_lambda_error) + " -> " + std::to_string(lambda_error));
  RecordProperty("rms_v_error", std::to_string(rms_global) + " -> " + std::to_string(rms_refined));
  RecordProperty("steps_to_goal", std::to_string(t_exact) + " exact, " + std::to_string(t_global) +
                                      " global, " + std::to_string(t_local) + " local");
  EXPECT_LT(lambda_error, 0.5 * global_lambda_error);
  EXPECT_LT(rms_refined, 0.9 * rms_global);
  EXPECT_LT(std::abs(t_local - t_exact), 0.5 * std::abs(t_global - t_exact));
  // Thread count does not change anything.
  LocalPlanOptions o2 = o;
  o2.threads = 2;
  const LocalPlanner planner2(tree, chain.P, task, plan, o2);
  EXPECT_TRUE((planner2.global_z().array() == planner.global_z().array()).all());
  EXPECT_TRUE(
      (planner2.plan(row_of(chain.P, start)).solution.z.array() == r.solution.z.array()).all());
}

// Issue 5's target on the paper's task (Fig. 5: 2,500 states, global plan at level 8, robot at
// the centre of the furthest-left, uppermost room, here its nearest sample): local planning must
// cut the mean |v − v̂| (weighted-median offset removed) by ≥ 50 % both under the occupancy
// d^{π*} and on the rooms on the way to the goal, adding ≤ 10 % of |X|. Algorithm 3 as written
// does not (it raises both: header of local_planner.hpp); the stationary refinement + Bellman
// region of `dwplan fractal` does (measured: occupancy 0.169 → 0.033, rooms on the way
// 0.336 → 0.130 with the continuous start state).
TEST(StationaryRefinement, FractalDepth2MeetsTheFig5Target) {
#ifdef DWPLAN_SANITIZED_BUILD
  GTEST_SKIP() << "the depth-2 tree is too slow under ASan/UBSan; checked in Release";
#endif
  const std::unique_ptr<FractalTask> f = make_fractal_task(2);
  const FractalWorld& fw = f->world;
  const MarkovChain& chain = f->chain;
  const Task& task = f->task;
  const EigenResult& exact = f->exact;
  ASSERT_TRUE(exact.ok()) << exact.message;
  const Eigen::MatrixXd coordinates = chain.states;
  const DiffusionWaveletTree tree =
      DiffusionWaveletTree::build(chain.P, TreeOptions{}, &coordinates);
  const Eigen::VectorXd v = value_from_desirability(exact.z);
  PlannerOptions po;
  po.level = 8;
  const PlanResult plan = plan_multiscale(tree, chain.P, task, po);
  LocalPlanOptions o;
  o.method = LocalMethod::bellman_region;
  o.k_lp = 256;
  o.stationary_share = 0.04;
  o.max_region_share = 0.06;
  const LocalPlanner planner(tree, chain.P, task, plan, o);
  Eigen::Index start = 0;
  (chain.states.rowwise() - fw.start.transpose()).rowwise().squaredNorm().minCoeff(&start);
  const LocalPlanResult r = planner.plan(row_of(chain.P, start));
  const std::int64_t added =
      r.region_states + static_cast<std::int64_t>(planner.stationary_states().size());
  EXPECT_LE(added, chain.P.rows() / 10);

  const std::vector<int> path = fw.rooms_on_the_way();
  Eigen::VectorXd on_the_way = Eigen::VectorXd::Zero(chain.P.rows());
  for (Eigen::Index n = 0; n < on_the_way.size(); ++n)
    if (std::find(path.begin(), path.end(), fw.room[n]) != path.end()) on_the_way[n] = 1;
  const Eigen::VectorXd occupancy = r.occupancy.cwiseMax(0.0);
  const double d_before = weighted_value_error(v, plan.v, occupancy).mean_abs_offset;
  const double d_after = weighted_value_error(v, r.solution.v, occupancy).mean_abs_offset;
  const double way_before = weighted_value_error(v, plan.v, on_the_way).mean_abs_offset;
  const double way_after = weighted_value_error(v, r.solution.v, on_the_way).mean_abs_offset;
  RecordProperty("occupancy_error", std::to_string(d_before) + " -> " + std::to_string(d_after));
  RecordProperty("on_the_way_error",
                 std::to_string(way_before) + " -> " + std::to_string(way_after));
  std::printf("added %lld states; occupancy-weighted %.3f -> %.3f, rooms on the way %.3f -> %.3f\n",
              static_cast<long long>(added), d_before, d_after, way_before, way_after);
  EXPECT_LE(d_after, 0.5 * d_before);
  EXPECT_LE(way_after, 0.5 * way_before);
  EXPECT_EQ(r.solution.nonpositive, 0);
}

TEST(WeightedValueError, RemovesTheWeightedMedianOffset) {
  Eigen::VectorXd v(4), vh(4), w(4);
  v << 1, 2, 3, 10;
  vh << 0, 1, 2, 0;  // v − v̂ = 1, 1, 1, 10
  w << 1, 1, 1, 0.5;
  const WeightedValueError e = weighted_value_error(v, vh, w);
  EXPECT_DOUBLE_EQ(e.offset, 1.0);
  EXPECT_DOUBLE_EQ(e.mean_abs, (3 + 5.0) / 3.5);
  EXPECT_DOUBLE_EQ(e.mean_abs_offset, 4.5 / 3.5);
  EXPECT_THROW(weighted_value_error(v, vh, Eigen::VectorXd::Zero(4)), InputError);
  EXPECT_THROW(weighted_value_error(v, vh, Eigen::VectorXd::Ones(3)), InputError);
}

TEST(LocalPlanOptions, BadOptionsThrowNamingTheField) {
  const auto message = [](const LocalPlanOptions& o) {
    try {
      o.validate();
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  LocalPlanOptions o;
  EXPECT_EQ(message(o), "");
  o.k_lp = -1;
  EXPECT_NE(message(o).find("k_lp = -1"), std::string::npos);
  o = LocalPlanOptions{};
  o.top_k = -2;
  EXPECT_NE(message(o).find("top_k = -2"), std::string::npos);
  o = LocalPlanOptions{};
  o.score_threshold = 0;
  EXPECT_NE(message(o).find("score_threshold"), std::string::npos);
  o.score_threshold = 1.5;
  EXPECT_NE(message(o).find("score_threshold = 1.5"), std::string::npos);
  o = LocalPlanOptions{};
  o.tolerance = 0;
  EXPECT_NE(message(o).find("tolerance"), std::string::npos);
  o = LocalPlanOptions{};
  o.max_iterations = 0;
  EXPECT_NE(message(o).find("max_iterations = 0"), std::string::npos);
  o = LocalPlanOptions{};
  o.dense_max_size = 5000;
  EXPECT_NE(message(o).find("dense_max_size = 5000"), std::string::npos);
  o = LocalPlanOptions{};
  o.z_floor = 1;
  EXPECT_NE(message(o).find("z_floor"), std::string::npos);
  o = LocalPlanOptions{};
  o.threads = -1;
  EXPECT_NE(message(o).find("threads = -1"), std::string::npos);
  o = LocalPlanOptions{};
  o.max_wavelets = -1;
  EXPECT_NE(message(o).find("max_wavelets = -1"), std::string::npos);
}

TEST_F(LocalPlannerTest, PlannerRejectsMismatchedInputs) {
  const int l = test_level();
  const PlanResult plan = global_plan(l);
  LocalPlanOptions o;
  o.k_lp = 3;  // not a multiple of 2^l (l ≥ 2)
  EXPECT_THROW(LocalPlanner(*tree_, chain_->P, *task_, plan, o), InputError);
  o.k_lp = 0;
  const LocalPlanner planner(*tree_, chain_->P, *task_, plan, o);
  EXPECT_THROW(planner.plan(Eigen::SparseVector<double>(5)), InputError);
  const WaveletDictionary& dict = planner.dictionary();
  EXPECT_THROW(solve_augmented(*tree_, chain_->P, *task_, dict, {0, 0}, plan.at(l).w, o),
               InputError);
  EXPECT_THROW(solve_augmented(*tree_, chain_->P, *task_, dict, {dict.psi.cols()}, plan.at(l).w, o),
               InputError);
  EXPECT_THROW(solve_augmented(*tree_, chain_->P, *task_, dict, {}, Eigen::VectorXd::Ones(2), o),
               InputError);
  // A tree without wavelets cannot be scored.
  TreeOptions to;
  to.precision = 1e-7;
  to.threads = 1;
  to.compute_wavelets = false;
  const DiffusionWaveletTree bare = DiffusionWaveletTree::build(chain_->P, to, &chain_->X);
  EXPECT_THROW(wavelet_dictionary(bare, l), InputError);
  EXPECT_EQ(wavelet_dictionary(bare, 0).psi.cols(), 0);
}

}  // namespace
}  // namespace dwplan
