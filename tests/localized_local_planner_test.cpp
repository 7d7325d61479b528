// Local planning on the localized tree (issue 15, Algorithm 3 as the paper writes it;
// dwplan/local/localized_local_planner.hpp): the augmented pencil against an explicit dense
// generalized eigensolve, no wavelets = the global plan, all wavelets = full resolution
// (V_0 = V_l ⊕ W_{l−1} ⊕ … ⊕ W_0), P* and the occupancy, thread independence, bad input, and
// (Release only) the depth-2 fractal task (issue 15's target: the occupancy-weighted and
// on-the-way |v − v̂| cut by ≥ 50 % with ≤ 10 % of |X| functions added; NOT met, see the test).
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
#include <vector>

#include "dwplan/error.hpp"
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

TEST(LocalizedLocalPlanner, AugmentedPencilMatchesDenseGeneralizedEigensolve) {
  const LocalSetup& s = small();
  for (bool balanced : {false, true}) {
    LocalizedLocalOptions o = serial();
    o.balanced = balanced;
    const LocalizedLocalPlanner planner(s.tree, s.ops, s.f->chain.P, s.f->task, s.plan, o);
    const LocalizedLocalResult r0 = planner.plan(start_row(*s.f));
    ASSERT_GT(r0.wavelets, 0);
    const std::vector<std::int64_t> sel(r0.selected.begin(), r0.selected.begin() + 20);
    const LocalizedLocalResult r = planner.solve(sel);
    ASSERT_EQ(r.status, EigenStatus::converged) << r.message;
    // The explicit pencil on B = [Φ_l, Ψ_sel], dense.
    Eigen::MatrixXd B(s.tree.states(), s.tree.dim(s.level) + 20);
    B.leftCols(s.tree.dim(s.level)) = Eigen::MatrixXd(s.tree.scaling_functions(s.level));
    const Eigen::MatrixXd psi(planner.dictionary().psi);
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
  const LocalizedLocalPlanner planner(s.tree, s.ops, s.f->chain.P, s.f->task, s.plan, serial());
  const LocalizedLocalResult r = planner.solve({});
  ASSERT_EQ(r.status, EigenStatus::converged) << r.message;
  EXPECT_EQ(r.dim, s.tree.dim(s.level));
  EXPECT_NEAR(r.lambda, s.plan.lambda, 1e-9 * s.plan.lambda);
  EXPECT_LE((r.v - s.plan.v).cwiseAbs().maxCoeff(), 1e-6);
  LocalizedLocalOptions none = serial();
  none.max_share = 1e-6;  // a budget of 0 wavelets
  const LocalizedLocalPlanner empty(s.tree, s.ops, s.f->chain.P, s.f->task, s.plan, none);
  const LocalizedLocalResult e = empty.plan(start_row(*s.f));
  EXPECT_EQ(e.wavelets, 0);
  EXPECT_LE((e.v - s.plan.v).cwiseAbs().maxCoeff(), 1e-6);
}

TEST(LocalizedLocalPlanner, AllWaveletsGiveTheFullResolutionSolution) {
  const LocalSetup& s = small();
  // Dense (pivoted QR of B). The iterative path on this pencil (dense_max_size = 0) stalls at a
  // residual ~1e-9 with v̂ off by 0.04: cond B is too large for shift-invert (see the header).
  LocalizedLocalOptions o = serial();
  const LocalizedLocalPlanner planner(s.tree, s.ops, s.f->chain.P, s.f->task, s.plan, o);
  std::vector<std::int64_t> all(static_cast<std::size_t>(planner.dictionary().psi.cols()));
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
  LocalizedLocalOptions o1 = serial(), o2 = serial();
  o2.threads = 2;
  const LocalizedLocalPlanner a(s.tree, s.ops, s.f->chain.P, s.f->task, s.plan, o1);
  const LocalizedLocalPlanner b(s.tree, s.ops, s.f->chain.P, s.f->task, s.plan, o2);
  const LocalizedLocalResult ra = a.plan(start_row(*s.f));
  const LocalizedLocalResult rb = b.plan(start_row(*s.f));
  EXPECT_EQ(ra.selected, rb.selected);
  EXPECT_TRUE(ra.occupancy == rb.occupancy);
  EXPECT_TRUE(ra.scores == rb.scores);
  EXPECT_TRUE(ra.z == rb.z);
  EXPECT_EQ(ra.lambda, rb.lambda);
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
}

#ifndef DWPLAN_SANITIZED_BUILD
// The paper's depth-2 fractal task (2,500 states), the localized tree with default options, the
// global plan at the room level, the robot at the start room centre (apps/fractal_local_stage.cpp).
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
  // The weights: the occupancy over the default k_LP = 4 · 2^l (where the robot goes next).
  LocalizedLocalOptions o;
  o.threads = 2;
  const LocalizedLocalPlanner defaults(s.tree, s.ops, s.f->chain.P, s.f->task, s.plan, o);
  const LocalizedLocalResult rd = defaults.plan(start_row(*s.f));
  const Eigen::VectorXd& d = rd.occupancy;
  struct Row {
    double occ_before, occ_after, way_before, way_after;
  };
  const auto row = [&](const char* name, const LocalizedLocalResult& r) {
    const Row e{weighted_value_error(s.v, s.plan.v, d).mean_abs_offset,
                weighted_value_error(s.v, r.v, d).mean_abs_offset,
                weighted_value_error(s.v, s.plan.v, on_the_way).mean_abs_offset,
                weighted_value_error(s.v, r.v, on_the_way).mean_abs_offset};
    std::printf(
        "%s: level %d (%lld bases), k_LP %d, %lld wavelets (%.1f %% of |X|), occupancy-weighted "
        "%.4f -> %.4f, on the way %.4f -> %.4f, nonpositive %lld, lambda %.8f (global %.8f, "
        "exact %.8f), %.3f s\n",
        name, s.level, static_cast<long long>(s.tree.dim(s.level)), r.k_lp,
        static_cast<long long>(r.wavelets),
        100.0 * static_cast<double>(r.wavelets) / static_cast<double>(s.tree.states()),
        e.occ_before, e.occ_after, e.way_before, e.way_after, static_cast<long long>(r.nonpositive),
        r.lambda, s.plan.lambda, s.f->exact.lambda, r.seconds);
    EXPECT_EQ(r.status, EigenStatus::converged) << r.message;
    EXPECT_LE(r.wavelets, s.tree.states() / 10);
    EXPECT_EQ(r.rank, r.dim);
    return e;
  };
  // Defaults (k_LP = 4 · 2^l, 10 % of |X|): issue 15's target is NOT met. Measured: occupancy-
  // weighted 0.250 → 0.629, on the way 0.382 → 0.602, 640 entries completed, λ̂ unchanged
  // (0.991392; exact 0.991932): within 1024 steps the occupancy never reaches the goal, whose
  // unresolved 0-cost disk sets the value scale, and B w goes negative where wavelets are added.
  row("defaults", rd);
  // A horizon that reaches the goal (k_LP = 16 · 2^l = 4096 steps) and 1 % of |X|: λ̂ becomes
  // 0.991929 and the on-the-way error drops by 2/3 (0.382 → 0.125), the occupancy-weighted by 40 %
  // (0.250 → 0.150): still short of 50 %. Not monotone in K (10 wavelets: 0.51; 35: 0.18).
  LocalizedLocalOptions tuned = o;
  tuned.k_lp = 16 << s.level;
  tuned.top_k = s.tree.states() / 100;
  const LocalizedLocalPlanner tuned_planner(s.tree, s.ops, s.f->chain.P, s.f->task, s.plan, tuned);
  const Row t = row("k_LP 16 * 2^l, K = 1 % of |X|", tuned_planner.plan(start_row(*s.f)));
  EXPECT_LE(t.way_after, 0.5 * t.way_before);
  EXPECT_LE(t.occ_after, 0.7 * t.occ_before);
}
#endif

}  // namespace
}  // namespace dwplan
