// Kronecker-structured operators and planning (issue 6), Google Benchmark.
//
//  BM_KroneckerMatvec/N      Q (P̄ ⊗ P̃) x without the product, N = 200 or 1000 states per axis
//                            (40,000 / 1,000,000 states); counter rel_error vs the explicit one.
//  BM_ExplicitMatvec/N       the same with the explicit sparse product (QPOperator).
//  BM_FullResolution/S/E     the 40,000-state task (goal region + obstacles, non-separable) at
//                            full resolution, S = 0 power / 1 Arnoldi, E = 0 Kronecker operator /
//                            1 explicit sparse Q P.
//  BM_KroneckerMatvec3       one mat-vec of the three-factor (8·10^6-state) operator.
//  BM_KroneckerPlan/l/s/a    plan_kronecker at level l = 0, 2, 4: s = 0 Algorithm 2 from the
//                            coarsest level down to l, s = 1 level l alone (cold start);
//                            a = 0 power iteration, 1 Arnoldi on the iterative levels;
//                            counters |X_l|, λ error, v error vs the exact z.
//  BM_Completion/E/r         the Bellman completion of the level-4 plan of the 40,000-state task
//                            (kronecker_completion.hpp): E = 0 matrix-free (BiCGSTAB on the
//                            Kronecker operator), E = 1 UMFPACK on the explicit P̄ ⊗ P̃
//                            (desirability_policy.hpp; the product formed once, outside the
//                            timing); r = resolve_below in % (0: the entries below the floor
//                            only; 10: every entry below 0.1 max ẑ_4); counters |F|, BiCGSTAB
//                            iterations, v error vs the exact z.
//  BM_ThreeFactorSolve/S     the 8·10^6-state 3-D reduced model (x, y, z axes, 200 states each)
//                            at full resolution with the three-factor operator, S = 0 power /
//                            1 Arnoldi (ncv 10), tolerance 1e-8; peak RSS.
//  BM_ThreeFactorPlan/l/c    the same task by the multiscale planner (plan_kronecker, 3 factors,
//                            Arnoldi on the iterative levels, tolerance 1e-8) from the coarsest
//                            level down to l; c = 1 adds the matrix-free Bellman completion
//                            (kronecker_completion.hpp) with resolve_below 0.1 (the rule of
//                            `dwplan quadrotor --refine-below`). Counters |X_l|, the per-axis
//                            |X_l|, λ error and v error (RMS and max over the reachable states
//                            with z ≥ 1e-3 max) against the full-resolution solution (Arnoldi
//                            to 1e-10, computed once and cached, outside the timing), peak RSS.
//                            Per-axis dims per level (200 states, precision 4e-4): 200 200 158
//                            118 37 12 6 3 3 3 2 …, so |X_j| = 8·10^6, 8·10^6, 3.9·10^6,
//                            1.6·10^6, 50,653, 1,728, 216, 27 …: levels ≥ 5 have an explicit
//                            M_j (≤ 20,000), levels ≤ 4 are matrix-free through 8·10^6 values;
//                            the first call prints the table to stderr.
//                            Measured (2 threads, 2-core box shared with another job, load ≈ 3;
//                            one process per case): full resolution power 34 s (175 mat-vecs,
//                            446 MiB), Arnoldi 43 s (66, 1.42 GiB); plan level 6: 1.7 s, λ error
//                            2.4e-2, RMS v error 10.1; level 5: 2.2 s, 9.7e-3, 1.87; level 4:
//                            8.7 s (4.9 s on a quieter box), 1.2e-3, 2.65 (70,542 compared states
//                            floored); level 4 + completion: 18.4 s, 1.2e-3, 0.40 (2.99·10^6
//                            states re-solved, 1.15 GiB); level 3: 54 s, 2.6e-5, 0.65.
// Peak RSS: peak_rss_MiB is the process's (getrusage ru_maxrss, monotone), case_peak_rss_MiB the
// peak since the case started (VmHWM after a reset; it includes the cached task and reference,
// ≈ 140 MB). Run one benchmark per process, e.g.
//   for f in BM_ThreeFactorSolve/0/ BM_ThreeFactorSolve/1/ BM_ThreeFactorPlan/4/0/ …; do
//     DWPLAN_THREADS=2 build/kron/bench/kronecker_benchmark --benchmark_filter=$f; done
//
// Grids: 200 states = 20 positions × 10 velocities on [−2, 2] m × [−1, 1] m/s (reduced_quadrotor
// defaults). 1000 states = 100 × 10 on [−10, 10] m × [−1, 1] m/s with Mahalanobis radius 2, so
// the explicit 10^6-state product (≈ 5·10^7 entries) fits in memory for the comparison.
// Run with --benchmark_filter=... and DWPLAN_THREADS (default 2).
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "blas_context.hpp"  // records the loaded BLAS in the context
#include "dwplan/error.hpp"
#include "dwplan/planning/desirability_policy.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "dwplan/quadrotor/kronecker.hpp"
#include "dwplan/quadrotor/kronecker_completion.hpp"
#include "dwplan/quadrotor/kronecker_planner.hpp"
#include "dwplan/quadrotor/reduced_quadrotor.hpp"
#include "dwplan/tree/tree_io.hpp"

