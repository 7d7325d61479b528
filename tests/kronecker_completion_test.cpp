// The matrix-free Bellman completion on a Kronecker chain (kronecker_completion.hpp) against the
// UMFPACK completion (desirability_policy.hpp) on the explicit product.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "dwplan/error.hpp"
#include "dwplan/planning/desirability_policy.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "dwplan/quadrotor/kronecker.hpp"
#include "dwplan/quadrotor/kronecker_completion.hpp"
#include "dwplan/quadrotor/reduced_quadrotor.hpp"

namespace dwplan {
namespace {

// Agreement of the iterative and the direct completion with solver tolerance 1e-11 (the matrices
// here are M-matrices, λ̂ ≥ λ): |Δz| ≤ 1e-11 · max z everywhere, |Δv| = |Δz|/z ≤ 1e-8 wherever
// z ≥ 1e-4.
constexpr double kSolverTolerance = 1e-11;
constexpr double kAbsoluteAgreement = 1e-11;
constexpr double kRelativeAgreement = 1e-8;
constexpr double kRelevant = 1e-4;

struct SmallProblem {
  std::vector<KroneckerFactor> factors;
  TransitionMatrix P;  // explicit product
  Eigen::VectorXd weights;
  double lambda = 0;
  Eigen::VectorXd z;  // exact Perron vector, max 1
  StateSet states;
};

// Small reduced-model axes (8 × 5 grids, 1,600 product states) with a non-separable cost (a goal
// disk and a central obstacle), and the exact full-resolution solution.
const SmallProblem& small_problem() {
  static const SmallProblem p = [] {
    ReducedAxisOptions o;
    o.positions = 8;
    o.velocities = 5;
    o.tree.threads = 2;
    o.chain.threads = 2;
    const ReducedAxis ax = build_reduced_axis(QuadrotorAxis::x, o);
    const ReducedAxis ay = build_reduced_axis(QuadrotorAxis::y, o);
    SmallProblem s;
    s.factors = {KroneckerFactor(ax.chain.P), KroneckerFactor(ay.chain.P)};
    s.P = kronecker_matrix(s.factors);
    s.states = kronecker_states({ax.chain.states, ay.chain.states});
    Eigen::VectorXd q(s.states.rows());
    for (Eigen::Index n = 0; n < q.size(); ++n) {
      const double gx = s.states(n, 0) - 1.4, gy = s.states(n, 2) - 1.4;
      const double ox = s.states(n, 0), oy = s.states(n, 2);
      q[n] = (gx * gx + gy * gy < 0.5 ? 0.0 : 0.5) + std::sqrt(gx * gx + gy * gy) +
             (ox * ox + oy * oy < 0.5 ? 30.0 : 0.0) +
             0.5 * (s.states(n, 1) * s.states(n, 1) + s.states(n, 3) * s.states(n, 3));
    }
    s.weights = (-o.chain.h * q).array().exp();
    const KroneckerOperator op(s.factors, s.weights, 2);
    EigenOptions eo;
    eo.tolerance = 1e-12;
    const EigenResult r = arnoldi_spectra(op, eo);
    if (!r.ok()) throw std::runtime_error("reference solve failed: " + r.message);
    s.lambda = r.lambda;
    s.z = r.z / r.z.maxCoeff();
    return s;
  }();
  return p;
}

// A "projection": the exact z plus noise of relative size 1e-3 of max z, which turns the small
// entries (far from the goal, behind the obstacle) nonpositive.
Eigen::VectorXd noisy(const Eigen::VectorXd& z, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1e-3, 1e-3);
  Eigen::VectorXd out = z;
  for (Eigen::Index n = 0; n < out.size(); ++n) out[n] += u(rng);
  return out;
}

double relative_max_error(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  return ((a - b).array().abs() / b.array().abs()).maxCoeff();
}

void expect_agreement(const KroneckerCompletion& k, const FlooredDesirability& d) {
  EXPECT_EQ(k.status, EigenStatus::converged) << k.message;
  EXPECT_TRUE(k.message.empty());
  EXPECT_LE(k.residual, kSolverTolerance) << k.method << ", " << k.iterations << " iterations";
  EXPECT_EQ(k.desirability.nonpositive, d.nonpositive);
  EXPECT_EQ(k.desirability.floored, d.floored);
  EXPECT_EQ(k.desirability.completed, d.completed);
  // Norm-wise (max z = 1) and entry-wise where z is not tiny (a norm-wise residual does not
  // bound the relative error of entries ~1e-10).
  EXPECT_LE((k.desirability.z - d.z).cwiseAbs().maxCoeff(), kAbsoluteAgreement);
  double worst_v = 0;
  for (Eigen::Index n = 0; n < d.z.size(); ++n)
    if (d.z[n] >= kRelevant) worst_v = std::max(worst_v, std::abs(k.desirability.v[n] - d.v[n]));
  EXPECT_LE(worst_v, kRelativeAgreement);
}

KroneckerCompletionOptions tight(int threads) {
  KroneckerCompletionOptions o;
  o.tolerance = kSolverTolerance;
  o.threads = threads;
  return o;
}

TEST(KroneckerCompletion, MatchesUmfpackCompletionOnTheExplicitProduct) {
  const SmallProblem& p = small_problem();
  const Eigen::VectorXd raw = noisy(p.z, 1);
  const KroneckerCompletion k =
      complete_desirability_kronecker(p.factors, p.weights, p.lambda, raw, {}, tight(2));
  const FlooredDesirability d = complete_desirability(p.P, p.weights, p.lambda, raw, 1e-12);
  ASSERT_GT(d.nonpositive, 100);  // the test really completes something
  EXPECT_EQ(k.solved, d.completed + d.floored);
  EXPECT_EQ(k.method, "bicgstab/jacobi");
  expect_agreement(k, d);
  // The completion restores the exact solution where ẑ was nonpositive far better than the
  // noise (the boundary values carry 1e-3 noise, amplified at most by cond(A)).
  EXPECT_LE((k.desirability.z - p.z).cwiseAbs().maxCoeff(), 1e-2);
}

TEST(KroneckerCompletion, MatchesUmfpackCompletionWithARegionAndALargerLambda) {
  const SmallProblem& p = small_problem();
  const Eigen::VectorXd raw = noisy(p.z, 2);
  // The region: every state within 1 m of the obstacle's centre plus the goal corner.
  std::vector<char> region(static_cast<std::size_t>(raw.size()), 0);
  for (Eigen::Index n = 0; n < raw.size(); ++n) {
    const double x = p.states(n, 0), y = p.states(n, 2);
    region[static_cast<std::size_t>(n)] = (x * x + y * y < 1.0) || (x > 1 && y > 1);
  }
  for (double scale : {1.0, 1.05}) {
    const KroneckerCompletion k = complete_desirability_kronecker(
        p.factors, p.weights, scale * p.lambda, raw, region, tight(2));
    const FlooredDesirability d =
        complete_desirability_on(p.P, p.weights, scale * p.lambda, raw, region, 1e-12);
    SCOPED_TRACE("lambda scale " + std::to_string(scale));
    expect_agreement(k, d);
  }
}

TEST(KroneckerCompletion, ResolveBelowIsTheRegionOfSmallEntries) {
  const SmallProblem& p = small_problem();
  const Eigen::VectorXd raw = -2.0 * noisy(p.z, 8);  // the sign fix and scaling come first
  KroneckerCompletionOptions o = tight(2);
  o.resolve_below = 0.05;
  const KroneckerCompletion k =
      complete_desirability_kronecker(p.factors, p.weights, p.lambda, raw, {}, o);
  const Eigen::VectorXd normalized = raw / raw.minCoeff();  // max 1 after the sign fix
  std::vector<char> region(static_cast<std::size_t>(raw.size()), 0);
  Eigen::Index small = 0;
  for (Eigen::Index n = 0; n < raw.size(); ++n)
    if (normalized[n] < o.resolve_below) region[static_cast<std::size_t>(n)] = 1, ++small;
  EXPECT_EQ(k.solved, small);
  const FlooredDesirability d =
      complete_desirability_on(p.P, p.weights, p.lambda, raw, region, 1e-12);
  expect_agreement(k, d);
  // Re-solving the small entries (boundary values from the large ones, whose relative noise is
  // small) brings v closer to the exact −log z than completing only the nonpositive ones.
  const KroneckerCompletion base =
      complete_desirability_kronecker(p.factors, p.weights, p.lambda, raw, {}, tight(2));
  auto v_error = [&](const Eigen::VectorXd& v) {
    double worst = 0;
    for (Eigen::Index n = 0; n < v.size(); ++n)
      if (p.z[n] >= kRelevant) worst = std::max(worst, std::abs(v[n] + std::log(p.z[n])));
    return worst;
  };
  EXPECT_LT(v_error(k.desirability.v), 0.5 * v_error(base.desirability.v));
}

// The region F = {z < 0.1 max z} of the exact solution, the raw vector exact on K = X \ F and
// wrong on F (a constant 0.05: what a coarse projection leaves there does not matter).
struct CoreBoundary {
  std::vector<char> region;
  Eigen::VectorXd raw;
  Eigen::Index solved = 0;
};
CoreBoundary exact_core_boundary(const SmallProblem& p) {
  CoreBoundary c;
  c.region.assign(static_cast<std::size_t>(p.z.size()), 0);
  c.raw = p.z;
  for (Eigen::Index n = 0; n < p.z.size(); ++n)
    if (p.z[n] < 0.1) {
      c.region[static_cast<std::size_t>(n)] = 1;
      c.raw[n] = 0.05;
      ++c.solved;
    }
  return c;
}

// The completion is the full-resolution Bellman equation on F with the rest as boundary values:
// with the exact λ and exact boundary values it reproduces the full-resolution z and v on F,
// whatever ẑ was there (issue 15: the quadrotor's completion is only as good as its λ and K).
TEST(KroneckerCompletion, ExactLambdaAndBoundaryReproduceTheFullResolutionSolution) {
  const SmallProblem& p = small_problem();
  const CoreBoundary c = exact_core_boundary(p);
  ASSERT_GT(c.solved, p.z.size() / 2);  // most of the states are re-solved
  const KroneckerCompletion k =
      complete_desirability_kronecker(p.factors, p.weights, p.lambda, c.raw, c.region, tight(2));
  EXPECT_EQ(k.status, EigenStatus::converged) << k.message;
  EXPECT_EQ(k.solved, c.solved);
  EXPECT_LE((k.desirability.z - p.z).cwiseAbs().maxCoeff(), 1e-9);
  double worst_v = 0;
  for (Eigen::Index n = 0; n < p.z.size(); ++n)
    if (p.z[n] >= kRelevant)
      worst_v = std::max(worst_v, std::abs(k.desirability.v[n] + std::log(p.z[n])));
  EXPECT_LE(worst_v, 1e-6);
}

// Why the completion's λ matters: with λ̂ = λ (1 + δ) > λ, z_F = Σ_k λ̂^{−k−1} (Q_F P_FF)^k b is
// the exact series with every term scaled by (λ / λ̂)^{k+1} ≤ λ / λ̂, so v̂ − v ≥ log(λ̂ / λ) at
// every re-solved state (one step at least), and far more where the way to K is long.
TEST(KroneckerCompletion, ALambdaErrorAddsItsLogarithmPerStep) {
  const SmallProblem& p = small_problem();
  const CoreBoundary c = exact_core_boundary(p);
  const double delta = 0.02;
  const KroneckerCompletion k = complete_desirability_kronecker(
      p.factors, p.weights, p.lambda * (1 + delta), c.raw, c.region, tight(2));
  ASSERT_EQ(k.status, EigenStatus::converged) << k.message;
  const double one_step = std::log1p(delta);
  double least = INFINITY, most = 0;
  for (Eigen::Index n = 0; n < p.z.size(); ++n) {
    if (!c.region[static_cast<std::size_t>(n)] || p.z[n] < kRelevant) continue;
    const double excess = k.desirability.v[n] + std::log(p.z[n]);
    least = std::min(least, excess);
    most = std::max(most, excess);
  }
  EXPECT_GE(least, one_step * (1 - 1e-6));
  EXPECT_GT(most, 3 * one_step);  // states several steps from K pay it several times
}

TEST(KroneckerCompletion, ThreeFactorChainMatchesTheExplicitProduct) {
  // Random stochastic factors 5 × 4 × 3 (60 states), a random cost, z from the exact solution.
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<KroneckerFactor> factors;
  for (int n : {5, 4, 3}) {
    Eigen::MatrixXd A(n, n);
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < n; ++j) A(i, j) = u(rng) < 0.6 ? u(rng) : 0.0;
      A(i, i) += 0.1;
      A.row(i) /= A.row(i).sum();
    }
    factors.emplace_back(Eigen::SparseMatrix<double>(A.sparseView()));
  }
  const TransitionMatrix P = kronecker_matrix(factors);
  Eigen::VectorXd w(60);
  for (Eigen::Index n = 0; n < 60; ++n) w[n] = std::exp(-3 * u(rng));
  const KroneckerOperator op(factors, w, 1);
  const EigenResult r = arnoldi_spectra(op, EigenOptions());
  ASSERT_TRUE(r.ok()) << r.message;
  Eigen::VectorXd raw = r.z / r.z.maxCoeff();
  for (Eigen::Index n = 0; n < 60; n += 4) raw[n] = -0.1;  // a quarter nonpositive
  const KroneckerCompletion k =
      complete_desirability_kronecker(factors, w, r.lambda, raw, {}, tight(1));
  const FlooredDesirability d = complete_desirability(P, w, r.lambda, raw, 1e-12);
  expect_agreement(k, d);
  // λ̂ = λ and exact boundary values: the completion is the exact solution.
  EXPECT_LE(relative_max_error(k.desirability.z, r.z / r.z.maxCoeff()), 1e-9);
}

