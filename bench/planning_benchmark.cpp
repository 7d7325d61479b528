// Full-resolution Perron solvers vs the multiscale planner (Algorithm 2) on the fractal scale
// family (issue 4, "Benchmarks"). Depths from DWPLAN_BENCH_DEPTHS (default "2,3,4"); the world,
// chain and tree are built once per depth before timing (tree build reported by BM_TreeBuild).
// Depths above DWPLAN_BENCH_TREE_MAX_DEPTH (default: none) get no tree, hence only the
// full-resolution solvers: the tree is not affordable beyond depth 2 (docs/design.md), while the
// full-resolution side of the speed targets can still be measured there.
//
// BM_FullResolution/<depth>/<solver>: one solve of Q P to residual 1e-8 from the start 1.
// BM_Planner/<depth>/<level>: one task at output level l (compression M_l … M_J from the task's
//   Q, coarse-to-fine solves to residual 1e-8, unpacking ẑ_l) — everything that depends on q.
// Counters: rms_v, max_v (all states, best offset removed), rms_v_frac = rms_v / (max v − min v),
//   lambda_err = |λ̂−λ|/λ against shift-invert at 1e-12, iterations, matvecs, bases = |X_l|,
//   cold_matvecs (planner with cold starts at every level, only with DWPLAN_BENCH_COLD=1),
//   nonpositive, ok (1 = converged).
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "blas_context.hpp"  // records the loaded BLAS in the context
#include "dwplan/planning/multiscale_planner.hpp"
#include "dwplan/planning/planning_metrics.hpp"
#include "planning_fixture.hpp"