namespace dwplan {
namespace {

int threads() {
  const char* t = std::getenv("DWPLAN_THREADS");
  return t ? std::atoi(t) : 2;
}

double peak_rss_mib() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;  // ru_maxrss is in KiB on Linux
}

// The peak RSS since the last reset_peak_rss() (VmHWM of /proc/self/status after writing "5" to
// /proc/self/clear_refs, Linux ≥ 4.0); −1 when unavailable. It includes what was already
// resident at the reset (the cached task and reference).
void reset_peak_rss() {
  if (std::FILE* f = std::fopen("/proc/self/clear_refs", "w")) {
    std::fputs("5", f);
    std::fclose(f);
  }
}
double case_peak_rss_mib() {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("VmHWM:", 0) == 0) return std::atof(line.c_str() + 6) / 1024.0;  // kB
  return -1;
}

ReducedAxisOptions axis_options(int states) {
  ReducedAxisOptions o;
  o.chain.threads = threads();
  o.tree.threads = threads();
  if (states == 1000) {
    o.positions = 100;
    o.position_half_width = 10.0;
    o.chain.mahalanobis_radius = 2.0;
  }
  return o;
}

const ReducedAxis& axis(QuadrotorAxis a, int states) {
  static std::map<std::pair<int, int>, std::unique_ptr<ReducedAxis>> cache;
  auto& slot = cache[{static_cast<int>(a), states}];
  if (!slot) slot = std::make_unique<ReducedAxis>(build_reduced_axis(a, axis_options(states)));
  return *slot;
}

// The 40,000-state task: goal disc at (1.2, 1.2) (cost 0.5), two disc obstacles (cost +20),
// elsewhere 1, plus 0.3 |v|². Not separable.
Task planar_task() {
  const StateSet s = kronecker_states(
      {axis(QuadrotorAxis::x, 200).chain.states, axis(QuadrotorAxis::y, 200).chain.states});
  Task task;
  task.h = ReducedAxisOptions::default_chain().h;
  task.q.resize(s.rows());
  for (Eigen::Index n = 0; n < s.rows(); ++n) {
    const double x = s(n, 0), y = s(n, 2);
    const bool goal = (x - 1.2) * (x - 1.2) + (y - 1.2) * (y - 1.2) < 0.3 * 0.3;
    const bool obstacle =
        x * x + y * y < 0.6 * 0.6 || (x + 1.0) * (x + 1.0) + (y - 1.0) * (y - 1.0) < 0.4 * 0.4;
    task.q[n] = (goal ? 0.5 : 1.0) + (obstacle ? 20.0 : 0.0) +
                0.3 * (s(n, 1) * s(n, 1) + s(n, 3) * s(n, 3));
  }
  return task;
}

struct Reference {
  Task task;
  EigenResult exact;
  // States with an incoming transition in both axes. The others (per axis (−2, +1 m/s) and
  // (2, −1 m/s): at the wall, moving inward at full speed) are never a successor, so Φ_j (j ≥ 2,
  // spans of T^{2^j} = (Pᵀ)^{2^j}) vanishes there and the optimal control never reads z there.
  std::vector<char> reachable;
};

const Reference& reference() {
  static const Reference ref = [] {
    Reference r;
    r.task = planar_task();
    const KroneckerOperator op({KroneckerFactor(axis(QuadrotorAxis::x, 200).chain.P),
                                KroneckerFactor(axis(QuadrotorAxis::y, 200).chain.P)},
                               r.task.weights(), threads());
    EigenOptions eo;
    eo.tolerance = 1e-13;
    r.exact = arnoldi_spectra(op, eo);
    auto incoming = [](const TransitionMatrix& P) {
      Eigen::VectorXd in = Eigen::VectorXd::Zero(P.cols());
      for (Eigen::Index n = 0; n < P.rows(); ++n)
        for (TransitionMatrix::InnerIterator it(P, n); it; ++it) in[it.col()] += it.value();
      return in;
    };
    const Eigen::VectorXd ix = incoming(axis(QuadrotorAxis::x, 200).chain.P);
    const Eigen::VectorXd iy = incoming(axis(QuadrotorAxis::y, 200).chain.P);
    r.reachable.resize(40000);
    for (int i = 0; i < 200; ++i)
      for (int k = 0; k < 200; ++k) r.reachable[i * 200 + k] = ix[i] > 0 && iy[k] > 0;
    return r;
  }();
  return ref;
}