TEST(KroneckerCompletion, BitIdenticalForOneAndTwoThreads) {
  const SmallProblem& p = small_problem();
  const Eigen::VectorXd raw = noisy(p.z, 3);
  std::vector<char> region(static_cast<std::size_t>(raw.size()), 0);
  for (Eigen::Index n = 0; n < raw.size(); n += 3) region[static_cast<std::size_t>(n)] = 1;
  for (const std::vector<char>& reg : {std::vector<char>(), region}) {
    const KroneckerCompletion a =
        complete_desirability_kronecker(p.factors, p.weights, p.lambda, raw, reg, tight(1));
    const KroneckerCompletion b =
        complete_desirability_kronecker(p.factors, p.weights, p.lambda, raw, reg, tight(2));
    ASSERT_EQ(a.desirability.z.size(), b.desirability.z.size());
    EXPECT_EQ(std::memcmp(a.desirability.z.data(), b.desirability.z.data(),
                          sizeof(double) * static_cast<std::size_t>(a.desirability.z.size())),
              0);
    EXPECT_EQ(a.iterations, b.iterations);
    EXPECT_EQ(a.residual, b.residual);
  }
}

TEST(KroneckerCompletion, NothingToSolveKeepsTheFlooredProjection) {
  const SmallProblem& p = small_problem();
  // All entries fine, no region: the normalized input, as floor_desirability.
  const Eigen::VectorXd raw = 3.0 * p.z.cwiseMax(1e-6);
  const KroneckerCompletion k =
      complete_desirability_kronecker(p.factors, p.weights, p.lambda, raw, {}, tight(2));
  EXPECT_EQ(k.solved, 0);
  EXPECT_EQ(k.method, "none");
  EXPECT_EQ(k.status, EigenStatus::converged);
  const FlooredDesirability f = floor_desirability(raw, 1e-12);
  EXPECT_EQ(k.desirability.z, f.z);
  // The region covers everything: nothing is left as boundary values, the projection is kept.
  const Eigen::VectorXd bad = noisy(p.z, 4);
  const std::vector<char> all(static_cast<std::size_t>(bad.size()), 1);
  const KroneckerCompletion kall =
      complete_desirability_kronecker(p.factors, p.weights, p.lambda, bad, all, tight(2));
  const FlooredDesirability fall = floor_desirability(bad, 1e-12);
  EXPECT_EQ(kall.desirability.z, fall.z);
  EXPECT_EQ(kall.desirability.floored, fall.floored);
  EXPECT_EQ(kall.desirability.completed, 0);
}

