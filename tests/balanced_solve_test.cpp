// Balanced full-resolution solves and the log-form Bellman certificate (issue 14): a lazy random
// walk on a line whose v spans > 1,000 (exact v by a backward ratio recurrence), certificates
// against a direct evaluation, thread-count determinism, and named input errors.
#include "dwplan/planning/balanced_solve.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "corridor_chain.hpp"
#include "dwplan/error.hpp"
#include "dwplan/planning/bellman_certificate.hpp"
#include "dwplan/planning/linear_operator.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "dwplan/planning/task.hpp"
#include "planning_test_chains.hpp"

namespace dwplan {
namespace {

using testing::Corridor;
using testing::make_corridor;

BalancedOptions tight(int threads = 0) {
  BalancedOptions o;
  o.eigen.tolerance = 1e-13;
  o.threads = threads;
  return o;
}

// The certificate by its definition, term by term (v of a small range, so e^{−v} is safe).
Eigen::VectorXd direct_residual(const TransitionMatrix& P, const Task& task,
                                const Eigen::VectorXd& v) {
  const Eigen::Index n = v.size();
  Eigen::VectorXd a(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    double sum = 0;
    for (TransitionMatrix::InnerIterator it(P, i); it; ++it)
      sum += it.value() * std::exp(-v[it.col()]);
    a[i] = v[i] - task.h * task.q[i] + std::log(sum);
  }
  return a.array() - a.mean();
}

Task random_task(Eigen::Index n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 3.0);
  Task task;
  task.h = 0.5;
  task.q.resize(n);
  for (Eigen::Index i = 0; i < n; ++i) task.q[i] = u(rng);
  return task;
}

Eigen::VectorXd random_values(Eigen::Index n, std::uint64_t seed, double range) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, range);
  Eigen::VectorXd v(n);
  for (Eigen::Index i = 0; i < n; ++i) v[i] = u(rng);
  return v;
}

TEST(BalancedSolve, CorridorMatchesTheExactValuesWherePlainUnderflows) {
  const Corridor c = make_corridor(800);
  ASSERT_GT(c.v.maxCoeff(), 1000.0) << "the corridor must span v >= 1,000";
  // The plain solve: z far away is below double's resolution (or underflows).
  const Eigen::VectorXd w = c.task.weights();
  const QPOperator A(c.P, w);
  EigenOptions eo;
  eo.tolerance = 1e-13;
  const EigenResult plain = shift_invert(A, eo);
  ASSERT_EQ(plain.z.size(), 800);
  EXPECT_TRUE(needs_balancing(plain.z));
  const double plain_far = -std::log(plain.z[799]);
  EXPECT_GT(std::abs(plain_far - c.v[799]), 100.0) << "plain v far = " << plain_far;

  for (PerronSolver solver : {PerronSolver::shift_invert, PerronSolver::power,
                              PerronSolver::arnoldi_spectra, PerronSolver::arnoldi_arpack}) {
    SCOPED_TRACE(to_string(solver));
    const BalancedResult b = balanced_solve(solver, c.P, c.task, tight());
    EXPECT_TRUE(b.converged) << b.message;
    ASSERT_EQ(b.v.size(), 800);
    EXPECT_EQ(b.v.minCoeff(), 0.0);
    EXPECT_LE((b.v - c.v).cwiseAbs().maxCoeff(), 1e-8);
    EXPECT_NEAR(b.lambda, c.lambda, 1e-13);
    EXPECT_LE(b.certificate.max_abs, 1e-10);
    EXPECT_NEAR(b.certificate.c, std::log(c.lambda), 1e-12);
    EXPECT_GE(b.rounds.size(), 2u) << "round 0 leaves the far corridor unresolved";
    EXPECT_LE(b.rounds.size(), 4u);
    EXPECT_GT(b.rounds.front().unresolved, 0);
    EXPECT_EQ(b.rounds.back().unresolved, 0);
    // The last round's B has P's scale: nothing near underflow.
    const TransitionMatrix B = balanced_matrix(c.P, c.task, b.v);
    EXPECT_GT(B.coeffs().minCoeff(), 1e-3);
    EXPECT_FALSE(needs_balancing(Eigen::VectorXd::Ones(3)));
  }
}

