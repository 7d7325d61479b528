// KDE and P assembly on the fractal scale family (issue 2, section 5): depths 2–6
// (2,500 … 1,562,500 states), 1 and 2 threads. Each iteration is a full build_markov_chain
// (moments, shared k-d tree, KDE, assembly, consistency report); the counters split the time.
//
// Counters: states, nnz_per_row (mean), nnz_row_median, bytes_P (CSR: nnz·(8+4) + (N+1)·4),
// peak_rss (VmHWM after resetting it before the build, so it includes the world and states),
// peak_over_P, kde_s (tree + KDE), assembly_s, kde_plus_assembly_s, moments_s,
// consistency_s, consistency figures (interior median mean error in std, median covariance
// error, median diffusion ratio), removed_by_obstacles.
//
// Also BM_Depth2Consistency/weights:{0,1}: the 2,500-state chain's consistency figures with and
// without importance weights (all and interior states: median, p95, max).
#include <benchmark/benchmark.h>

#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <memory>
#include <string>

#include "blas_context.hpp"  // records the loaded BLAS in the context
#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/world/fractal_world.hpp"

namespace {

using namespace dwplan;

const FractalWorld& fractal(int depth) {
  static std::map<int, std::unique_ptr<FractalWorld>> cache;
  auto& slot = cache[depth];
  if (!slot) {
    cache.clear();  // keep one world resident at a time (depth 6 is large)
    FractalOptions fo;
    fo.depth = depth;
    fo.seed = 1;
    auto& fresh = cache[depth];
    fresh = std::make_unique<FractalWorld>(make_fractal_world(fo));
    return *fresh;
  }
  return *slot;
}

double status_kib(const char* key) {
  std::ifstream in("/proc/self/status");
  std::string line;
  const std::size_t n = std::strlen(key);
  while (std::getline(in, line))
    if (line.compare(0, n, key) == 0) return std::stod(line.substr(n + 1));
  return -1;
}

void reset_peak_rss() {
  std::ofstream out("/proc/self/clear_refs");
  out << "5";  // resets VmHWM to the current RSS (Linux ≥ 4.0)
}

void BM_FractalChain(benchmark::State& state) {
  const int depth = static_cast<int>(state.range(0));
  const int threads = static_cast<int>(state.range(1));
  const FractalWorld& fw = fractal(depth);
  const SingleIntegrator dyn(2, 1.0);
  ChainOptions opt;  // h = 0.01, σ = 1, r = 3, importance weights on
  opt.threads = threads;
  ChainSummary s;
  double peak = 0, bytes_p = 0;
  double kde = 0, assembly = 0, moments = 0, consistency = 0;
  for (auto _ : state) {
    reset_peak_rss();
    MarkovChain chain = build_markov_chain(fw.states, dyn, &fw.world, opt);
    peak = status_kib("VmHWM:") * 1024.0;
    s = chain.summary;
    bytes_p = static_cast<double>(s.nnz) * (sizeof(double) + sizeof(int)) +
              static_cast<double>(s.states + 1) * sizeof(int);
    kde += s.kde_seconds;
    assembly += s.assembly_seconds;
    moments += s.moments_seconds;
    consistency += s.consistency_seconds;
    benchmark::DoNotOptimize(chain.P.valuePtr());
  }
  const double it = static_cast<double>(state.iterations());
  state.counters["states"] = static_cast<double>(s.states);
  state.counters["nnz_per_row"] = static_cast<double>(s.nnz) / static_cast<double>(s.states);
  state.counters["nnz_row_median"] = static_cast<double>(s.nnz_row_median);
  state.counters["bytes_P"] = bytes_p;
  state.counters["peak_rss"] = peak;
  state.counters["peak_over_P"] = peak / bytes_p;
  state.counters["kde_s"] = kde / it;
  state.counters["assembly_s"] = assembly / it;
  state.counters["kde_plus_assembly_s"] = (kde + assembly) / it;
  state.counters["moments_s"] = moments / it;
  state.counters["consistency_s"] = consistency / it;
  state.counters["mean_err_int_median"] = s.consistency.mean_error_interior.median;
  state.counters["cov_err_int_median"] = s.consistency.cov_error_interior.median;
  state.counters["diffusion_int_median"] = s.consistency.diffusion_ratio_interior.median;
  state.counters["removed_by_obstacles"] = static_cast<double>(s.removed_by_obstacles);
}

void fractal_args(benchmark::internal::Benchmark* b) {
  for (int depth = 2; depth <= 6; ++depth)
    for (int threads : {1, 2}) b->Args({depth, threads});
}
BENCHMARK(BM_FractalChain)
    ->Apply(fractal_args)
    ->ArgNames({"depth", "threads"})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(1);

void BM_Depth2Consistency(benchmark::State& state) {
  const FractalWorld& fw = fractal(2);
  const SingleIntegrator dyn(2, 1.0);
  ChainOptions opt;
  opt.importance_weights = state.range(0) != 0;
  ConsistencyReport c;
  for (auto _ : state) c = build_markov_chain(fw.states, dyn, &fw.world, opt).summary.consistency;
  auto put = [&](const std::string& name, const ErrorStats& e) {
    state.counters[name + "_med"] = e.median;
    state.counters[name + "_p95"] = e.p95;
    state.counters[name + "_max"] = e.max;
  };
  put("mean_all", c.mean_error_all);
  put("mean_int", c.mean_error_interior);
  put("cov_all", c.cov_error_all);
  put("cov_int", c.cov_error_interior);
  put("diff_all", c.diffusion_ratio_all);
  put("diff_int", c.diffusion_ratio_interior);
  state.counters["interior"] = static_cast<double>(c.mean_error_interior.count);
}
BENCHMARK(BM_Depth2Consistency)->Arg(0)->Arg(1)->ArgName("weights")->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
