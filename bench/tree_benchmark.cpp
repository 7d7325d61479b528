// Diffusion wavelet tree build (paper Algorithm 1) on the fractal scale family, depths 2–5
// (2,500 … 312,500 states), 1 and 2 threads, each QR engine. Accuracy and size as counters.
// The 4th argument is TreeOptions::count_rank_first (1, the default: the fine levels that do not
// compress are recognized by a singular value count and their QR is skipped; 0: the QR runs at
// every level), compared side by side at depth 2. Counters qr_seconds (summed over the levels,
// including the counts) and skipped_qrs (levels whose count showed no compression).
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <map>
#include <memory>

#include "blas_context.hpp"  // records the loaded BLAS in the context
#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/tree/diffusion_wavelet_tree.hpp"
#include "dwplan/world/fractal_world.hpp"
#include "fractal_chain_fixture.hpp"

namespace {

using dwplan::bench::fractal_chain;
using dwplan::bench::FractalChain;
using dwplan::bench::peak_rss_mib;

// Args: depth, threads, engine (0 = Gram–Schmidt, 1 = SPQR), count_rank_first (0/1).
void BM_TreeBuild(benchmark::State& state) {
  const int depth = static_cast<int>(state.range(0));
  const FractalChain& fc = fractal_chain(depth);
  dwplan::TreeOptions options;
  options.threads = static_cast<int>(state.range(1));
  options.engine = state.range(2) == 0 ? dwplan::kernels::QrEngineKind::kGramSchmidt
                                       : dwplan::kernels::QrEngineKind::kSpqr;
  options.count_rank_first = state.range(3) != 0;
  const Eigen::MatrixXd coords = fc.world.states;
  dwplan::TreeSummary summary;
  for (auto _ : state) {
    const dwplan::DiffusionWaveletTree tree =
        dwplan::DiffusionWaveletTree::build(fc.chain.P, options, &coords);
    summary = tree.summary();
    benchmark::DoNotOptimize(summary.total_nnz);
  }
  state.counters["states"] = static_cast<double>(fc.chain.P.rows());
  state.counters["levels"] = static_cast<double>(summary.levels.size() - 1);
  state.counters["final_dim"] = static_cast<double>(summary.levels.back().dim);
  state.counters["total_nnz"] = static_cast<double>(summary.total_nnz);
  state.counters["max_precision_error"] = summary.max_precision_error;
  state.counters["max_orthonormality_error"] = summary.max_orthonormality_error;
  state.counters["peak_rss_MiB"] = peak_rss_mib();
  double qr_seconds = 0;
  int skipped = 0;
  for (const dwplan::TreeLevelSummary& l : summary.levels) {
    qr_seconds += l.qr_seconds;
    if (l.identity_basis && static_cast<double>(l.rank_count) >=
                                options.identity_rank_ratio * static_cast<double>(l.dim))
      ++skipped;
  }
  state.counters["qr_seconds"] = qr_seconds;
  state.counters["skipped_qrs"] = skipped;
}

void TreeArgs(benchmark::internal::Benchmark* b) {
  for (int threads : {1, 2}) b->Args({2, threads, 0, 0});  // without the rank count
  for (int depth = 2; depth <= 5; ++depth)
    for (int engine : {0, 1})
      for (int threads : {1, 2}) b->Args({depth, threads, engine, 1});
}

BENCHMARK(BM_TreeBuild)->Apply(TreeArgs)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
