#pragma once
// The fractal planning problem of issue 4 (paper Section VI-A, Figs. 3–4), shared by the
// planning benchmark and the fractal table: world → chain → tree (prebuilt, timed separately)
// → task q(x) of the world → exact reference by shift-invert at residual ≤ 1e-12.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <string>
#include <utility>

#include "dwplan/chain/dynamics.hpp"
#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/error.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "dwplan/planning/task.hpp"
#include "dwplan/tree/diffusion_wavelet_tree.hpp"
#include "dwplan/tree/tree_io.hpp"
#include "dwplan/world/fractal_world.hpp"

namespace dwplan::bench {

struct FractalPlanning {
  explicit FractalPlanning(FractalWorld w) : world(std::move(w)) {}
  int depth = 0;
  FractalWorld world;
  MarkovChain chain;
  DiffusionWaveletTree tree;
  Task task;
  Eigen::VectorXd weights;
  EigenResult reference;  ///< shift_invert, tolerance 1e-12
  double chain_seconds = 0, tree_seconds = 0;
};

inline double since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

/// The fractal task at `depth`: world, chain, tree (unless build_tree is false: then `tree` is
/// empty and only full-resolution solves make sense), task and its shift-invert reference.
inline std::unique_ptr<FractalPlanning> make_fractal_planning(int depth, double precision = 1e-6,
                                                              int threads = 0,
                                                              bool build_tree = true) {
  FractalOptions fo;
  fo.depth = depth;
  auto f = std::make_unique<FractalPlanning>(make_fractal_world(fo));
  f->depth = depth;
  ChainOptions co;
  co.h = 0.01;
  co.threads = threads;
  SingleIntegrator dynamics(2, 1.0);  // σ = 1 (Section VI-A)
  auto t0 = std::chrono::steady_clock::now();
  f->chain = build_markov_chain(f->world.states, dynamics, &f->world.world, co);
  f->chain_seconds = since(t0);
  TreeOptions to;
  to.precision = precision;
  to.threads = threads;
  to.compute_wavelets = false;  // the planner uses the scaling functions only
  const Eigen::MatrixXd coords = f->world.states;
  t0 = std::chrono::steady_clock::now();
  if (build_tree) f->tree = DiffusionWaveletTree::build(f->chain.P, to, &coords);
  f->tree_seconds = since(t0);
  f->task.h = co.h;
  f->task.q = f->world.cost(f->world.states);
  f->weights = f->task.weights();
  QPOperator A(f->chain.P, f->weights, threads);
  EigenOptions eo;
  eo.tolerance = 1e-12;
  f->reference = shift_invert(A, eo);
  return f;
}

/// The tree (default TreeOptions, with wavelets) of the chain P, cached in a file because the
/// depth-2 tree takes about a minute: read from $DWPLAN_LOCAL_TREE (default /tmp/local_tree.dwt)
/// when that file holds the tree of this chain (load_tree_for checks the fingerprint), else
/// built and saved there. `who` names the benchmark in the messages on stderr.
inline DiffusionWaveletTree cached_tree(const TransitionMatrix& P, const Eigen::MatrixXd& coords,
                                        const char* who) {
  const char* env = std::getenv("DWPLAN_LOCAL_TREE");
  const std::string path = env ? env : "/tmp/local_tree.dwt";
  if (std::ifstream(path).good()) {
    try {
      return load_tree_for(path, P);
    } catch (const InputError& e) {
      std::fprintf(stderr, "%s: %s; rebuilding\n", who, e.what());
    }
  }
  std::fprintf(stderr, "%s: building the tree (~1 min) -> %s\n", who, path.c_str());
  DiffusionWaveletTree tree = DiffusionWaveletTree::build(P, TreeOptions{}, &coords);
  save_tree(tree, path);
  return tree;
}

}  // namespace dwplan::bench
