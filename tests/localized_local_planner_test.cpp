// Local planning on the localized tree (issue 15, Algorithm 3 as the paper writes it;
// dwplan/local/localized_local_planner.hpp): the augmented pencil against an explicit dense
// generalized eigensolve, the known-λ solve against its equations, no wavelets = the global plan,
// all wavelets = full resolution
// (V_0 = V_l ⊕ W_{l−1} ⊕ … ⊕ W_0), P* and the occupancy, thread independence, bad input, and
// (Release only) the depth-2 fractal task (issue 15's target: the occupancy-weighted and
// on-the-way |v − v̂| cut by ≥ 50 % with ≤ 10 % of |X| functions added; met by the defaults,
// AugmentedSolve::known_lambda with K = 1 % of |X|).
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <Eigen/Eigenvalues>
#include <Eigen/SparseCore>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <memory>
#include <numeric>
#include <string>
#include <utility>
#include <vector>

#include "dwplan/error.hpp"
#include "dwplan/local/bellman_region_refiner.hpp"
#include "dwplan/local/localized_local_planner.hpp"
#include "dwplan/local/weighted_value_error.hpp"
#include "dwplan/planning/galerkin_planner.hpp"
#include "dwplan/tree/localized_tree.hpp"
#include "fractal_task_fixture.hpp"

