// The Galerkin pencil planner on the localized tree (issue 15;
// dwplan/planning/galerkin_planner.hpp): M_l from the operators against explicit dense products,
// the recursion, every level's pencil against a dense generalized eigensolve, level 0 against the
// full-resolution solve, thread independence, bad input, and (Release only) accuracy on the paper's
// depth-2 fractal task against the orthonormal tree's figures in datasets/regression/.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <Eigen/SparseCore>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "corridor_chain.hpp"
#include "dwplan/error.hpp"
#include "dwplan/planning/bellman_certificate.hpp"
#include "dwplan/planning/galerkin_planner.hpp"
#include "dwplan/planning/planning_metrics.hpp"
#include "dwplan/tree/localized_tree.hpp"
#include "fractal_task_fixture.hpp"

namespace dwplan {
namespace {

double relative_max_difference(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  const double scale = std::max(a.cwiseAbs().maxCoeff(), b.cwiseAbs().maxCoeff());
  return scale > 0 ? (a - b).cwiseAbs().maxCoeff() / scale : 0.0;
}

// The depth-1 fractal task (5 rooms, 500 states) and its localized tree, small enough for dense
// references; leaf blocks small so the tree has several levels.
struct Small {
  std::unique_ptr<FractalTask> f = make_fractal_task(1, 1);
  LocalizedTree tree = [this] {
    LocalizedTreeOptions o;
    o.threads = 1;
    o.leaf_size = 32;
    o.merge_candidates = 128;
    const Eigen::MatrixXd coords = f->chain.states;
    return LocalizedTree::build(f->chain.P, o, &coords);
  }();
};

const Small& small() {
  static const Small s;
  return s;
}

/// The explicit Φᵀ diag(w) P Φ, dense.
Eigen::MatrixXd explicit_galerkin(const SparseMatrixD& phi, const TransitionMatrix& P,
                                  const Eigen::VectorXd& w) {
  const Eigen::MatrixXd Phi(phi);
  return Phi.transpose() * (w.asDiagonal() * (Eigen::MatrixXd(P) * Phi));
}

/// The first level with at most `dim` bases.
int level_with_at_most(const LocalizedTree& t, std::int64_t dim) {
  for (int j = 0; j <= t.levels(); ++j)
    if (t.dim(j) <= dim) return j;
  return t.levels();
}

TEST(GalerkinPlanner, OperatorsGiveTheExplicitGalerkinMatrix) {
  const Small& s = small();
  const Eigen::VectorXd constant = Eigen::VectorXd::Constant(s.tree.states(), 0.97);
  for (int l : {0, 1, level_with_at_most(s.tree, 200), s.tree.levels()}) {
    const GalerkinOperators ops = GalerkinOperators::build(s.tree, s.f->chain.P, l, 1);
    EXPECT_EQ(ops.dim(), s.tree.dim(l));
    std::int64_t rows = -1;
    const Eigen::MatrixXd task_m(ops.galerkin_matrix(s.f->weights, 1, &rows));
    const Eigen::MatrixXd expected =
        explicit_galerkin(s.tree.scaling_functions(l), s.f->chain.P, s.f->weights);
    EXPECT_LE(relative_max_difference(task_m, expected), 1e-13) << "level " << l;
    // The goal disk is the only region: q = 0 inside, 1 outside.
    std::int64_t disk = 0;
    for (Eigen::Index n = 0; n < s.f->task.q.size(); ++n) disk += s.f->task.q[n] == 0 ? 1 : 0;
    EXPECT_EQ(rows, disk) << "level " << l;
    EXPECT_GT(rows, 0);
    const Eigen::MatrixXd const_m(ops.galerkin_matrix(constant, 1, &rows));
    EXPECT_EQ(rows, 0);
    EXPECT_LE(relative_max_difference(
                  const_m, explicit_galerkin(s.tree.scaling_functions(l), s.f->chain.P, constant)),
              1e-13)
        << "level " << l;
    if (l == 0) {
      const Eigen::MatrixXd qp = s.f->weights.asDiagonal() * Eigen::MatrixXd(s.f->chain.P);
      EXPECT_LE(relative_max_difference(task_m, qp), 1e-15);
    }
  }
}

TEST(GalerkinPlanner, RecursionMatchesTheExplicitProducts) {
  const Small& s = small();
  for (int j = 0; j < s.tree.levels(); ++j) {
    const GalerkinOperators ops = GalerkinOperators::build(s.tree, s.f->chain.P, j, 1);
    const Eigen::MatrixXd C(s.tree.basis_change(j));
    const Eigen::MatrixXd next =
        C.transpose() * Eigen::MatrixXd(ops.galerkin_matrix(s.f->weights, 1)) * C;
    const Eigen::MatrixXd expected =
        explicit_galerkin(s.tree.scaling_functions(j + 1), s.f->chain.P, s.f->weights);
    EXPECT_LE(relative_max_difference(next, expected), 1e-6) << "level " << j;
  }
}

TEST(GalerkinPlanner, EveryLevelSolvesItsPencil) {
  const Small& s = small();
  GalerkinPlannerOptions o;
  o.dense_max_size = 60;  // the fine levels go through shift-invert
  o.tolerance = 1e-12;
  o.dense_fill = 1;  // sparse LUs on every iterative level
  o.threads = 1;
  const int l = 1;
  const GalerkinOperators ops = GalerkinOperators::build(s.tree, s.f->chain.P, l, 1);
  const PlanResult plan = plan_galerkin(s.tree, ops, s.f->chain.P, s.f->task, o);
  EXPECT_EQ(plan.status, EigenStatus::converged) << plan.message;
  ASSERT_EQ(static_cast<int>(plan.levels.size()), s.tree.levels() - l + 1);
  bool iterative = false;
  // The explicit pencil: M_l = Φ_lᵀ Q P Φ_l densely, then M_{j+1} = C_jᵀ M_j C_j densely (the
  // stored unpacked Φ_j drops relative tails below basis_drop, so Φ_jᵀ Q P Φ_j from it differs from
  // the pencil the planner solves by ~1e-9).
  Eigen::MatrixXd M = explicit_galerkin(s.tree.scaling_functions(l), s.f->chain.P, s.f->weights);
  for (const PlannerLevel& lv : plan.levels) {
    iterative = iterative || lv.method == "shift_invert";
    if (lv.level > l) {
      const Eigen::MatrixXd C(s.tree.basis_change(lv.level - 1));
      M = (C.transpose() * M * C).eval();
    }
    const Eigen::MatrixXd G(s.tree.gram(lv.level));
    const Eigen::GeneralizedEigenSolver<Eigen::MatrixXd> ges(M, G, true);
    Eigen::Index top = -1;
    for (Eigen::Index i = 0; i < M.rows(); ++i) {
      const double b = ges.betas()[i];
      if (std::abs(b) < 1e-300) continue;
      if (top < 0 || (ges.alphas()[i] / b).real() > (ges.alphas()[top] / ges.betas()[top]).real())
        top = i;
    }
    ASSERT_GE(top, 0);
    const double lambda = (ges.alphas()[top] / ges.betas()[top]).real();
    EXPECT_NEAR(lv.lambda, lambda, 1e-10 * std::abs(lambda)) << "level " << lv.level;
    EXPECT_LE(lv.residual, o.tolerance * 10) << "level " << lv.level << " " << lv.method;
    Eigen::VectorXd w = ges.eigenvectors().col(top).real();
    w /= w.norm();
    if (w.dot(lv.w) < 0) w = -w;
    // w up to scale, in the G-norm ‖Φ δ‖ (the unpacked function): along G's near-null
    // directions (cond(G) up to 1e12 here) the coordinates themselves are ill-determined.
    const Eigen::VectorXd d = w - lv.w / lv.w.norm();
    EXPECT_LE(std::sqrt(d.dot(G * d) / w.dot(G * w)), 1e-5) << "level " << lv.level;
    if (s.tree.summary().levels[lv.level].gram_condition <= 1e10) {
      EXPECT_LE(d.norm(), 1e-7) << "level " << lv.level;
    }
  }
  EXPECT_TRUE(iterative);
  EXPECT_TRUE(plan.v.allFinite());
  EXPECT_EQ(plan.z.maxCoeff(), 1.0);
}

TEST(GalerkinPlanner, LevelZeroIsTheFullResolutionSolve) {
  const Small& s = small();
  GalerkinPlannerOptions o;
  o.threads = 1;
  const GalerkinOperators ops = GalerkinOperators::build(s.tree, s.f->chain.P, 0, 1);
  const PlanResult plan = plan_galerkin(s.tree, ops, s.f->chain.P, s.f->task, o);
  EXPECT_EQ(plan.status, EigenStatus::converged) << plan.message;
  EXPECT_NEAR(plan.lambda, s.f->exact.lambda, 1e-12);
  EXPECT_EQ(plan.nonpositive, 0);
  const Eigen::VectorXd v = -s.f->exact.z.array().log();
  EXPECT_LE((plan.v - v).cwiseAbs().maxCoeff(), 1e-6);
}

TEST(GalerkinPlanner, OneAndTwoThreadsGiveTheSameBits) {
  const Small& s = small();
  const int l = level_with_at_most(s.tree, 250);
  const GalerkinOperators a = GalerkinOperators::build(s.tree, s.f->chain.P, l, 1);
  const GalerkinOperators b = GalerkinOperators::build(s.tree, s.f->chain.P, l, 2);
  const auto same = [](const SparseMatrixD& x, const SparseMatrixD& y) {
    return x.nonZeros() == y.nonZeros() && Eigen::MatrixXd(x) == Eigen::MatrixXd(y);
  };
  EXPECT_TRUE(same(a.propagated(), b.propagated()));
  EXPECT_TRUE(same(a.background(), b.background()));
  EXPECT_TRUE(same(a.galerkin_matrix(s.f->weights, 1), b.galerkin_matrix(s.f->weights, 2)));
  GalerkinPlannerOptions o;
  o.dense_max_size = 40;
  o.threads = 1;
  const PlanResult p1 = plan_galerkin(s.tree, a, s.f->chain.P, s.f->task, o);
  o.threads = 2;
  const PlanResult p2 = plan_galerkin(s.tree, b, s.f->chain.P, s.f->task, o);
  EXPECT_TRUE(p1.z == p2.z);
  EXPECT_EQ(p1.lambda, p2.lambda);
}

void expect_input_error(const std::function<void()>& f, const std::string& needle) {
  try {
    f();
    ADD_FAILURE() << "no InputError (expected one naming " << needle << ")";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(GalerkinPlanner, BadInputNamesTheField) {
  const Small& s = small();
  const TransitionMatrix& P = s.f->chain.P;
  const GalerkinOperators ops = GalerkinOperators::build(s.tree, P, 1, 1);
  expect_input_error([&] { GalerkinOperators::build(s.tree, P, s.tree.levels() + 1); }, "level");
  expect_input_error([&] { GalerkinOperators::build(s.tree, P, -1); }, "level");
  TransitionMatrix other = P;
  other.coeffs()[0] *= 1.0 + 1e-12;  // another chain of the same size
  expect_input_error([&] { GalerkinOperators::build(s.tree, other, 1); }, "another chain");
  Task wrong = s.f->task;
  wrong.q = Eigen::VectorXd::Zero(3);
  expect_input_error([&] { plan_galerkin(s.tree, ops, P, wrong, {}); }, "q");
  expect_input_error([&] { ops.galerkin_matrix(Eigen::VectorXd::Ones(7)); }, "q_weights");
  const auto with = [&](const std::function<void(GalerkinPlannerOptions&)>& edit,
                        const std::string& field) {
    GalerkinPlannerOptions o;
    edit(o);
    expect_input_error([&] { plan_galerkin(s.tree, ops, P, s.f->task, o); }, field);
  };
  with([](GalerkinPlannerOptions& o) { o.coarsest = 0; }, "coarsest");
  with([&](GalerkinPlannerOptions& o) { o.coarsest = s.tree.levels() + 1; }, "coarsest");
  with([](GalerkinPlannerOptions& o) { o.dense_max_size = 5000; }, "dense_max_size");
  with([](GalerkinPlannerOptions& o) { o.tolerance = 0; }, "tolerance");
  with([](GalerkinPlannerOptions& o) { o.dense_fill = 0; }, "dense_fill");
  with([](GalerkinPlannerOptions& o) { o.balance_rounds = 0; }, "balance_rounds");
  with([](GalerkinPlannerOptions& o) { o.initial_value = Eigen::VectorXd::Zero(4); },
       "initial_value");
  with([](GalerkinPlannerOptions& o) { o.max_iterations = 0; }, "max_iterations");
  with([](GalerkinPlannerOptions& o) { o.z_floor = 1; }, "z_floor");
  with([](GalerkinPlannerOptions& o) { o.threads = -1; }, "threads");
  expect_input_error([] { plan_galerkin(LocalizedTree{}, GalerkinOperators{}, {}, {}, {}); },
                     "not built");
}

using testing::Corridor;
using testing::make_corridor;

// The corridor's localized tree of the tests below (one thread, leaves of 32 states).
LocalizedTree corridor_tree(const Corridor& c) {
  LocalizedTreeOptions to;
  to.threads = 1;
  to.leaf_size = 32;
  return LocalizedTree::build(c.P, to);
}

// Balancing (issue 14's multiscale part): on the corridor the plain plan's far values are noise
// (z below 1e-13 of its maximum is not resolved); the balanced sweep, in the log domain
// throughout, resolves the whole range (v up to 468) at level 0; 1 and 2 threads give the same
// bits.
TEST(GalerkinPlanner, BalancedPlanResolvesTheCorridorsRange) {
  const Corridor c = make_corridor(300);
  ASSERT_GT(c.v.maxCoeff(), 400.0);
  const LocalizedTree tree = corridor_tree(c);
  ASSERT_GE(tree.levels(), 2);
  GalerkinPlannerOptions plain;
  plain.threads = 1;
  GalerkinPlannerOptions balanced = plain;
  balanced.balanced = true;
  // The coarse levels' Galerkin solutions carry only part of the range (the subspace, not the
  // arithmetic, limits them: level 5's v̂ spans ~18 of 468), so the full-resolution levels need
  // rounds of ~20 each (−log resolve_threshold) to reach the far end.
  balanced.balance_rounds = 40;
  const GalerkinOperators ops0 = GalerkinOperators::build(tree, c.P, 0, 1);
  const PlanResult p0 = plan_galerkin(tree, ops0, c.P, c.task, plain);
  const PlanResult b0 = plan_galerkin(tree, ops0, c.P, c.task, balanced);
  EXPECT_EQ(b0.status, EigenStatus::converged) << b0.message;
  ASSERT_TRUE(b0.v.allFinite());
  EXPECT_NEAR(b0.lambda, c.lambda, 1e-10);
  EXPECT_LE((b0.v - c.v).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_GT((p0.v - c.v).cwiseAbs().maxCoeff(), 100.0) << "the plain plan should be noise far away";
  GalerkinPlannerOptions two = balanced;
  two.threads = 2;
  const PlanResult b2 =
      plan_galerkin(tree, GalerkinOperators::build(tree, c.P, 0, 2), c.P, c.task, two);
  EXPECT_TRUE(b2.v == b0.v);
  EXPECT_EQ(b2.lambda, b0.lambda);
}

// The rows whose log-form Bellman equation holds with the plan's λ to 1e-8:
// |v_n − h q_n + log Σ_m P_nm e^{−v_m} − log λ| = |r_n + c − log λ| (bellman_certificate.hpp).
std::int64_t rows_solving_bellman(const TransitionMatrix& P, const Task& task,
                                  const PlanResult& plan) {
  const BellmanCertificate cert = bellman_certificate(P, task, plan.v, 1);
  std::int64_t solved = 0;
  for (Eigen::Index n = 0; n < plan.v.size(); ++n)
    solved += std::abs(cert.residual[n] + cert.c - std::log(plan.lambda)) <= 1e-8;
  return solved;
}

// The balanced completion (issue 14): at a coarse level the guess v0 of a nonpositive row (the
// largest d of its functions) is far below v at the corridor's far end, so the completed
// s = e^{v0 − v} is tiny; it must still be taken (v = v0 − log s), not floored at z_floor · max s,
// which would fix v = v0 + 27.6 there. Every completed row then satisfies its Bellman equation
// with the plan's λ̂: r_n = v_n − h q_n + log Σ_m P_nm e^{−v_m} − log λ̂ = 0. (Only the nonpositive
// rows are completed here, trusted_range = ∞: on this corridor the coarse v̂ is off by up to 260,
// beyond what one completion resolves.)
TEST(GalerkinPlanner, BalancedCompletionKeepsRatiosFarBelowTheFloor) {
  const Corridor c = make_corridor(300);
  const LocalizedTree tree = corridor_tree(c);
  GalerkinPlannerOptions balanced;
  balanced.threads = 1;
  balanced.balanced = true;
  const int level = std::min(tree.levels(), 2);
  const GalerkinOperators ops = GalerkinOperators::build(tree, c.P, level, 1);
  balanced.trusted_range = std::numeric_limits<double>::infinity();
  const PlanResult b = plan_galerkin(tree, ops, c.P, c.task, balanced);
  ASSERT_TRUE(b.v.allFinite());
  ASSERT_GT(b.completed, 0) << "the test needs completed rows at level " << level;
  EXPECT_EQ(b.floored, 0) << "completed rows floored at level " << level;
  EXPECT_GE(rows_solving_bellman(c.P, c.task, b), b.completed);
}

// The goal-ball completion (GalerkinPlannerOptions::goal_ball_always): every row re-solved from
// the core of the goal's Dirichlet ball with the goal's λ is the full-resolution Bellman solution,
// whatever the level's v̂. On the corridor (v spans 468) the balanced plans of the levels ≥ 1 err
// by 298–469 in v; completed from the ball, every level's v is exact to 1e-6 with nothing floored.
TEST(GalerkinPlanner, CompletionFromTheGoalsBallIsExactAtEveryLevel) {
  const Corridor c = make_corridor(300);
  const LocalizedTree tree = corridor_tree(c);
  GalerkinPlannerOptions ball;
  ball.threads = 1;
  ball.balanced = true;
  ball.goal_ball_always = true;
  for (int level = 1; level <= tree.levels(); ++level) {
    const GalerkinOperators ops = GalerkinOperators::build(tree, c.P, level, 1);
    const PlanResult b = plan_galerkin(tree, ops, c.P, c.task, ball);
    ASSERT_TRUE(b.v.allFinite()) << "level " << level;
    EXPECT_NE(b.message.find("completed from the goal's Dirichlet ball"), std::string::npos)
        << "level " << level << ": " << b.message;
    std::printf("level %d: max |v - v_exact| %.3g; %s\n", level, (b.v - c.v).cwiseAbs().maxCoeff(),
                b.message.c_str());
    EXPECT_EQ(b.floored, 0) << "level " << level;
    EXPECT_NEAR(b.lambda, c.lambda, 1e-9 * c.lambda) << "level " << level;
    EXPECT_LE((b.v - c.v).cwiseAbs().maxCoeff(), 1e-6) << "level " << level;
  }
}

// GalerkinPlannerOptions::trusted_range (issues 14/15): the balanced room-level plan keeps its v̂
// only within trusted_range of the goal and re-solves the rest from the Bellman equation with the
// goal's λ; on the depth-2 fractal task (25 bases, v range ≈ 20) a range of 4 re-solves most
// states and cuts the RMS v error by 40 % or more (measured 0.460 → 0.218) against completing only
// the nonpositive rows, with nothing floored; every re-solved row satisfies its Bellman equation.
TEST(GalerkinPlanner, TrustedRangeResolvesTheFarValues) {
#ifdef DWPLAN_SANITIZED_BUILD
  GTEST_SKIP() << "the depth-2 task is too slow under ASan/UBSan; checked in Release";
#endif
  const std::unique_ptr<FractalTask> f = make_fractal_task(2);
  const Eigen::MatrixXd coords = f->chain.states;
  const LocalizedTree t = LocalizedTree::build(f->chain.P, LocalizedTreeOptions{}, &coords);
  int room = t.levels();
  for (int j = t.levels(); j >= 0; --j)
    if (t.dim(j) <= 50) room = j;
  const GalerkinOperators ops = GalerkinOperators::build(t, f->chain.P, room);
  const Eigen::VectorXd v = -(f->exact.z / f->exact.z.maxCoeff()).array().log();
  GalerkinPlannerOptions all;
  all.balanced = true;
  all.trusted_range = std::numeric_limits<double>::infinity();
  GalerkinPlannerOptions near = all;
  near.trusted_range = 4;
  const PlanResult a = plan_galerkin(t, ops, f->chain.P, f->task, all);
  const PlanResult b = plan_galerkin(t, ops, f->chain.P, f->task, near);
  ASSERT_TRUE(a.v.allFinite() && b.v.allFinite());
  const double rms_all = value_errors(v, a.v).rms, rms_near = value_errors(v, b.v).rms;
  std::printf(
      "room level %d (%lld bases): RMS v error %.4f (nonpositive rows, %lld completed) -> "
      "%.4f (trusted range 4, %lld completed)\n",
      room, static_cast<long long>(t.dim(room)), rms_all, static_cast<long long>(a.completed),
      rms_near, static_cast<long long>(b.completed));
  EXPECT_GT(b.completed, a.completed);
  EXPECT_GT(b.completed, f->chain.P.rows() / 2);
  EXPECT_EQ(b.floored, 0);
  EXPECT_NEAR(b.lambda, f->exact.lambda, 1e-9 * f->exact.lambda) << b.message;
  EXPECT_LT(rms_near, 0.6 * rms_all);
  EXPECT_GE(rows_solving_bellman(f->chain.P, f->task, b), b.completed);
}

// Issue 15's accuracy target on the paper's depth-2 task: at every level with ≥ 30 bases, the
// pencil planner's RMS v error ≤ 1.2 × the orthonormal tree's at its level with the nearest
// number of bases (the regression reference). The localized tree test reaches it by
// orthonormalizing Φ densely; here nothing dense of size |X| × n_l is formed.
TEST(GalerkinPlanner, FractalDepth2PlansAsWellAsTheOrthonormalTree) {
#ifdef DWPLAN_SANITIZED_BUILD
  GTEST_SKIP() << "the depth-2 task is too slow under ASan/UBSan; checked in Release";
#endif
  const std::unique_ptr<FractalTask> f = make_fractal_task(2);
  std::ifstream in(std::string(DWPLAN_SOURCE_DIR) + "/datasets/regression/fractal_depth2.json");
  ASSERT_TRUE(in) << "datasets/regression/fractal_depth2.json";
  const nlohmann::json ref = nlohmann::json::parse(in);
  const Eigen::MatrixXd coords = f->chain.states;
  const LocalizedTree t = LocalizedTree::build(f->chain.P, LocalizedTreeOptions{}, &coords);
  const Eigen::VectorXd v = -(f->exact.z / f->exact.z.maxCoeff()).array().log();
  for (int j = 0; j <= t.levels(); ++j) {
    if (t.dim(j) < 30) break;
    const GalerkinOperators ops = GalerkinOperators::build(t, f->chain.P, j);
    const PlanResult plan = plan_galerkin(t, ops, f->chain.P, f->task, GalerkinPlannerOptions{});
    EXPECT_EQ(plan.status, EigenStatus::converged) << "level " << j << ": " << plan.message;
    ASSERT_TRUE(plan.v.allFinite());
    const double rms = value_errors(v, plan.v).rms;
    double best = 0;
    std::int64_t best_dim = -1;
    for (const auto& lv : ref["levels"]) {
      const std::int64_t d = lv["dim"].get<std::int64_t>();
      if (best_dim < 0 || std::abs(d - t.dim(j)) < std::abs(best_dim - t.dim(j))) {
        best_dim = d;
        best = lv["rms_v_error"].get<double>();
      }
    }
    EXPECT_LE(rms, 1.2 * best + 1e-3) << "level " << j << " (" << t.dim(j) << " bases)";
    std::printf(
        "level %2d: %4lld bases, RMS v error %.4f (orthonormal %.4f at %lld bases), "
        "nonpositive %lld, completed %lld, %.3f s\n",
        j, static_cast<long long>(t.dim(j)), rms, best, static_cast<long long>(best_dim),
        static_cast<long long>(plan.nonpositive), static_cast<long long>(plan.completed),
        plan.seconds);
  }
}

}  // namespace
}  // namespace dwplan