TEST(BalancedSolve, DenseSolverOnAShorterCorridor) {
  const Corridor c = make_corridor(300);  // v up to ~470: e^{−v} is below 1e-200
  const BalancedResult b = balanced_solve(PerronSolver::dense, c.P, c.task, tight());
  EXPECT_TRUE(b.converged) << b.message;
  ASSERT_EQ(b.v.size(), 300);
  EXPECT_LE((b.v - c.v).cwiseAbs().maxCoeff(), 1e-8);
}

TEST(BalancedSolve, AGoodInitialValueNeedsOneRound) {
  const Corridor c = make_corridor(800);
  BalancedOptions o = tight();
  o.initial_value = c.v.array() + 0.01 * Eigen::ArrayXd::LinSpaced(800, 0, 1).sin();
  const BalancedResult b = balanced_solve(PerronSolver::shift_invert, c.P, c.task, o);
  EXPECT_TRUE(b.converged) << b.message;
  EXPECT_EQ(b.rounds.size(), 1u);
  EXPECT_LE((b.v - c.v).cwiseAbs().maxCoeff(), 1e-8);
}

TEST(BalancedSolve, SameBitsForOneAndTwoThreads) {
  const Corridor c = make_corridor(6000);  // several row chunks of 2048
  const BalancedResult one = balanced_solve(PerronSolver::shift_invert, c.P, c.task, tight(1));
  const BalancedResult two = balanced_solve(PerronSolver::shift_invert, c.P, c.task, tight(2));
  EXPECT_TRUE(one.converged) << one.message;
  ASSERT_EQ(one.v.size(), two.v.size());
  EXPECT_TRUE((one.v.array() == two.v.array()).all());
  EXPECT_EQ(one.lambda, two.lambda);
  EXPECT_EQ(one.certificate.max_abs, two.certificate.max_abs);
  EXPECT_EQ(one.rounds.size(), two.rounds.size());
  EXPECT_LE((one.v - c.v).cwiseAbs().maxCoeff(), 1e-8 * c.v.maxCoeff());
}

// The corridor of corridor_chain.hpp with cost q_near on states 1 … near − 1 and q_far beyond
// (goal 0, q = 0, h = 1), exact values by the same backward ratio recurrence with Q_k per state:
// r_k = 1 / (3λ/Q_k − 1 − r_{k+1}), goal row λ = (2 + r_1) / 3.
Corridor make_two_cost_corridor(int n, int near, double q_near, double q_far) {
  Corridor c = make_corridor(n);
  for (int k = 1; k < n; ++k) c.task.q[k] = k < near ? q_near : q_far;
  auto ratios = [&](double lambda) {
    std::vector<double> r(n + 1, 1.0);
    for (int k = n - 1; k >= 1; --k)
      r[k] = 1.0 / (3 * lambda / std::exp(-c.task.q[k]) - 1 - r[k + 1]);
    return r;
  };
  double lo = 2.0 / 3.0, hi = 1.0;
  for (int it = 0; it < 200; ++it) {
    const double mid = 0.5 * (lo + hi);
    if (mid == lo || mid == hi) break;
    ((2 + ratios(mid)[1]) / 3 - mid > 0 ? lo : hi) = mid;
  }
  c.lambda = 0.5 * (lo + hi);
  const std::vector<double> r = ratios(c.lambda);
  for (int k = 1; k < n; ++k) c.v[k] = c.v[k - 1] - std::log(r[k]);
  return c;
}

void expect_unresolved_never_rises(const BalancedResult& b) {
  for (std::size_t k = 1; k < b.rounds.size(); ++k)
    EXPECT_LE(b.rounds[k].unresolved, b.rounds[k - 1].unresolved) << "round " << k;
}

// The depth-6 failure in small: a guess right almost everywhere that overshoots by a bit more
// than −log resolve_threshold = 20.7 at the far end (23 here) puts max s there and every other
// state at s ≈ e^{−23} ≈ 1e-10. Those are measured (≥ 1e-11), so round 0 is exact; the rule
// that only counted s ≥ 1e-9 took 3 rounds here (round 0 guessed 602 states from the far end).
TEST(BalancedSolve, AGuessThatOvershootsLosesNoValues) {
  const Corridor c = make_corridor(800);
  BalancedOptions o = tight();
  o.initial_value = c.v;
  for (int k = 600; k < 800; ++k) o.initial_value[k] += 23.0 * std::min(1.0, (k - 600) / 20.0);
  const BalancedResult b = balanced_solve(PerronSolver::shift_invert, c.P, c.task, o);
  EXPECT_TRUE(b.converged) << b.message;
  ASSERT_EQ(b.v.size(), 800);
  EXPECT_LE((b.v - c.v).cwiseAbs().maxCoeff(), 1e-8);
  ASSERT_FALSE(b.rounds.empty());
  EXPECT_GT(b.rounds[0].unresolved, 500) << "the overshoot must hide the near corridor";
  EXPECT_EQ(b.rounds[0].measured, b.rounds[0].unresolved);
  EXPECT_LE(b.rounds.size(), 2u);
  expect_unresolved_never_rises(b);
}

