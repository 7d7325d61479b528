// The localized diffusion wavelet tree (issue 13) on the fractal scale family, depths 2–5
// (2,500 … 312,500 states), 1 and 2 threads. Counters: states, levels, seconds per phase (ID,
// products, checks; summed over levels), peak RSS, nnz per state of the unpacked Φ at the room
// level (first level with n_j ≤ 2 × rooms), max span precision, max cond(G), median / 95 %
// support of the room level's functions. Per-level figures: DWPLAN_BENCH_VERBOSE=1 prints them.
// Chains are built once per depth and cached in memory (the build is not timed).
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <cstdio>
#include <cstdlib>
#include <map>
#include <memory>

#include "blas_context.hpp"  // records the loaded BLAS in the context
#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/tree/localized_tree.hpp"
#include "dwplan/world/fractal_world.hpp"
#include "fractal_chain_fixture.hpp"

namespace {

using dwplan::bench::fractal_chain;
using dwplan::bench::FractalChain;
using dwplan::bench::peak_rss_mib;

// Args: depth, threads.
void BM_LocalizedTreeBuild(benchmark::State& state) {
  const int depth = static_cast<int>(state.range(0));
  const FractalChain& fc = fractal_chain(depth);
  dwplan::LocalizedTreeOptions options;
  options.threads = static_cast<int>(state.range(1));
  const Eigen::MatrixXd coords = fc.world.states;
  dwplan::LocalizedTreeSummary summary;
  std::int64_t room_nnz = 0, room_dim = 0;
  int room_level = -1;
  for (auto _ : state) {
    const dwplan::LocalizedTree tree = dwplan::LocalizedTree::build(fc.chain.P, options, &coords);
    summary = tree.summary();
    for (int j = 0; j <= tree.levels(); ++j)
      if (tree.dim(j) <= 2 * fc.world.room_count()) {
        room_level = j;
        room_nnz = tree.scaling_functions(j).nonZeros();
        room_dim = tree.dim(j);
        break;
      }
  }
  const double states = static_cast<double>(fc.chain.P.rows());
  double id = 0, products = 0, checks = 0;
  for (const dwplan::LocalizedLevelSummary& l : summary.levels) {
    id += l.id_seconds;
    products += l.product_seconds;
    checks += l.check_seconds;
  }
  state.counters["states"] = states;
  state.counters["levels"] = static_cast<double>(summary.levels.size() - 1);
  state.counters["build_s"] = summary.seconds;
  state.counters["id_s"] = id;
  state.counters["products_s"] = products;
  state.counters["checks_s"] = checks;
  state.counters["peak_rss_MiB"] = peak_rss_mib();
  state.counters["room_level"] = room_level;
  state.counters["room_dim"] = static_cast<double>(room_dim);
  state.counters["room_nnz_per_state"] = static_cast<double>(room_nnz) / states;
  state.counters["span_precision_max"] = summary.max_span_precision;
  state.counters["cond_G_max"] = summary.max_gram_condition;
  if (room_level >= 0) {
    state.counters["room_support_median"] =
        static_cast<double>(summary.levels[room_level].support_median);
    state.counters["room_support_p95"] =
        static_cast<double>(summary.levels[room_level].support_p95);
  }
  const char* verbose = std::getenv("DWPLAN_BENCH_VERBOSE");
  if (verbose && verbose[0] == '1')
    for (const dwplan::LocalizedLevelSummary& l : summary.levels)
      std::printf(
          "  j=%2d n=%7lld next=%7lld nnzC=%9lld nnzX=%9lld nnzR=%9lld nnzG=%9lld nnzPhi=%10lld "
          "tau=%.2e span=%.2e cond=%.1e%s supp=%lld/%lld blocks=%lld->%lld id=%.2fs prod=%.2fs "
          "chk=%.2fs rss=%.0fMiB\n",
          l.level, static_cast<long long>(l.dim), static_cast<long long>(l.next_dim),
          static_cast<long long>(l.nnz_basis_change), static_cast<long long>(l.nnz_interpolation),
          static_cast<long long>(l.nnz_operator), static_cast<long long>(l.nnz_gram),
          static_cast<long long>(l.nnz_scaling), l.tolerance, l.span_precision, l.gram_condition,
          l.gram_condition_dense ? "" : "(L)", static_cast<long long>(l.support_median),
          static_cast<long long>(l.support_p95), static_cast<long long>(l.leaf_blocks),
          static_cast<long long>(l.final_blocks), l.id_seconds, l.product_seconds, l.check_seconds,
          l.peak_rss_mib);
}

void LocalizedTreeArgs(benchmark::internal::Benchmark* b) {
  for (int depth = 2; depth <= 5; ++depth)
    for (int threads : {1, 2}) b->Args({depth, threads});
}

BENCHMARK(BM_LocalizedTreeBuild)
    ->Apply(LocalizedTreeArgs)
    ->Iterations(1)
    ->Unit(benchmark::kSecond)
    ->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