// v error over the states that matter: reachable, with z ≥ 1e-3 max (v within 6.9 of the best
// state).
void accuracy_counters(benchmark::State& state, double lambda, const Eigen::VectorXd& z) {
  const Reference& ref = reference();
  double sum = 0, worst = 0, sum_kept = 0;
  std::int64_t count = 0, floored = 0;
  for (Eigen::Index n = 0; n < z.size(); ++n) {
    if (ref.exact.z[n] < 1e-3 || !ref.reachable[n]) continue;
    const double e = std::abs(std::log(std::max(z[n], 1e-300)) - std::log(ref.exact.z[n]));
    sum += e * e;
    worst = std::max(worst, e);
    ++count;
    if (z[n] <= 1e-11) {
      ++floored;  // ẑ ≤ 0 raised to the floor (e.g. where Φ_j vanishes)
    } else {
      sum_kept += e * e;
    }
  }
  state.counters["floored_relevant"] = static_cast<double>(floored);
  state.counters["rms_v_err_unfloored"] =
      count > floored ? std::sqrt(sum_kept / (count - floored)) : 0;
  state.counters["lambda_rel_error"] = std::abs(lambda / ref.exact.lambda - 1.0);
  state.counters["rms_v_err"] = count ? std::sqrt(sum / count) : 0;
  state.counters["max_v_err"] = worst;
  state.counters["states_compared"] = static_cast<double>(count);
}

void BM_KroneckerMatvec(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const ReducedAxis& a = axis(QuadrotorAxis::x, n);
  const ReducedAxis& b = axis(QuadrotorAxis::y, n);
  const std::int64_t N = static_cast<std::int64_t>(n) * n;
  const Eigen::VectorXd w = Eigen::VectorXd::Constant(N, 0.9);
  const KroneckerOperator op({KroneckerFactor(a.chain.P), KroneckerFactor(b.chain.P)}, w,
                             threads());
  Eigen::VectorXd x = Eigen::VectorXd::LinSpaced(N, 0.5, 1.5), y(N);
  for (auto _ : state) {
    op.perform_op(x.data(), y.data());
    benchmark::DoNotOptimize(y.data());
  }
  // Accuracy against the explicit product on a subset of rows.
  const TransitionMatrix K = kronecker_matrix(op.factors());
  const Eigen::VectorXd y_ref = w.asDiagonal() * (K * x);
  state.counters["rel_error"] = (y - y_ref).norm() / y_ref.norm();
  state.counters["states"] = static_cast<double>(N);
  state.counters["factor_nnz"] = static_cast<double>(a.chain.P.nonZeros());
  state.counters["explicit_nnz"] = static_cast<double>(K.nonZeros());
  state.counters["peak_rss_MiB"] = peak_rss_mib();
}
BENCHMARK(BM_KroneckerMatvec)->Arg(200)->Arg(1000)->Unit(benchmark::kMillisecond);

// One mat-vec with the three-factor operator of the 8·10^6-state model (uniform weights).
void BM_KroneckerMatvec3(benchmark::State& state) {
  const ReducedAxis& a = axis(QuadrotorAxis::x, 200);
  const ReducedAxis& b = axis(QuadrotorAxis::y, 200);
  const ReducedAxis& c = axis(QuadrotorAxis::z, 200);
  const std::int64_t N = 200 * 200 * 200;
  const KroneckerOperator op(
      {KroneckerFactor(a.chain.P), KroneckerFactor(b.chain.P), KroneckerFactor(c.chain.P)},
      Eigen::VectorXd::Constant(N, 0.9), threads());
  Eigen::VectorXd x = Eigen::VectorXd::LinSpaced(N, 0.5, 1.5), y(N);
  for (auto _ : state) {
    op.perform_op(x.data(), y.data());
    benchmark::DoNotOptimize(y.data());
  }
  state.counters["states"] = static_cast<double>(N);
  state.counters["peak_rss_MiB"] = peak_rss_mib();
}
BENCHMARK(BM_KroneckerMatvec3)->Unit(benchmark::kMillisecond);

