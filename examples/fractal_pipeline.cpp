// The whole dwplan pipeline on a world file, in the order of the paper (docs/design.md):
//   world → samples → Markov chain P (Sec. III-A, eq. approx_Gaussian) → diffusion wavelet tree
//   (Sec. III-B, Algorithm 1) → a task and its multiscale plan ẑ, v̂ (Sec. IV-B, Algorithm 2)
//   → the receding-horizon control at a continuous state (Sec. V, Proposition 1, eq. opt_con).
// Usage: fractal_pipeline WORLD.json [SAMPLES]   e.g. datasets/worlds/two_rooms.json 800
// Exits 1 when a check fails (rows of P sum to 1, plan converged, v̂ and u* finite), 2 on bad input.
#include <dwplan/dwplan.hpp>

#include <cmath>
#include <cstdlib>
#include <iostream>
#include <string>

namespace {

int fail(const std::string& what) {
  std::cerr << "fractal_pipeline: check failed: " << what << "\n";
  return 1;
}

}  // namespace

int main(int argc, char** argv) try {
  if (argc < 2) {
    std::cerr << "usage: fractal_pipeline WORLD.json [SAMPLES]\n";
    return 2;
  }
  const int samples = argc > 2 ? std::atoi(argv[2]) : 800;

  // Phase (i): the world (free space) and seeded uniform samples of it.
  const dwplan::World world = dwplan::load_world(argv[1]);
  const dwplan::StateSet states = dwplan::sample_free_states(world, samples, /*seed=*/7);

  // Phase (i): the single-integrator robot of Sec. VI-A, dx = u dt + σ dw, and its chain P.
  // Transitions crossing a wall are removed; importance weights 1/Ψ correct the sample density.
  const dwplan::SingleIntegrator robot(2, /*sigma=*/1.0);
  dwplan::ChainOptions chain_options;
  chain_options.h = 0.01;
  const dwplan::MarkovChain chain =
      dwplan::build_markov_chain(states, robot, &world, chain_options);
  double row_error = 0;
  for (int n = 0; n < chain.P.rows(); ++n)
    row_error = std::max(row_error, std::abs(chain.P.row(n).sum() - 1));
  std::cout << "chain: " << chain.P.rows() << " states, nnz " << chain.P.nonZeros()
            << ", max |row sum - 1| " << row_error << "\n";
  if (!(row_error < 1e-12)) return fail("rows of P sum to 1");

  // Phase (ii): the diffusion wavelet tree of T = Pᵀ, built once per chain and reusable for any
  // task. The states are the coordinates of its spatial blocking.
  dwplan::TreeOptions tree_options;
  tree_options.precision = 1e-6;
  const Eigen::MatrixXd coordinates = chain.states;
  const dwplan::DiffusionWaveletTree tree =
      dwplan::DiffusionWaveletTree::build(chain.P, tree_options, &coordinates);
  std::cout << "tree: " << tree.levels() << " levels, |X_j| =";
  for (int j = 0; j <= tree.levels(); ++j) std::cout << " " << tree.dim(j);
  std::cout << "\n";

  // Phase (iii): a task is a state cost q: 0 in a goal disk, 1 elsewhere (as the fractal task).
  // With the defaults this is the regression case datasets/regression/two_rooms.json.
  const Eigen::Vector2d goal(3.6, 1.6);
  dwplan::Task task;
  task.h = chain_options.h;
  task.q.resize(chain.states.rows());
  for (Eigen::Index n = 0; n < chain.states.rows(); ++n)
    task.q[n] = (chain.states.row(n).transpose() - goal).norm() <= 0.3 ? 0.0 : 1.0;

  // Algorithm 2: solve the compressed problems coarse to fine and unpack ẑ_l = Φ_l w_l at a
  // middle level l (0 = full resolution; larger l = fewer bases, a coarser plan).
  dwplan::PlannerOptions planner;
  planner.level = tree.levels() / 2;
  const dwplan::PlanResult plan = dwplan::plan_multiscale(tree, chain.P, task, planner);
  std::cout << "plan: level " << plan.level << " (" << plan.at(plan.level).dim << " bases), "
            << "status " << plan.status << ", lambda " << plan.lambda << ", average cost "
            << dwplan::average_cost(plan.lambda, task.h) << "\n";
  if (plan.status != dwplan::EigenStatus::converged) return fail("plan converged");
  if (!plan.v.allFinite()) return fail("v_hat finite");
  if (!(plan.lambda > 0 && plan.lambda <= 1 + 1e-12)) return fail("lambda in (0, 1]");

  // The same task at level 0 is the full-resolution problem λ z = Q P z (eq. lin_Bellman2): the
  // price of the compression is the error of v̂_l against it (v up to a constant).
  dwplan::PlannerOptions exact = planner;
  exact.level = 0;
  const dwplan::PlanResult full = dwplan::plan_multiscale(tree, chain.P, task, exact);
  const dwplan::ValueErrors error = dwplan::value_errors(full.v, plan.v);
  std::cout << "vs level 0: lambda error "
            << dwplan::eigenvalue_relative_error(full.lambda, plan.lambda) << ", v_hat rms error "
            << error.rms << " (max " << error.max << ")\n";

  // v̂ at the sample nearest to a start in the left room.
  const Eigen::Vector2d start(0.5, 0.5);
  Eigen::Index nearest = 0;
  (chain.states.rowwise() - start.transpose()).rowwise().squaredNorm().minCoeff(&nearest);
  std::cout << "v_hat at sample " << nearest << " (" << chain.states.row(nearest)
            << "): " << plan.v[nearest] << "\n";

  // Phase (v): from the continuous state, the optimal chain's law after k_RHC steps gives the
  // target y_new, and Proposition 1's control u*(t) steers the mean there in τ = h k_RHC.
  const dwplan::PassiveTransitionModel passive(chain, robot, &world, chain_options);
  const dwplan::OptimalPropagator policy(chain.P, plan.z);
  dwplan::RecedingHorizonOptions rhc;
  rhc.k_rhc = 10;
  const dwplan::RecedingHorizonPlan step =
      dwplan::plan_receding_horizon(passive, policy, start, rhc);
  const Eigen::VectorXd u = step.control.control(0.0);
  std::cout << "control at (" << start.transpose() << "): y_new (" << step.y_new().transpose()
            << "), u*(0) (" << u.transpose() << ")\n";
  if (!u.allFinite()) return fail("u* finite");
  return 0;
} catch (const dwplan::InputError& e) {
  std::cerr << "fractal_pipeline: " << e.what() << "\n";
  return 2;
}