TEST(KroneckerCompletion, AnExhaustedBudgetIsReportedNotHidden) {
  const SmallProblem& p = small_problem();
  const Eigen::VectorXd raw = noisy(p.z, 5);
  KroneckerCompletionOptions o = tight(2);
  o.max_iterations = 1;
  const KroneckerCompletion k =
      complete_desirability_kronecker(p.factors, p.weights, p.lambda, raw, {}, o);
  EXPECT_EQ(k.status, EigenStatus::not_converged);
  EXPECT_GT(k.residual, o.tolerance);
  EXPECT_NE(k.message.find("residual"), std::string::npos) << k.message;
  EXPECT_TRUE(k.desirability.v.allFinite());
  EXPECT_GE(k.desirability.z.minCoeff(), o.z_floor);
}

TEST(KroneckerCompletion, ALambdaBelowThePerronRootIsFlooredOrReportedNeverNaN) {
  // F = everything but a few goal states and λ̂ = λ/2 < ρ(Q_F P_FF): A is not an M-matrix.
  const SmallProblem& p = small_problem();
  const Eigen::VectorXd raw = noisy(p.z, 9);
  std::vector<char> region(static_cast<std::size_t>(raw.size()), 1);
  for (Eigen::Index n = 0; n < raw.size(); ++n)
    if (raw[n] > 0.9) region[static_cast<std::size_t>(n)] = 0;
  for (int budget : {5, 2000}) {
    KroneckerCompletionOptions o = tight(2);
    o.max_iterations = budget;
    const KroneckerCompletion k =
        complete_desirability_kronecker(p.factors, p.weights, 0.5 * p.lambda, raw, region, o);
    SCOPED_TRACE("budget " + std::to_string(budget));
    EXPECT_TRUE(k.desirability.v.allFinite());
    EXPECT_GE(k.desirability.z.minCoeff(), o.z_floor);
    EXPECT_LE(k.desirability.z.maxCoeff(), 1.0);
    if (k.status == EigenStatus::converged)
      EXPECT_LE(k.residual, o.tolerance);
    else
      EXPECT_FALSE(k.message.empty());
  }
}