void BM_ExplicitMatvec(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const ReducedAxis& a = axis(QuadrotorAxis::x, n);
  const ReducedAxis& b = axis(QuadrotorAxis::y, n);
  const std::int64_t N = static_cast<std::int64_t>(n) * n;
  const Eigen::VectorXd w = Eigen::VectorXd::Constant(N, 0.9);
  const TransitionMatrix K =
      kronecker_matrix({KroneckerFactor(a.chain.P), KroneckerFactor(b.chain.P)});
  const QPOperator op(K, w, threads());
  Eigen::VectorXd x = Eigen::VectorXd::LinSpaced(N, 0.5, 1.5), y(N);
  for (auto _ : state) {
    op.perform_op(x.data(), y.data());
    benchmark::DoNotOptimize(y.data());
  }
  state.counters["states"] = static_cast<double>(N);
  state.counters["explicit_nnz"] = static_cast<double>(K.nonZeros());
  state.counters["peak_rss_MiB"] = peak_rss_mib();
}
BENCHMARK(BM_ExplicitMatvec)->Arg(200)->Arg(1000)->Unit(benchmark::kMillisecond);

void BM_FullResolution(benchmark::State& state) {
  const bool arnoldi = state.range(0) == 1;
  const bool explicit_product = state.range(1) == 1;
  const Reference& ref = reference();
  const ReducedAxis& a = axis(QuadrotorAxis::x, 200);
  const ReducedAxis& b = axis(QuadrotorAxis::y, 200);
  const Eigen::VectorXd w = ref.task.weights();
  TransitionMatrix K;
  std::unique_ptr<LinearOperator> op;
  if (explicit_product) {
    K = kronecker_matrix({KroneckerFactor(a.chain.P), KroneckerFactor(b.chain.P)});
    op = std::make_unique<QPOperator>(K, w, threads());
  } else {
    op = std::make_unique<KroneckerOperator>(
        std::vector<KroneckerFactor>{KroneckerFactor(a.chain.P), KroneckerFactor(b.chain.P)}, w,
        threads());
  }
  EigenOptions eo;
  eo.tolerance = 1e-8;  // the planner's default per-level tolerance
  EigenResult r;
  for (auto _ : state) {
    r = arnoldi ? arnoldi_spectra(*op, eo) : power_iteration(*op, eo);
    benchmark::DoNotOptimize(r.z.data());
  }
  state.SetLabel(std::string(arnoldi ? "arnoldi" : "power") +
                 (explicit_product ? "/explicit" : "/kronecker") + " " + to_string(r.status));
  accuracy_counters(state, r.lambda, r.z);
  state.counters["matvecs"] = static_cast<double>(r.matvecs);
  state.counters["dim"] = static_cast<double>(op->rows());
}
BENCHMARK(BM_FullResolution)
    ->Args({0, 0})
    ->Args({1, 0})
    ->Args({0, 1})
    ->Args({1, 1})
    ->Unit(benchmark::kMillisecond);

void BM_KroneckerPlan(benchmark::State& state) {
  const int level = static_cast<int>(state.range(0));
  const bool single = state.range(1) == 1;  // solve level l only (coarsest = l, cold start)
  const Reference& ref = reference();
  const ReducedAxis& a = axis(QuadrotorAxis::x, 200);
  const ReducedAxis& b = axis(QuadrotorAxis::y, 200);
  KroneckerPlannerOptions po;
  po.level = level;
  if (single) po.coarsest = level;
  if (state.range(2) == 1) po.solver = LevelSolver::arnoldi;
  po.threads = threads();
  PlanResult p;
  for (auto _ : state) {
    p = plan_kronecker(a.chain.P, a.tree, b.chain.P, b.tree, ref.task, po);
    benchmark::DoNotOptimize(p.z.data());
  }
  state.SetLabel(to_string(p.status));
  accuracy_counters(state, p.lambda, p.z);
  state.counters["dim"] = static_cast<double>(p.levels[0].dim);
  state.counters["axis_dim"] = static_cast<double>(a.tree.dim(level));
  state.counters["compress_s"] = p.compress_seconds;
  state.counters["solve_s"] = p.solve_seconds;
  state.counters["matvecs"] = static_cast<double>(p.total_matvecs);
  state.counters["coarsest"] = p.coarsest;
}
BENCHMARK(BM_KroneckerPlan)
    ->Args({0, 0, 0})
    ->Args({2, 0, 0})
    ->Args({4, 0, 0})
    ->Args({0, 1, 0})
    ->Args({2, 1, 0})
    ->Args({4, 1, 0})
    ->Args({0, 0, 1})
    ->Args({2, 0, 1})
    ->Args({4, 0, 1})
    ->Unit(benchmark::kMillisecond);