// A corridor whose rate per step drops from 2.1 (q = 1.5) to 1.1 (q = 0.8) after 60 states:
// round 0 resolves the steep part only, and its rate extrapolated over the shallow part
// overshoots by ~330, far beyond what any round measures. The old rule then alternated between
// the two ends (unresolved 390, 377, 393, 377, 393, ..., not converged after 9 rounds); keeping
// the known values' shape makes the rounds settle monotonically.
TEST(BalancedSolve, ARateThatDropsFarAwaySettlesWithoutOscillating) {
  const Corridor c = make_two_cost_corridor(400, 60, 1.5, 0.8);
  ASSERT_GT(c.v.maxCoeff(), 500.0);
  Eigen::VectorXd first;
  for (int threads : {1, 2}) {
    SCOPED_TRACE(threads);
    const BalancedResult b =
        balanced_solve(PerronSolver::shift_invert, c.P, c.task, tight(threads));
    if (threads == 1) first = b.v;
    EXPECT_TRUE(first.size() == b.v.size() && (first.array() == b.v.array()).all());
    EXPECT_TRUE(b.converged) << b.message;
    ASSERT_EQ(b.v.size(), 400);
    EXPECT_LE((b.v - c.v).cwiseAbs().maxCoeff(), 1e-8);
    EXPECT_NEAR(b.lambda, c.lambda, 1e-13);
    ASSERT_GE(b.rounds.size(), 2u);
    EXPECT_TRUE(b.rounds[1].overshoot) << "round 1 must miss the states known from round 0";
    EXPECT_GT(b.rounds[1].kept, 0);
    EXPECT_LE(b.rounds.size(), 6u);
    expect_unresolved_never_rises(b);
    EXPECT_EQ(b.rounds.back().unresolved, 0);
  }
}

TEST(BalancedSolve, BalancedMatrixIsTheScaledQP) {
  const TransitionMatrix P = testing::random_chain(30, 3, 7);
  const Task task = random_task(30, 8);
  const Eigen::VectorXd v0 = random_values(30, 9, 4.0);
  const Eigen::VectorXd d = (-v0.array()).exp().matrix();
  const Eigen::VectorXd row_scale = d.cwiseInverse().cwiseProduct(task.weights());
  const Eigen::MatrixXd expected = row_scale.asDiagonal() * Eigen::MatrixXd(P) * d.asDiagonal();
  const Eigen::MatrixXd B = Eigen::MatrixXd(balanced_matrix(P, task, v0));
  EXPECT_LE((B - expected).cwiseAbs().maxCoeff(), 1e-14 * expected.cwiseAbs().maxCoeff());
}

TEST(BellmanCertificate, RandomValuesMatchTheDirectEvaluation) {
  const TransitionMatrix P = testing::random_chain(200, 4, 11);
  const Task task = random_task(200, 12);
  const Eigen::VectorXd v = random_values(200, 13, 5.0);
  const BellmanCertificate cert = bellman_certificate(P, task, v);
  const Eigen::VectorXd r = direct_residual(P, task, v);
  ASSERT_EQ(cert.residual.size(), 200);
  EXPECT_LE((cert.residual - r).cwiseAbs().maxCoeff(), 1e-12);
  Eigen::Index worst = 0;
  EXPECT_NEAR(cert.max_abs, r.cwiseAbs().maxCoeff(&worst), 1e-12);
  EXPECT_EQ(cert.worst_state, worst);
  EXPECT_NEAR(cert.rms, std::sqrt(r.squaredNorm() / 200), 1e-12);
  EXPECT_GT(cert.max_abs, 0.1) << "random values are far from a solution";
  // Invariant under v → v + const, even a constant where e^{−v} underflows.
  const Eigen::VectorXd shifted = v.array() + 2000.0;
  const BellmanCertificate far = bellman_certificate(P, task, shifted);
  EXPECT_LE((far.residual - cert.residual).cwiseAbs().maxCoeff(), 1e-10);
}