TEST(KroneckerCompletion, BadInputsThrowNamingTheProblem) {
  const SmallProblem& p = small_problem();
  const Eigen::VectorXd raw = noisy(p.z, 6);
  auto expect_message = [](auto&& f, const std::string& needle) {
    try {
      f();
      ADD_FAILURE() << "no InputError (expected '" << needle << "')";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  const KroneckerCompletionOptions o;
  expect_message([&] { complete_desirability_kronecker(p.factors, p.weights, 0.0, raw, {}, o); },
                 "lambda_hat");
  expect_message(
      [&] { complete_desirability_kronecker(p.factors, p.weights, p.lambda, raw.head(10), {}, o); },
      "z has 10");
  expect_message(
      [&] {
        complete_desirability_kronecker(p.factors, p.weights, p.lambda, raw,
                                        std::vector<char>(5, 1), o);
      },
      "region has 5");
  KroneckerCompletionOptions bad = o;
  bad.tolerance = 0;
  expect_message(
      [&] { complete_desirability_kronecker(p.factors, p.weights, p.lambda, raw, {}, bad); },
      "KroneckerCompletionOptions.tolerance");
  bad = o;
  bad.resolve_below = 1;
  expect_message(
      [&] { complete_desirability_kronecker(p.factors, p.weights, p.lambda, raw, {}, bad); },
      "KroneckerCompletionOptions.resolve_below");
  bad = o;
  bad.max_iterations = 0;
  expect_message(
      [&] { complete_desirability_kronecker(p.factors, p.weights, p.lambda, raw, {}, bad); },
      "KroneckerCompletionOptions.max_iterations");
  expect_message(
      [&] {
        complete_desirability_kronecker(p.factors, p.weights, p.lambda,
                                        Eigen::VectorXd::Zero(raw.size()), {}, o);
      },
      "no positive entry");
}

}  // namespace
}  // namespace dwplan