void BM_Completion(benchmark::State& state) {
  const bool explicit_product = state.range(0) == 1;
  const double below = static_cast<double>(state.range(1)) / 100.0;
  const Reference& ref = reference();
  const ReducedAxis& a = axis(QuadrotorAxis::x, 200);
  const ReducedAxis& b = axis(QuadrotorAxis::y, 200);
  static const std::vector<KroneckerFactor> factors = {KroneckerFactor(a.chain.P),
                                                       KroneckerFactor(b.chain.P)};
  static const PlanResult plan = [&] {
    KroneckerPlannerOptions po;
    po.level = 4;
    po.threads = threads();
    return plan_kronecker(a.chain.P, a.tree, b.chain.P, b.tree, ref.task, po);
  }();
  static const Eigen::VectorXd raw =
      kronecker_apply(kronecker_basis(a.tree, b.tree, 4), plan.levels.front().w, threads());
  KroneckerCompletionOptions co;
  co.threads = threads();
  co.resolve_below = below;
  FlooredDesirability d;
  std::int64_t solved = 0, iterations = 0;
  if (explicit_product) {
    static const TransitionMatrix P = kronecker_matrix(factors);
    // The same F as the matrix-free run: below max(floor, r) after the sign fix and scaling.
    const Eigen::VectorXd zn = (raw.sum() < 0 ? Eigen::VectorXd(-raw) : raw) /
                               (raw.sum() < 0 ? -raw.minCoeff() : raw.maxCoeff());
    std::vector<char> region(static_cast<std::size_t>(zn.size()), 0);
    for (Eigen::Index n = 0; n < zn.size(); ++n)
      region[static_cast<std::size_t>(n)] = zn[n] < std::max(co.z_floor, below);
    for (auto _ : state) {
      d = complete_desirability_on(P, ref.task.weights(), plan.lambda, raw, region, co.z_floor);
      benchmark::DoNotOptimize(d.z.data());
    }
    solved = d.completed + d.floored;
  } else {
    KroneckerCompletion k;
    for (auto _ : state) {
      k = complete_desirability_kronecker(factors, ref.task.weights(), plan.lambda, raw, {}, co);
      benchmark::DoNotOptimize(k.desirability.z.data());
    }
    d = k.desirability;
    solved = k.solved;
    iterations = k.iterations;
    state.SetLabel(to_string(k.status));
    state.counters["residual"] = k.residual;
  }
  accuracy_counters(state, plan.lambda, d.z);
  state.counters["solved"] = static_cast<double>(solved);
  state.counters["iterations"] = static_cast<double>(iterations);
  state.counters["floored"] = static_cast<double>(d.floored);
}
BENCHMARK(BM_Completion)
    ->Args({0, 0})
    ->Args({1, 0})
    ->Args({0, 10})
    ->Args({1, 10})
    ->Unit(benchmark::kMillisecond);

// The 3-D reduced model: (x, v_x) ⊗ (y, v_y) ⊗ (z, v_z), 8·10^6 states. Cost: goal ball at
// (1.2, 1.2, 0.5) (0.5), a ball obstacle at the origin and the floor z < −1.5 (+20), elsewhere
// 1, plus 0.3 |v|². Built once (64 MB) and shared by the solve and plan benchmarks.
const Task& three_factor_task() {
  static const Task task = [] {
    const ReducedAxis& ax = axis(QuadrotorAxis::x, 200);
    const ReducedAxis& ay = axis(QuadrotorAxis::y, 200);
    const ReducedAxis& az = axis(QuadrotorAxis::z, 200);
    const std::int64_t n = 200, N = n * n * n;
    Task t;
    t.h = ReducedAxisOptions::default_chain().h;
    t.q.resize(N);
    const StateSet& sx = ax.chain.states;
    for (std::int64_t i = 0; i < n; ++i)
      for (std::int64_t k = 0; k < n; ++k)
        for (std::int64_t m = 0; m < n; ++m) {
          const double x = sx(i, 0), y = ay.chain.states(k, 0), z = az.chain.states(m, 0);
          const double v2 = sx(i, 1) * sx(i, 1) + ay.chain.states(k, 1) * ay.chain.states(k, 1) +
                            az.chain.states(m, 1) * az.chain.states(m, 1);
          const bool goal =
              (x - 1.2) * (x - 1.2) + (y - 1.2) * (y - 1.2) + (z - 0.5) * (z - 0.5) < 0.4 * 0.4;
          const bool obstacle = x * x + y * y + z * z < 0.6 * 0.6 || z < -1.5;
          t.q[(i * n + k) * n + m] = (goal ? 0.5 : 1.0) + (obstacle ? 20.0 : 0.0) + 0.3 * v2;
        }
    return t;
  }();
  return task;
}