TEST(BellmanCertificate, ExactSolutionsCertify) {
  const Corridor c = make_corridor(800);
  const BellmanCertificate cert = bellman_certificate(c.P, c.task, c.v);
  EXPECT_LE(cert.max_abs, 1e-11);
  EXPECT_NEAR(cert.c, std::log(c.lambda), 1e-12);
  // A plain solve on a chain whose z is resolved everywhere.
  const TransitionMatrix P = testing::random_chain(100, 3, 21);
  const Task task = random_task(100, 22);
  const Eigen::VectorXd w = task.weights();
  EigenOptions eo;
  eo.tolerance = 1e-13;
  const EigenResult plain = shift_invert(QPOperator(P, w), eo);
  ASSERT_TRUE(plain.ok());
  EXPECT_FALSE(needs_balancing(plain.z));
  const BellmanCertificate p = bellman_certificate(P, task, value_from_desirability(plain.z));
  EXPECT_LE(p.max_abs, 1e-11);
  EXPECT_NEAR(p.c, std::log(plain.lambda), 1e-12);
}

TEST(BellmanCertificate, SameBitsForOneAndTwoThreads) {
  const TransitionMatrix P = testing::random_chain(7000, 3, 31);
  const Task task = random_task(7000, 32);
  const Eigen::VectorXd v = random_values(7000, 33, 50.0);
  const BellmanCertificate one = bellman_certificate(P, task, v, 1);
  const BellmanCertificate two = bellman_certificate(P, task, v, 2);
  EXPECT_TRUE((one.residual.array() == two.residual.array()).all());
  EXPECT_EQ(one.c, two.c);
  EXPECT_EQ(one.rms, two.rms);
  EXPECT_EQ(one.worst_state, two.worst_state);
}

void expect_input_error(const std::function<void()>& call, const std::string& fragment) {
  try {
    call();
    ADD_FAILURE() << "expected InputError mentioning '" << fragment << "'";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}

TEST(BalancedSolve, BadInputIsNamed) {
  const Corridor c = make_corridor(20);
  Eigen::VectorXd v = c.v;
  expect_input_error([&] { bellman_certificate(c.P, c.task, v.head(19)); }, "v has 19 entries");
  v[3] = std::nan("");
  expect_input_error([&] { bellman_certificate(c.P, c.task, v); }, "v[3]");
  v[3] = INFINITY;
  expect_input_error([&] { bellman_certificate(c.P, c.task, v); }, "v[3]");
  Task bad = c.task;
  bad.q.resize(5);
  expect_input_error([&] { bellman_certificate(c.P, bad, c.v); }, "q");
  expect_input_error([&] { balanced_solve(PerronSolver::lanczos, c.P, c.task); }, "lanczos");
  BalancedOptions o;
  o.max_rounds = -1;
  expect_input_error([&] { balanced_solve(PerronSolver::shift_invert, c.P, c.task, o); },
                     "max_rounds");
  o = BalancedOptions{};
  o.resolve_threshold = 1.0;
  expect_input_error([&] { balanced_solve(PerronSolver::shift_invert, c.P, c.task, o); },
                     "resolve_threshold");
  o = BalancedOptions{};
  o.guess_factor = 0;
  expect_input_error([&] { balanced_solve(PerronSolver::shift_invert, c.P, c.task, o); },
                     "guess_factor");
  o = BalancedOptions{};
  o.initial_value = Eigen::VectorXd::Zero(3);
  expect_input_error([&] { balanced_solve(PerronSolver::shift_invert, c.P, c.task, o); },
                     "initial_value has 3 entries");
  o.initial_value = Eigen::VectorXd::Zero(20);
  o.initial_value[7] = std::nan("");
  expect_input_error([&] { balanced_solve(PerronSolver::shift_invert, c.P, c.task, o); },
                     "initial_value[7]");
  Eigen::VectorXd steep = Eigen::VectorXd::Zero(20);
  steep[1] = 800;  // e^{800} between neighbours overflows
  expect_input_error([&] { balanced_matrix(c.P, c.task, steep); }, "too steep");
}

}  // namespace
}  // namespace dwplan