namespace dwplan {
namespace {

int level_with_at_most(const LocalizedTree& t, std::int64_t dim) {
  for (int j = 0; j <= t.levels(); ++j)
    if (t.dim(j) <= dim) return j;
  return t.levels();
}

// The passive row of the state nearest the start room's centre (the robot of paper Fig. 5).
Eigen::SparseVector<double> start_row(const FractalTask& f) {
  Eigen::Index start = 0;
  (f.world.states.rowwise() - f.world.start.transpose()).rowwise().squaredNorm().minCoeff(&start);
  Eigen::SparseVector<double> p(f.chain.P.cols());
  for (TransitionMatrix::InnerIterator it(f.chain.P, start); it; ++it)
    p.insert(it.index()) = it.value();
  return p;
}

// A task, its localized tree, the operators and the global plan at level l.
struct LocalSetup {
  std::unique_ptr<FractalTask> f;
  LocalizedTree tree;
  int level = 0;
  GalerkinOperators ops;
  PlanResult plan;
  Eigen::VectorXd v;  ///< exact v = −log z
  LocalSetup(int depth, const LocalizedTreeOptions& o, std::int64_t max_dim)
      : f(make_fractal_task(depth, 1)) {
    const Eigen::MatrixXd coords = f->chain.states;
    tree = LocalizedTree::build(f->chain.P, o, &coords);
    level = level_with_at_most(tree, max_dim);
    ops = GalerkinOperators::build(tree, f->chain.P, level, 1);
    GalerkinPlannerOptions po;
    po.threads = 1;
    plan = plan_galerkin(tree, ops, f->chain.P, f->task, po);
    v = value_from_desirability(f->exact.z);
  }
};

// Depth 1 (500 states), small leaf blocks so the tree has several levels; level ≤ 40 bases.
const LocalSetup& small() {
  static const LocalSetup s = [] {
    LocalizedTreeOptions o;
    o.threads = 1;
    o.leaf_size = 32;
    o.merge_candidates = 128;
    return LocalSetup(1, o, 40);
  }();
  return s;
}

LocalizedLocalOptions serial() {
  LocalizedLocalOptions o;
  o.threads = 1;
  return o;
}

void expect_input_error(const std::function<void()>& f, const std::string& needle) {
  try {
    f();
    ADD_FAILURE() << "no InputError (expected one naming " << needle << ")";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(LocalizedLocalPlanner, SmallTreeHasWavelets) {
  const LocalSetup& s = small();
  ASSERT_GT(s.level, 0);
  ASSERT_EQ(s.plan.status, EigenStatus::converged) << s.plan.message;
  const LocalizedWaveletDictionary d = localized_wavelet_dictionary(s.tree, s.level);
  EXPECT_EQ(d.psi.cols(), s.tree.states() - s.tree.dim(s.level));
  EXPECT_EQ(static_cast<Eigen::Index>(d.ids.size()), d.psi.cols());
  EXPECT_EQ(static_cast<Eigen::Index>(d.anchors.size()), d.psi.cols());
}

TEST(LocalizedLocalPlanner, OptimalTransitionIsStochasticAndOccupancyADistribution) {
  const LocalSetup& s = small();
  const TransitionMatrix pt = optimal_transition_transposed(s.f->chain.P, s.plan.v);
  const Eigen::VectorXd col_sums = Eigen::VectorXd::Ones(pt.rows()).transpose() * pt;
  EXPECT_LE((col_sums.array() - 1).abs().maxCoeff(), 1e-12);
  // P*_nm = P_nm ẑ_m / (P ẑ)_n, explicitly.
  const Eigen::VectorXd z = (-s.plan.v.array()).exp().matrix();
  const Eigen::MatrixXd P(s.f->chain.P);
  const Eigen::VectorXd pz = P * z;
  const Eigen::MatrixXd expected = pz.cwiseInverse().asDiagonal() * P * z.asDiagonal();
  EXPECT_LE((Eigen::MatrixXd(pt).transpose() - expected).cwiseAbs().maxCoeff(), 1e-14);
  const Eigen::SparseVector<double> p = start_row(*s.f);
  const Eigen::VectorXd p1 = optimal_first_step_from_values(p, s.plan.v);
  EXPECT_NEAR(p1.sum(), 1, 1e-14);
  const Eigen::VectorXd d = occupancy_from_transposed(pt, p1, 7, 1);
  EXPECT_NEAR(d.sum(), 1, 1e-12);
  EXPECT_GE(d.minCoeff(), 0);
  Eigen::VectorXd pk = p1, sum = p1;
  for (int k = 1; k < 7; ++k) {
    pk = (pk.transpose() * expected).transpose().eval();
    sum += pk;
  }
  EXPECT_LE((d - sum / 7).cwiseAbs().maxCoeff(), 1e-14);
}

// occupancy_on_support against the every-state occupancy: with no drop the same d to round-off
// (only the order of a row's additions differs); with a drop that bites, d stays ≥ 0 and within
// the reported dropped mass in ℓ₁, and the support is smaller than |X|.
TEST(LocalizedLocalPlanner, OccupancyOnSupportMatchesEveryStateOccupancy) {
  const LocalSetup& s = small();
  const TransitionMatrix& P = s.f->chain.P;
  const TransitionMatrix pt = optimal_transition_transposed(P, s.plan.v);
  const Eigen::VectorXd p1 = optimal_first_step_from_values(start_row(*s.f), s.plan.v);
  for (int k_lp : {1, 2, 4, 37, 400}) {
    const Eigen::VectorXd exact = occupancy_from_transposed(pt, p1, k_lp, 1);
    const SparseOccupancy all = occupancy_on_support(pt, P, p1, k_lp, 0);
    EXPECT_EQ(all.dropped_mass, 0) << k_lp;
    EXPECT_LE((all.d - exact).cwiseAbs().maxCoeff(), 1e-15) << k_lp;
    // One step's support lies in the union of all steps' (d's) and holds at least p₁'s.
    EXPECT_LE(all.max_support, (exact.array() > 0).count()) << k_lp;
    EXPECT_GE(all.max_support, (p1.array() > 0).count()) << k_lp;
    const SparseOccupancy cut = occupancy_on_support(pt, P, p1, k_lp, 1e-6);
    EXPECT_GE(cut.d.minCoeff(), 0) << k_lp;
    EXPECT_LE((cut.d - exact).lpNorm<1>(), cut.dropped_mass + 1e-15) << k_lp;
    EXPECT_NEAR(cut.d.sum(), 1, cut.dropped_mass + 1e-13) << k_lp;
    // 4 steps from the start room do not reach every state; from 37 on, the cut bites (at 37
    // also on the support: by 400 steps every state holds more than 1e-6 of the mass).
    if (k_lp == 4) {
      EXPECT_LT(all.max_support, s.tree.states());
    }
    if (k_lp >= 37) {
      EXPECT_GT(cut.dropped_mass, 0) << k_lp;
    }
    if (k_lp == 37) {
      EXPECT_LT(cut.max_support, all.max_support);
    }
  }
}

TEST(LocalizedLocalPlanner, AugmentedPencilMatchesDenseGeneralizedEigensolve) {
  const LocalSetup& s = small();
  for (bool balanced : {false, true}) {
    LocalizedLocalOptions o = serial();
    o.solve = AugmentedSolve::eigenpencil;
    o.max_share = 0.1;  // 50 candidates: the test takes the best 20
    o.balanced = balanced;
    const LocalizedLocalPlanner planner(s.tree, s.ops, s.f->chain.P, s.f->task, s.plan, o);
    const LocalizedLocalResult r0 = planner.plan(start_row(*s.f));
    ASSERT_GE(r0.wavelets, 20);
    const std::vector<std::int64_t> sel(r0.selected.begin(), r0.selected.begin() + 20);
    const LocalizedLocalResult r = planner.solve(sel);
    ASSERT_EQ(r.status, EigenStatus::converged) << r.message;
    // The explicit pencil on B = [Φ_l, Ψ_sel], dense.
    Eigen::MatrixXd B(s.tree.states(), s.tree.dim(s.level) + 20);
    B.leftCols(s.tree.dim(s.level)) = Eigen::MatrixXd(s.tree.scaling_functions(s.level));
    const Eigen::MatrixXd psi(localized_wavelet_dictionary(s.tree, s.level).psi);
    for (int k = 0; k < 20; ++k) B.col(s.tree.dim(s.level) + k) = psi.col(sel[k]);
    const Eigen::MatrixXd M =
        B.transpose() * s.f->weights.asDiagonal() * Eigen::MatrixXd(s.f->chain.P) * B;
    const Eigen::MatrixXd G = B.transpose() * B;
    const AugmentedPencil pen = planner.pencil(sel);
    EXPECT_LE((Eigen::MatrixXd(pen.M) - M).cwiseAbs().maxCoeff(), 1e-14 * M.cwiseAbs().maxCoeff());
    EXPECT_LE((Eigen::MatrixXd(pen.G) - G).cwiseAbs().maxCoeff(), 1e-14 * G.cwiseAbs().maxCoeff());
    Eigen::GeneralizedEigenSolver<Eigen::MatrixXd> ges(M, G);
    const Eigen::VectorXcd ev = ges.eigenvalues();
    Eigen::Index top = 0;
    ev.real().maxCoeff(&top);
    EXPECT_NEAR(r.lambda, ev[top].real(), 1e-9 * ev[top].real()) << "balanced " << balanced;
    Eigen::VectorXd z = B * ges.eigenvectors().col(top).real();
    if (z.sum() < 0) z = -z;
    z /= z.maxCoeff();
    EXPECT_EQ(r.nonpositive, 0);
    // The spectral gap is small (λ₁ − λ₂ ~ 1e-3), so the two vectors agree to ~1e-6 only; the
    // Galerkin condition Bᵀ (Q P ẑ − λ̂ ẑ) = 0 (M w = λ̂ G w with ẑ = B w) holds for ours to 1e-10.
    EXPECT_LE((r.z - z).cwiseAbs().maxCoeff(), 1e-5) << "balanced " << balanced;
    const Eigen::VectorXd qpz = s.f->weights.asDiagonal() * (s.f->chain.P * r.z);
    EXPECT_LE((B.transpose() * (qpz - r.lambda * r.z)).norm() / (B.transpose() * r.z).norm(), 1e-10)
        << "balanced " << balanced;
  }
}

TEST(LocalizedLocalPlanner, NoWaveletsReturnTheGlobalPlan) {
  const LocalSetup& s = small();
  const double lambda_l = s.plan.levels.front().lambda;  // the plan's pencil eigenvalue λ̂_l
  // The plan's completion used PlanResult::lambda; compare where it agrees with λ̂_l's.
  const bool comparable = s.plan.completed == 0 || s.plan.lambda == lambda_l;
  for (AugmentedSolve solve : {AugmentedSolve::eigenpencil, AugmentedSolve::known_lambda}) {
    LocalizedLocalOptions o = serial();
    o.solve = solve;
    // known_lambda at λ = λ̂_l: the plan's w_l satisfies every Φ_l equation, so the goal-boundary
    // problem (all but the goal's) has the plan's ẑ as its solution.
    if (solve == AugmentedSolve::known_lambda) o.lambda = lambda_l;
    const LocalizedLocalPlanner planner(s.tree, s.ops, s.f->chain.P, s.f->task, s.plan, o);
    const LocalizedLocalResult r = planner.solve({});
    ASSERT_EQ(r.status, EigenStatus::converged) << r.message;
    EXPECT_EQ(r.dim, s.tree.dim(s.level));
    EXPECT_NEAR(r.lambda, lambda_l, 1e-9 * lambda_l) << to_string(solve);
    if (comparable) {
      EXPECT_LE((r.v - s.plan.v).cwiseAbs().maxCoeff(), 1e-6) << to_string(solve);
    }
    LocalizedLocalOptions none = o;
    none.max_share = 1e-6;  // a budget of 0 wavelets
    const LocalizedLocalPlanner empty(s.tree, s.ops, s.f->chain.P, s.f->task, s.plan, none);
    const LocalizedLocalResult e = empty.plan(start_row(*s.f));
    EXPECT_EQ(e.wavelets, 0);
    if (comparable) {
      EXPECT_LE((e.v - s.plan.v).cwiseAbs().maxCoeff(), 1e-6) << to_string(solve);
    }
  }
}

// AugmentedSolve::known_lambda against its definition ("Known λ" in the header), with λ from the
// goal's Dirichlet problems: with no wavelets the Galerkin residual Φ_lᵀ (λ I − Q P) ẑ is
// parallel to Φ_lᵀ φ_g (every equation but the goal's holds); with 20 wavelets ẑ lies in
// span B = [Φ_l, Ψ_LP] and Ψ_LPᵀ (λ I − Q P) ẑ = 0; λ is the full-resolution one to 1e-9.
TEST(LocalizedLocalPlanner, KnownLambdaSolvesTheGoalBoundaryAndWaveletEquations) {
  const LocalSetup& s = small();
  LocalizedLocalOptions o = serial();
  o.solve = AugmentedSolve::known_lambda;
  o.max_share = 0.1;  // 50 candidates: the test takes the best 20
  const LocalizedLocalPlanner planner(s.tree, s.ops, s.f->chain.P, s.f->task, s.plan, o);
  EXPECT_NEAR(planner.known_lambda(), s.f->exact.lambda, 1e-9 * s.f->exact.lambda);
  const Eigen::MatrixXd phi(s.tree.scaling_functions(s.level));
  const Eigen::MatrixXd QP = s.f->weights.asDiagonal() * Eigen::MatrixXd(s.f->chain.P);
  const double lambda = planner.known_lambda();
  {
    const LocalizedLocalResult r = planner.solve({});
    ASSERT_EQ(r.status, EigenStatus::converged) << r.message;
    ASSERT_EQ(r.nonpositive, 0);
    EXPECT_EQ(r.method, "known_lambda");
    const Eigen::VectorXd g = phi.transpose() * (lambda * r.z - QP * r.z);
    // The goal's function: anchored at the least v̂.
    const std::vector<std::int64_t>& anchors = s.tree.anchors(s.level);
    Eigen::Index goal = 0;
    for (Eigen::Index j = 1; j < phi.cols(); ++j)
      if (s.plan.v[anchors[static_cast<std::size_t>(j)]] <
          s.plan.v[anchors[static_cast<std::size_t>(goal)]])
        goal = j;
    const Eigen::VectorXd dir = phi.transpose() * phi.col(goal);
    const double cosine = std::abs(g.dot(dir)) / (g.norm() * dir.norm());
    EXPECT_GT(g.norm(), 1e-12 * r.z.norm());  // λ ≠ λ̂_l: the goal's equation does not hold
    EXPECT_NEAR(cosine, 1, 1e-9);
  }
  const LocalizedLocalResult r0 = planner.plan(start_row(*s.f));
  ASSERT_GE(r0.wavelets, 20);
  const std::vector<std::int64_t> sel(r0.selected.begin(), r0.selected.begin() + 20);
  const LocalizedLocalResult r = planner.solve(sel);
  ASSERT_EQ(r.status, EigenStatus::converged) << r.message;
  ASSERT_EQ(r.nonpositive, 0);
  EXPECT_EQ(r.lambda, lambda);
  const Eigen::MatrixXd psi(localized_wavelet_dictionary(s.tree, s.level).psi);
  Eigen::MatrixXd basis(s.tree.states(), phi.cols() + 20);
  basis.leftCols(phi.cols()) = phi;
  for (int k = 0; k < 20; ++k) basis.col(phi.cols() + k) = psi.col(sel[k]);
  const Eigen::VectorXd coef = basis.colPivHouseholderQr().solve(r.z);
  EXPECT_LE((basis * coef - r.z).norm(), 1e-9 * r.z.norm());
  const Eigen::VectorXd res = lambda * r.z - QP * r.z;
  const Eigen::MatrixXd Psi = basis.rightCols(20);
  EXPECT_LE((Psi.transpose() * res).norm(), 1e-10 * (Psi.transpose() * r.z).norm());
  // ... and the Φ_l part is stage 1's, not re-solved: the Φ_l equations do not all hold.
  EXPECT_GT((phi.transpose() * res).norm(), 1e-8 * (phi.transpose() * r.z).norm());
}

TEST(LocalizedLocalPlanner, AllWaveletsGiveTheFullResolutionSolution) {
  const LocalSetup& s = small();
  // Dense (pivoted QR of B). The iterative path on this pencil (dense_max_size = 0) stalls at a
  // residual ~1e-9 with v̂ off by 0.04: cond B is too large for shift-invert (see the header).
  LocalizedLocalOptions o = serial();
  o.solve = AugmentedSolve::eigenpencil;
  const LocalizedLocalPlanner planner(s.tree, s.ops, s.f->chain.P, s.f->task, s.plan, o);
  std::vector<std::int64_t> all(static_cast<std::size_t>(planner.dictionary().size()));
  std::iota(all.begin(), all.end(), 0);
  const LocalizedLocalResult r = planner.solve(all);
  ASSERT_EQ(r.status, EigenStatus::converged) << r.message;
  EXPECT_EQ(r.dim, s.tree.states());
  EXPECT_EQ(r.rank, s.tree.states());  // V_0 = V_l ⊕ W_{l−1} ⊕ … ⊕ W_0
  EXPECT_EQ(r.method, "dense_qr");
  EXPECT_NEAR(r.lambda, s.f->exact.lambda, 1e-9 * s.f->exact.lambda);
  EXPECT_EQ(r.nonpositive, 0);
  EXPECT_LE((r.v - s.v).cwiseAbs().maxCoeff(), 1e-6);
}

TEST(LocalizedLocalPlanner, OneAndTwoThreadsGiveTheSameBits) {
  const LocalSetup& s = small();
  for (AugmentedSolve solve : {AugmentedSolve::eigenpencil, AugmentedSolve::known_lambda}) {
    LocalizedLocalOptions o1 = serial(), o2 = serial();
    o1.solve = o2.solve = solve;
    o2.threads = 2;
    const LocalizedLocalPlanner a(s.tree, s.ops, s.f->chain.P, s.f->task, s.plan, o1);
    const LocalizedLocalPlanner b(s.tree, s.ops, s.f->chain.P, s.f->task, s.plan, o2);
    const LocalizedLocalResult ra = a.plan(start_row(*s.f));
    const LocalizedLocalResult rb = b.plan(start_row(*s.f));
    EXPECT_EQ(ra.selected, rb.selected) << to_string(solve);
    EXPECT_TRUE(ra.occupancy == rb.occupancy) << to_string(solve);
    EXPECT_TRUE(ra.scores == rb.scores) << to_string(solve);
    EXPECT_TRUE(ra.z == rb.z) << to_string(solve);
    EXPECT_TRUE(ra.v == rb.v) << to_string(solve);
    EXPECT_EQ(ra.lambda, rb.lambda) << to_string(solve);
  }
}

TEST(LocalizedLocalPlanner, BadInputThrows) {
  const LocalSetup& s = small();
  const TransitionMatrix& P = s.f->chain.P;
  const auto with = [&](const std::function<void(LocalizedLocalOptions&)>& edit) {
    LocalizedLocalOptions o = serial();
    edit(o);
    return [&s, &P, o] { LocalizedLocalPlanner(s.tree, s.ops, P, s.f->task, s.plan, o); };
  };
  expect_input_error(with([](LocalizedLocalOptions& o) { o.max_share = 0; }), "max_share");
  expect_input_error(with([](LocalizedLocalOptions& o) { o.k_lp = -1; }), "k_lp");
  expect_input_error(with([](LocalizedLocalOptions& o) { o.top_k = -3; }), "top_k");
  expect_input_error(with([](LocalizedLocalOptions& o) { o.tolerance = 0; }), "tolerance");
  expect_input_error(with([](LocalizedLocalOptions& o) { o.dense_max_size = 5000; }),
                     "dense_max_size");
  expect_input_error(with([](LocalizedLocalOptions& o) { o.score_threshold = 2; }),
                     "score_threshold");
  expect_input_error(with([](LocalizedLocalOptions& o) { o.z_floor = 1; }), "z_floor");
  expect_input_error(with([](LocalizedLocalOptions& o) { o.lambda = 1.5; }), "lambda");
  expect_input_error(with([](LocalizedLocalOptions& o) { o.lambda = -0.5; }), "lambda");
  const GalerkinOperators other = GalerkinOperators::build(s.tree, P, s.level - 1, 1);
  expect_input_error([&] { LocalizedLocalPlanner(s.tree, other, P, s.f->task, s.plan, serial()); },
                     "level");
  const LocalizedLocalPlanner planner(s.tree, s.ops, P, s.f->task, s.plan, serial());
  expect_input_error([&] { planner.plan(Eigen::SparseVector<double>(3)); }, "p_passive");
  Eigen::SparseVector<double> negative(s.tree.states());
  negative.insert(0) = -1;
  expect_input_error([&] { planner.plan(negative); }, "p_passive");
  expect_input_error([&] { planner.solve({-1}); }, "out of range");
  expect_input_error([&] { planner.solve({0, 0}); }, "repeats");
  expect_input_error([&] { localized_wavelet_dictionary(s.tree, s.tree.levels() + 1); }, "level");
  expect_input_error(
      [&] {
        occupancy_from_transposed(planner.optimal_transposed(), Eigen::VectorXd::Ones(3), 4, 1);
      },
      "p1");
  expect_input_error(
      [&] {
        occupancy_on_support(planner.optimal_transposed(), P, Eigen::VectorXd::Ones(3), 4, 0);
      },
      "p1");
  expect_input_error([&] { occupancy_on_support(planner.optimal_transposed(), P, s.plan.z, 4, 1); },
                     "drop_tolerance");
  expect_input_error(with([](LocalizedLocalOptions& o) { o.occupancy_drop = 1e-3; }),
                     "occupancy_drop");
}

#ifndef DWPLAN_SANITIZED_BUILD
// The paper's depth-2 fractal task (2,500 states), the localized tree with default options, the
// global plan at the room level, the robot at the start room centre (apps/fractal_local_stage.cpp):
// issue 15's target (occupancy-weighted and on-the-way |v − v̂| cut by ≥ 50 %, ≤ 10 % of |X|
// functions added) for the defaults, and the comparison table of the header (the eigenpencil
// with its old defaults and its long horizon; the Bellman region refiner on the same plan).
TEST(LocalizedLocalPlanner, DepthTwoFractalTarget) {
  LocalizedTreeOptions to;
  to.threads = 2;
  FractalOptions fo;
  fo.depth = 2;
  const std::int64_t rooms = make_fractal_world(fo).room_count();
  const LocalSetup s(2, to, 2 * rooms);
  ASSERT_EQ(s.plan.status, EigenStatus::converged) << s.plan.message;
  const FractalWorld& w = s.f->world;
  const std::vector<int> path = w.rooms_on_the_way();
  Eigen::VectorXd on_the_way = Eigen::VectorXd::Zero(w.states.rows());
  for (Eigen::Index n = 0; n < on_the_way.size(); ++n)
    if (std::find(path.begin(), path.end(), w.room[n]) != path.end()) on_the_way[n] = 1;
  const Eigen::SparseVector<double> p = start_row(*s.f);
  const std::int64_t n = s.tree.states();
  // The weights: the occupancy over k_LP = 4 · 2^l (where the robot goes next), the same for
  // every row whatever horizon the row itself uses.
  LocalizedLocalOptions o;
  o.threads = 2;
  const LocalizedLocalPlanner horizon(s.tree, s.ops, s.f->chain.P, s.f->task, s.plan, o);
  const Eigen::VectorXd d = occupancy_from_transposed(
      horizon.optimal_transposed(), optimal_first_step_from_values(p, s.plan.v), 4 << s.level, 2);
  struct Row {
    double occ_before, occ_after, way_before, way_after;
  };
  const auto row = [&](const char* name, const Eigen::VectorXd& v, std::int64_t added,
                       double seconds) {
    const Row e{weighted_value_error(s.v, s.plan.v, d).mean_abs_offset,
                weighted_value_error(s.v, v, d).mean_abs_offset,
                weighted_value_error(s.v, s.plan.v, on_the_way).mean_abs_offset,
                weighted_value_error(s.v, v, on_the_way).mean_abs_offset};
    std::printf(
        "| %-44s | %5lld (%4.1f %%) | %.3f -> %.3f (%+4.0f %%) | %.3f -> %.3f (%+4.0f %%) "
        "| %.3f s |\n",
        name, static_cast<long long>(added),
        100.0 * static_cast<double>(added) / static_cast<double>(n), e.occ_before, e.occ_after,
        100 * (e.occ_after / e.occ_before - 1), e.way_before, e.way_after,
        100 * (e.way_after / e.way_before - 1), seconds);
    return e;
  };
  const auto alg3 = [&](const char* name, const LocalizedLocalOptions& opt) {
    const LocalizedLocalPlanner planner(s.tree, s.ops, s.f->chain.P, s.f->task, s.plan, opt);
    const LocalizedLocalResult r = planner.plan(p);
    EXPECT_EQ(r.status, EigenStatus::converged) << name << ": " << r.message;
    EXPECT_LE(r.wavelets, n / 10) << name;
    std::printf(
        "  %s: %s, k_LP %d, lambda %.9f (%s, %.3f s; plan %.9f, level l %.9f, exact %.9f), "
        "nonpositive %lld, completed %lld\n",
        name, r.method.c_str(), r.k_lp, r.lambda, planner.lambda_source().c_str(),
        planner.goal_eigenvalue_seconds(), s.plan.lambda, s.plan.levels.front().lambda,
        s.f->exact.lambda, static_cast<long long>(r.nonpositive),
        static_cast<long long>(r.completed));
    return std::make_pair(r, row(name, r.v, r.wavelets, planner.setup_seconds() + r.seconds));
  };
  std::printf("  plan: lambda %.9f (%s)\n", s.plan.lambda,
              s.plan.message.empty() ? "the goal eigenvalue" : s.plan.message.c_str());
  std::printf("| method | added (share of |X|) | occupancy-weighted | on the way | time |\n");
  LocalizedLocalOptions old_defaults = o;
  old_defaults.solve = AugmentedSolve::eigenpencil;
  old_defaults.k_lp = 4 << s.level;
  old_defaults.max_share = 0.1;
  alg3("Alg. 3 eigenpencil, k_LP 4*2^l, K 10 %", old_defaults);
  LocalizedLocalOptions long_horizon = old_defaults;
  long_horizon.k_lp = 16 << s.level;
  long_horizon.top_k = n / 100;
  alg3("Alg. 3 eigenpencil, k_LP 16*2^l, K 1 %", long_horizon);
  // The defaults (known_lambda, k_LP = 4 · 2^l, K = 1 % of |X|): issue 15's target. Measured
  // 0.250 → 0.089 (−65 %) and 0.382 → 0.140 (−63 %), λ = the exact one to 1e-9.
  const auto [rd, e] = alg3("Alg. 3 known lambda (defaults)", o);
  EXPECT_LE(e.occ_after, 0.5 * e.occ_before);
  EXPECT_LE(e.way_after, 0.5 * e.way_before);
  EXPECT_LE(rd.wavelets, n / 10);
  EXPECT_GT(rd.wavelets, 0);
  EXPECT_EQ(rd.method, "known_lambda");
  EXPECT_NEAR(rd.lambda, s.f->exact.lambda, 1e-9 * s.f->exact.lambda);
  // The same with 10 % of |X| (the cap): the wavelet stage then spoils more than it fixes
  // (see the header); printed for the table.
  LocalizedLocalOptions ten = o;
  ten.max_share = 0.1;
  alg3("Alg. 3 known lambda, K 10 %", ten);
  // 1 and 2 threads: the same bits on this task too.
  LocalizedLocalOptions serial_o = o;
  serial_o.threads = 1;
  const LocalizedLocalPlanner serial_planner(s.tree, s.ops, s.f->chain.P, s.f->task, s.plan,
                                             serial_o);
  const LocalizedLocalResult r1 = serial_planner.plan(p);
  EXPECT_EQ(r1.selected, rd.selected);
  EXPECT_TRUE(r1.v == rd.v);
  // The refinement + region method (bellman_region_refiner.hpp) on the same plan.
  // With the plan's λ (here λ̂_l: the plan's goal problem stops at 25 % of |X| unconverged) and
  // with the goal's λ the known_lambda solve uses.
  for (bool goal_lambda : {false, true})
    for (double share : {0.01, 0.06, 0.1}) {
      BellmanRegionOptions bo;
      bo.max_region_share = share;
      bo.threads = 2;
      const BellmanRegionRefiner refiner(s.f->chain.P, s.f->task, s.plan.v,
                                         goal_lambda ? rd.lambda : s.plan.lambda, bo);
      const RegionRefinement rr = refiner.refine(p);
      const std::string name = "Bellman region " + std::to_string(static_cast<int>(100 * share)) +
                               " %, " + (goal_lambda ? "goal lambda" : "plan lambda");
      row(name.c_str(), rr.v, rr.region_states, rr.seconds);
    }
}
#endif

}  // namespace
}  // namespace dwplan
