// World queries on the fractal scale family (depths 2, 4, 6): the collision tests the chain
// builder calls once per candidate transition, and the world generator itself.
//
// BM_SegmentFree/depth: segments from each state (in storage order, as the chain builder visits
// them) to a Gaussian step of std 0.1 (h = 0.01, σ = 1) truncated at 0.3. Counters: free_fraction
// (share of segments reported free), ns_per_call.
// BM_IsFree/depth: the step's end points. BM_Clearance/depth: the states.
// BM_MakeFractalWorld/depth: generation (walls, grid, 100 stratified samples per room).
#include <benchmark/benchmark.h>

#include <memory>
#include <random>
#include <vector>

#include "blas_context.hpp"  // records the loaded BLAS in the context
#include "dwplan/world/fractal_world.hpp"

namespace {

using namespace dwplan;

struct Workload {
  FractalWorld fw;
  std::vector<double> ends;  // 2 per state
};

const Workload& workload(int depth) {
  static std::unique_ptr<Workload> cached;
  static int cached_depth = -1;
  if (cached_depth != depth) {
    cached.reset();
    FractalOptions o;
    o.depth = depth;
    auto w = std::make_unique<Workload>(Workload{make_fractal_world(o), {}});
    std::mt19937_64 rng(7);
    std::normal_distribution<double> step(0.0, 0.1);
    const Eigen::Index n = w->fw.states.rows();
    w->ends.resize(2 * n);
    for (Eigen::Index k = 0; k < n; ++k) {
      double dx, dy;
      do {
        dx = step(rng);
        dy = step(rng);
      } while (dx * dx + dy * dy > 0.09);
      w->ends[2 * k] = w->fw.states(k, 0) + dx;
      w->ends[2 * k + 1] = w->fw.states(k, 1) + dy;
    }
    cached = std::move(w);
    cached_depth = depth;
  }
  return *cached;
}

void BM_SegmentFree(benchmark::State& state) {
  const Workload& w = workload(static_cast<int>(state.range(0)));
  const Eigen::Index n = w.fw.states.rows();
  std::int64_t calls = 0, free = 0;
  for (auto _ : state) {
    for (Eigen::Index k = 0; k < n; ++k) {
      free += w.fw.world.segment_free(&w.fw.states(k, 0), &w.ends[2 * k]);
    }
    calls += n;
  }
  state.counters["free_fraction"] = double(free) / double(calls);
  state.counters["ns_per_call"] = benchmark::Counter(
      double(calls) * 1e-9, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.SetItemsProcessed(calls);
}

void BM_IsFree(benchmark::State& state) {
  const Workload& w = workload(static_cast<int>(state.range(0)));
  const Eigen::Index n = w.fw.states.rows();
  std::int64_t calls = 0, free = 0;
  for (auto _ : state) {
    for (Eigen::Index k = 0; k < n; ++k) free += w.fw.world.is_free(&w.ends[2 * k]);
    calls += n;
  }
  state.counters["free_fraction"] = double(free) / double(calls);
  state.counters["ns_per_call"] = benchmark::Counter(
      double(calls) * 1e-9, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

void BM_Clearance(benchmark::State& state) {
  const Workload& w = workload(static_cast<int>(state.range(0)));
  const Eigen::Index n = w.fw.states.rows();
  std::int64_t calls = 0;
  double sum = 0.0;
  for (auto _ : state) {
    for (Eigen::Index k = 0; k < n; ++k) sum += w.fw.world.clearance(&w.fw.states(k, 0));
    calls += n;
  }
  state.counters["mean_clearance"] = sum / double(calls);
  state.counters["ns_per_call"] = benchmark::Counter(
      double(calls) * 1e-9, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

void BM_MakeFractalWorld(benchmark::State& state) {
  FractalOptions o;
  o.depth = static_cast<int>(state.range(0));
  std::int64_t states = 0;
  for (auto _ : state) {
    const FractalWorld fw = make_fractal_world(o);
    states = fw.states.rows();
    benchmark::DoNotOptimize(fw.states.data());
  }
  state.counters["states"] = double(states);
}

BENCHMARK(BM_SegmentFree)->Arg(2)->Arg(4)->Arg(6)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_IsFree)->Arg(2)->Arg(4)->Arg(6)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Clearance)->Arg(2)->Arg(4)->Arg(6)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_MakeFractalWorld)->Arg(2)->Arg(4)->Arg(6)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