std::vector<KroneckerFactor> three_factor_chain() {
  return {KroneckerFactor(axis(QuadrotorAxis::x, 200).chain.P),
          KroneckerFactor(axis(QuadrotorAxis::y, 200).chain.P),
          KroneckerFactor(axis(QuadrotorAxis::z, 200).chain.P)};
}

// Prints the per-axis and product dims per level once (which levels fit the explicit limit).
void print_three_factor_levels() {
  static const bool printed = [] {
    const ReducedAxis* axes[3] = {&axis(QuadrotorAxis::x, 200), &axis(QuadrotorAxis::y, 200),
                                  &axis(QuadrotorAxis::z, 200)};
    const int levels =
        std::min({axes[0]->tree.levels(), axes[1]->tree.levels(), axes[2]->tree.levels()});
    std::fprintf(stderr, "three-factor levels (x, y, z dims -> |X_j|):\n");
    for (int j = 0; j <= levels; ++j) {
      std::int64_t prod = 1;
      for (const ReducedAxis* a : axes) prod *= a->tree.dim(j);
      std::fprintf(stderr, "  j=%2d  %3lld %3lld %3lld -> %lld%s\n", j,
                   static_cast<long long>(axes[0]->tree.dim(j)),
                   static_cast<long long>(axes[1]->tree.dim(j)),
                   static_cast<long long>(axes[2]->tree.dim(j)), static_cast<long long>(prod),
                   prod <= 20000 ? "  (explicit M_j)" : "  (matrix-free)");
    }
    return true;
  }();
  (void)printed;
}

// The full-resolution reference of the 8·10^6-state task (Arnoldi to 1e-10, computed once), with
// the states whose v errors are compared: reachable in all three axes (see Reference) with
// z ≥ 1e-3 max.
struct ThreeFactorReference {
  double lambda = 0;
  Eigen::VectorXd z;
  std::vector<char> compared;
  double seconds = 0;
};

