#pragma once
// The fractal chains the tree benchmarks share: one chain per depth, built once and cached in
// memory (the build is not timed), and the process's peak RSS for the memory counters.
#include <sys/resource.h>

#include <map>
#include <memory>

#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/world/fractal_world.hpp"

namespace dwplan::bench {

struct FractalChain {
  FractalWorld world;
  MarkovChain chain;
};

/// The paper's fractal rooms world (Section VI-A: σ = 1, h = 0.01) at `depth`, with its chain.
inline const FractalChain& fractal_chain(int depth) {
  static std::map<int, std::unique_ptr<FractalChain>> cache;
  auto& slot = cache[depth];
  if (!slot) {
    FractalOptions fo;
    fo.depth = depth;
    FractalWorld world = make_fractal_world(fo);
    const SingleIntegrator dynamics(2, 1.0);
    MarkovChain chain = build_markov_chain(world.states, dynamics, &world.world, ChainOptions{});
    slot = std::make_unique<FractalChain>(FractalChain{std::move(world), std::move(chain)});
  }
  return *slot;
}

/// Peak resident set size of this process so far, in MiB.
inline double peak_rss_mib() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;  // ru_maxrss is in KiB on Linux
}

}  // namespace dwplan::bench
