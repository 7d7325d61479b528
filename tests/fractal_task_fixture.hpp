#pragma once
// The paper's fractal task for tests (Section VI-A): world of the given depth (100 samples per
// room) → chain of the single integrator with σ = 1 at h = 0.01 → goal-disk task → the exact
// desirability by shift-invert at residual 1e-12.
#include <Eigen/Core>

#include <memory>

#include "dwplan/chain/dynamics.hpp"
#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/planning/linear_operator.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "dwplan/planning/task.hpp"
#include "dwplan/world/fractal_world.hpp"

namespace dwplan {

struct FractalTask {
  explicit FractalTask(FractalWorld w) : world(std::move(w)) {}
  FractalWorld world;
  ChainOptions chain_options;
  SingleIntegrator dynamics{2, 1.0};
  MarkovChain chain;
  Task task;
  Eigen::VectorXd weights;  ///< task.weights(), kept alive for QPOperator's reference
  EigenResult exact;
};

/// threads: for the chain and the mat-vecs (0 = all cores).
inline std::unique_ptr<FractalTask> make_fractal_task(int depth, int threads = 0) {
  FractalOptions fo;
  fo.depth = depth;
  auto f = std::make_unique<FractalTask>(make_fractal_world(fo));
  f->chain_options.h = 0.01;
  f->chain_options.threads = threads;
  f->chain = build_markov_chain(f->world.states, f->dynamics, &f->world.world, f->chain_options);
  f->task.h = f->chain_options.h;
  f->task.q = f->world.cost(f->world.states);
  f->weights = f->task.weights();
  const QPOperator A(f->chain.P, f->weights, threads);
  EigenOptions eo;
  eo.tolerance = 1e-12;
  f->exact = shift_invert(A, eo);
  return f;
}

}  // namespace dwplan