// The reference z is cached in a file (DWPLAN_BENCH_CACHE, default
// ./kronecker_benchmark_3d_reference.bin: a key, λ, seconds, then the 8·10^6 values), so that
// later processes (one benchmark per process, for its peak RSS) do not solve again. The key
// hashes the three chains' fingerprints and the task's weights: a cache from another chain or
// cost, or a file of the wrong size, is ignored and rewritten (temporary file + rename).
const ThreeFactorReference& three_factor_reference() {
  static const ThreeFactorReference ref = [] {
    ThreeFactorReference r;
    const char* env = std::getenv("DWPLAN_BENCH_CACHE");
    const std::string path = env ? env : "kronecker_benchmark_3d_reference.bin";
    const std::int64_t N = 200 * 200 * 200;
    const Eigen::VectorXd weights = three_factor_task().weights();
    std::uint64_t key = 1469598103934665603ULL;  // FNV-1a over the fingerprints and the weights
    auto mix = [&key](const void* data, std::size_t bytes) {
      const auto* b = static_cast<const unsigned char*>(data);
      for (std::size_t i = 0; i < bytes; ++i) key = (key ^ b[i]) * 1099511628211ULL;
    };
    for (QuadrotorAxis a : {QuadrotorAxis::x, QuadrotorAxis::y, QuadrotorAxis::z}) {
      const std::uint64_t fp = chain_fingerprint(axis(a, 200).chain.P);
      mix(&fp, sizeof(fp));
    }
    mix(weights.data(), sizeof(double) * static_cast<std::size_t>(weights.size()));
    const std::streamoff expected_bytes =
        static_cast<std::streamoff>(sizeof(key) + 2 * sizeof(double) + sizeof(double) * N);
    bool loaded = false;
    if (std::ifstream in{path, std::ios::binary | std::ios::ate}) {
      std::uint64_t stored = 0;
      const bool sized = in.tellg() == expected_bytes;
      in.seekg(0);
      in.read(reinterpret_cast<char*>(&stored), sizeof(stored));
      r.z.resize(N);
      in.read(reinterpret_cast<char*>(&r.lambda), sizeof(double));
      in.read(reinterpret_cast<char*>(&r.seconds), sizeof(double));
      in.read(reinterpret_cast<char*>(r.z.data()),
              static_cast<std::streamsize>(sizeof(double) * N));
      loaded = sized && stored == key && static_cast<bool>(in) && r.z.allFinite() && r.lambda > 0;
      if (!loaded) std::fprintf(stderr, "%s: stale or damaged, solving again\n", path.c_str());
    }
    if (!loaded) {
      const KroneckerOperator op(three_factor_chain(), weights, threads());
      EigenOptions eo;
      eo.tolerance = 1e-10;
      eo.krylov_dimension = 10;
      EigenResult e = arnoldi_spectra(op, eo);
      DWPLAN_DEMAND(e.ok(), "three-factor reference: " << e.message);
      r.lambda = e.lambda;
      r.seconds = e.seconds;
      r.z = std::move(e.z);
      r.z /= r.z.maxCoeff();
      const std::string temporary = path + ".partial";
      bool written = false;
      {
        std::ofstream out(temporary, std::ios::binary | std::ios::trunc);
        out.write(reinterpret_cast<const char*>(&key), sizeof(key));
        out.write(reinterpret_cast<const char*>(&r.lambda), sizeof(double));
        out.write(reinterpret_cast<const char*>(&r.seconds), sizeof(double));
        out.write(reinterpret_cast<const char*>(r.z.data()),
                  static_cast<std::streamsize>(sizeof(double) * N));
        out.flush();
        written = static_cast<bool>(out);
      }
      if (!written || std::rename(temporary.c_str(), path.c_str()) != 0) {
        std::fprintf(stderr, "%s: cannot write the cache (continuing without)\n", path.c_str());
        std::remove(temporary.c_str());
      }
    }
    auto incoming = [](const TransitionMatrix& P) {
      std::vector<char> in(static_cast<std::size_t>(P.cols()), 0);
      for (Eigen::Index n = 0; n < P.rows(); ++n)
        for (TransitionMatrix::InnerIterator it(P, n); it; ++it)
          if (it.value() > 0) in[static_cast<std::size_t>(it.col())] = 1;
      return in;
    };
    const std::vector<char> ix = incoming(axis(QuadrotorAxis::x, 200).chain.P);
    const std::vector<char> iy = incoming(axis(QuadrotorAxis::y, 200).chain.P);
    const std::vector<char> iz = incoming(axis(QuadrotorAxis::z, 200).chain.P);
    r.compared.assign(static_cast<std::size_t>(r.z.size()), 0);
    for (std::size_t i = 0; i < 200; ++i)
      for (std::size_t k = 0; k < 200; ++k)
        for (std::size_t m = 0; m < 200; ++m) {
          const std::size_t n = (i * 200 + k) * 200 + m;
          r.compared[n] = ix[i] && iy[k] && iz[m] && r.z[static_cast<Eigen::Index>(n)] >= 1e-3;
        }
    return r;
  }();
  return ref;
}

void three_factor_accuracy(benchmark::State& state, double lambda, const Eigen::VectorXd& z) {
  const ThreeFactorReference& ref = three_factor_reference();
  double sum = 0, worst = 0;
  std::int64_t count = 0, floored = 0;
  const double zmax = z.maxCoeff();
  for (Eigen::Index n = 0; n < z.size(); ++n) {
    if (!ref.compared[static_cast<std::size_t>(n)]) continue;
    const double e = std::abs(std::log(std::max(z[n] / zmax, 1e-300)) - std::log(ref.z[n]));
    sum += e * e;
    worst = std::max(worst, e);
    ++count;
    if (z[n] <= 1e-11 * zmax) ++floored;
  }
  state.counters["lambda_rel_error"] = std::abs(lambda / ref.lambda - 1.0);
  state.counters["rms_v_err"] = count ? std::sqrt(sum / count) : 0;
  state.counters["max_v_err"] = worst;
  state.counters["states_compared"] = static_cast<double>(count);
  state.counters["floored_relevant"] = static_cast<double>(floored);
}