namespace {

using namespace dwplan;

std::map<int, std::unique_ptr<bench::FractalPlanning>>& fixtures() {
  static std::map<int, std::unique_ptr<bench::FractalPlanning>> f;
  return f;
}

constexpr double kTolerance = 1e-8;
// Note: benchmark::DoNotOptimize(some_double) (the "+m,r" asm constraint of libbenchmark 1.7 with
// GCC 12) was seen to zero the double in this program; we pass pointers instead.

void set_accuracy(benchmark::State& state, const bench::FractalPlanning& f, double lambda,
                  const Eigen::VectorXd& v_hat) {
  const Eigen::VectorXd v = value_from_desirability(f.reference.z);
  const ValueErrors e = value_errors(v, v_hat);
  state.counters["rms_v"] = e.rms;
  state.counters["max_v"] = e.max;
  state.counters["rms_v_frac"] = e.rms / (v.maxCoeff() - v.minCoeff());
  state.counters["lambda_err"] = eigenvalue_relative_error(f.reference.lambda, lambda);
}

void BM_FullResolution(benchmark::State& state, int depth, PerronSolver solver) {
  const bench::FractalPlanning& f = *fixtures().at(depth);
  QPOperator A(f.chain.P, f.weights, 0);
  EigenOptions eo;
  eo.tolerance = kTolerance;
  eo.max_iterations = solver == PerronSolver::power ? 2000000 : 100000;
  Eigen::VectorXd r;
  if (solver == PerronSolver::lanczos) {
    const ReversibilityCheck check = detect_reversibility(f.chain.P);
    if (!check.reversible) {
      state.SkipWithError(("chain not reversible: " + check.message).c_str());
      return;
    }
    r = check.r;
  }
  EigenResult res;
  for (auto _ : state) {
    res = solver == PerronSolver::lanczos ? lanczos_reversible(A, r, eo)
                                          : solve_perron(solver, A, eo);
    benchmark::DoNotOptimize(res.z.data());  // not the double: see below
  }
  state.counters["ok"] = res.ok() ? 1 : 0;
  state.counters["iterations"] = static_cast<double>(res.iterations);
  state.counters["matvecs"] = static_cast<double>(res.matvecs);
  state.counters["bases"] = static_cast<double>(f.chain.P.rows());
  state.counters["residual"] = res.residual;
  if (res.z.size() > 0 && res.z.minCoeff() > 0)
    set_accuracy(state, f, res.lambda, value_from_desirability(res.z));
  if (!res.ok()) state.SetLabel(std::string(to_string(res.status)) + ": " + res.message);
}

void BM_Planner(benchmark::State& state, int depth, int level) {
  const bench::FractalPlanning& f = *fixtures().at(depth);
  PlannerOptions po;
  po.level = level;
  po.tolerance = kTolerance;
  po.threads = 0;
  PlanResult plan;
  for (auto _ : state) {
    plan = plan_multiscale(f.tree, f.chain.P, f.task, po);
    benchmark::DoNotOptimize(plan.z.data());
  }
  std::int64_t iterations = 0;
  for (const PlannerLevel& lv : plan.levels) iterations += lv.iterations;
  state.counters["ok"] = plan.status == EigenStatus::converged ? 1 : 0;
  state.counters["iterations"] = static_cast<double>(iterations);
  state.counters["matvecs"] = static_cast<double>(plan.total_matvecs);
  state.counters["bases"] = static_cast<double>(f.tree.dim(level));
  state.counters["nonpositive"] = static_cast<double>(plan.nonpositive);
  state.counters["compress_s"] = plan.compress_seconds;
  state.counters["solve_s"] = plan.solve_seconds;
  set_accuracy(state, f, plan.lambda, plan.v);
  // Cold-start comparison (one extra run, outside the timing; DWPLAN_BENCH_COLD=1 — slow).
  if (const char* c = std::getenv("DWPLAN_BENCH_COLD"); c && std::string(c) == "1") {
    po.cold_start_reference = true;
    const PlanResult cold = plan_multiscale(f.tree, f.chain.P, f.task, po);
    state.counters["cold_matvecs"] = static_cast<double>(cold.total_cold_matvecs);
  }
  if (plan.status != EigenStatus::converged) state.SetLabel(plan.message);
}

void BM_TreeBuild(benchmark::State& state, int depth) {
  const bench::FractalPlanning& f = *fixtures().at(depth);
  for (auto _ : state) state.SetIterationTime(f.tree_seconds);
  state.counters["levels"] = f.tree.levels();
  state.counters["states"] = static_cast<double>(f.chain.P.rows());
  state.counters["coarsest_bases"] = static_cast<double>(f.tree.dim(f.tree.levels()));
  state.counters["chain_s"] = f.chain_seconds;
}

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  const char* env = std::getenv("DWPLAN_BENCH_DEPTHS");
  std::stringstream depths(env ? env : "2,3,4");
  const char* tree_env = std::getenv("DWPLAN_BENCH_TREE_MAX_DEPTH");
  const int tree_max_depth = tree_env ? std::stoi(tree_env) : 1000;
  std::string item;
  while (std::getline(depths, item, ',')) {
    const int depth = std::stoi(item);
    const bool with_tree = depth <= tree_max_depth;
    auto f = bench::make_fractal_planning(depth, 1e-6, 0, with_tree);
    std::fprintf(stderr,
                 "depth %d: %lld states, tree %.2f s, %d levels, reference %s lambda %.15g\n",
                 depth, static_cast<long long>(f->chain.P.rows()), f->tree_seconds,
                 f->tree.levels(), to_string(f->reference.status), f->reference.lambda);
    const int J = with_tree ? f->tree.levels() : -1;
    fixtures()[depth] = std::move(f);
    const std::string d = std::to_string(depth);
    if (with_tree)
      benchmark::RegisterBenchmark(("BM_TreeBuild/" + d).c_str(), BM_TreeBuild, depth)
          ->UseManualTime()
          ->Iterations(1)
          ->Unit(benchmark::kMillisecond);
    for (PerronSolver s :
         {PerronSolver::power, PerronSolver::arnoldi_spectra, PerronSolver::arnoldi_arpack,
          PerronSolver::lanczos, PerronSolver::shift_invert})
      benchmark::RegisterBenchmark(("BM_FullResolution/" + d + "/" + to_string(s)).c_str(),
                                   BM_FullResolution, depth, s)
          ->Unit(benchmark::kMillisecond)
          ->MinTime(0.2);
    for (int level = 0; level <= J; ++level)
      benchmark::RegisterBenchmark(("BM_Planner/" + d + "/" + std::to_string(level)).c_str(),
                                   BM_Planner, depth, level)
          ->Unit(benchmark::kMillisecond)
          ->MinTime(0.2);
  }
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