void BM_ThreeFactorSolve(benchmark::State& state) {
  const bool arnoldi = state.range(0) == 1;
  print_three_factor_levels();
  const KroneckerOperator op(three_factor_chain(), three_factor_task().weights(), threads());
  EigenOptions eo;
  eo.tolerance = 1e-8;
  eo.krylov_dimension = 10;  // 10 basis vectors of 64 MB
  EigenResult r;
  reset_peak_rss();
  for (auto _ : state) {
    r = arnoldi ? arnoldi_spectra(op, eo) : power_iteration(op, eo);
    benchmark::DoNotOptimize(r.z.data());
  }
  state.SetLabel(std::string(arnoldi ? "arnoldi" : "power") + " " + to_string(r.status));
  state.counters["states"] = static_cast<double>(op.rows());
  state.counters["lambda"] = r.lambda;
  state.counters["residual"] = r.residual;
  state.counters["matvecs"] = static_cast<double>(r.matvecs);
  state.counters["solve_s"] = r.seconds;
  state.counters["case_peak_rss_MiB"] = case_peak_rss_mib();
  state.counters["peak_rss_MiB"] = peak_rss_mib();
  if (r.ok()) {
    const double zmax = r.z.maxCoeff();
    r.z /= zmax;
    three_factor_accuracy(state, r.lambda, r.z);
  }
}
BENCHMARK(BM_ThreeFactorSolve)->Arg(0)->Arg(1)->Iterations(1)->Unit(benchmark::kSecond);

void BM_ThreeFactorPlan(benchmark::State& state) {
  const int level = static_cast<int>(state.range(0));
  const bool complete = state.range(1) == 1;
  print_three_factor_levels();
  const ReducedAxis& ax = axis(QuadrotorAxis::x, 200);
  const ReducedAxis& ay = axis(QuadrotorAxis::y, 200);
  const ReducedAxis& az = axis(QuadrotorAxis::z, 200);
  const Task& task = three_factor_task();
  three_factor_reference();  // outside the timing
  KroneckerPlannerOptions po;
  po.level = level;
  po.solver = LevelSolver::arnoldi;
  po.tolerance = 1e-8;
  po.threads = threads();
  KroneckerCompletionOptions co;
  co.threads = threads();
  co.resolve_below = 0.1;
  PlanResult p;
  KroneckerCompletion k;
  double plan_s = 0, completion_s = 0;
  reset_peak_rss();
  for (auto _ : state) {
    p = plan_kronecker({{ax.chain.P, ax.tree}, {ay.chain.P, ay.tree}, {az.chain.P, az.tree}}, task,
                       po);
    plan_s = p.seconds;
    if (complete) {
      const Eigen::VectorXd raw = kronecker_apply(
          kronecker_basis({ax.tree, ay.tree, az.tree}, level), p.levels.front().w, threads());
      p.z.resize(0);
      p.v.resize(0);
      k = complete_desirability_kronecker(three_factor_chain(), task.weights(), p.lambda, raw, {},
                                          co);
      completion_s = k.seconds;
      benchmark::DoNotOptimize(k.desirability.z.data());
    }
    benchmark::DoNotOptimize(p.z.data());
  }
  state.SetLabel(std::string(to_string(p.status)) + (complete ? " +completion " : "") +
                 (complete ? to_string(k.status) : ""));
  three_factor_accuracy(state, p.lambda, complete ? k.desirability.z : p.z);
  state.counters["dim"] = static_cast<double>(p.levels.front().dim);
  state.counters["axis_dim"] = static_cast<double>(ax.tree.dim(level));
  state.counters["coarsest"] = p.coarsest;
  state.counters["plan_s"] = plan_s;
  state.counters["compress_s"] = p.compress_seconds;
  state.counters["solve_s"] = p.solve_seconds;
  state.counters["unpack_s"] = p.unpack_seconds;
  state.counters["matvecs"] = static_cast<double>(p.total_matvecs);
  state.counters["level_l_matvecs"] = static_cast<double>(p.levels.front().matvecs);
  if (complete) {
    state.counters["completion_s"] = completion_s;
    state.counters["completion_solved"] = static_cast<double>(k.solved);
    state.counters["completion_iterations"] = static_cast<double>(k.iterations);
    state.counters["completion_residual"] = k.residual;
  }
  state.counters["full_arnoldi_1e-10_s"] = three_factor_reference().seconds;
  state.counters["case_peak_rss_MiB"] = case_peak_rss_mib();
  state.counters["peak_rss_MiB"] = peak_rss_mib();
}
BENCHMARK(BM_ThreeFactorPlan)
    ->Args({6, 0})
    ->Args({5, 0})
    ->Args({4, 0})
    ->Args({4, 1})
    ->Args({3, 0})
    ->Iterations(1)
    ->Unit(benchmark::kSecond);

}  // namespace
}  // namespace dwplan

BENCHMARK_MAIN();
