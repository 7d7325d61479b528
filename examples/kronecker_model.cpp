// A Kronecker product model (paper Sec. VI-B): the robot's axes move independently, so the chain
// of the product space is P = P̄ ⊗ P̃ and the level-j bases are Φ̄_j ⊗ Φ̃_j. Each axis gets its own
// small chain and wavelet tree; the planner (Algorithm 2 on the product) never forms P or Φ_j.
//   two 1-D axis chains → their trees → plan_kronecker for a goal-disk cost on the product grid.
// Exits 1 when a check fails: rows of P̄, P̃ sum to 1; for a separable cost q̄ ⊕ q̃ the product's
// λ is λ̄ λ̃ (Q = Q̄ ⊗ Q̃); λ in (0, 1]; v̂ finite.
#include <dwplan/chain/dynamics.hpp>
#include <dwplan/chain/markov_chain.hpp>
#include <dwplan/planning/linear_operator.hpp>
#include <dwplan/planning/perron_solvers.hpp>
#include <dwplan/quadrotor/kronecker.hpp>
#include <dwplan/quadrotor/kronecker_planner.hpp>
#include <dwplan/tree/diffusion_wavelet_tree.hpp>
#include <dwplan/world/state_set.hpp>

#include <cmath>
#include <iostream>
#include <string>

namespace {

struct Axis {
  dwplan::MarkovChain chain;
  dwplan::DiffusionWaveletTree tree;
};

// One axis: a 1-D single integrator dx = u dt + σ dw on a regular grid of [0, 1] (no walls).
Axis build_axis(int points, const dwplan::ChainOptions& options) {
  Axis a;
  const dwplan::StateSet grid =
      dwplan::grid_states(Eigen::VectorXd::Zero(1), Eigen::VectorXd::Ones(1), {points});
  a.chain = dwplan::build_markov_chain(grid, dwplan::SingleIntegrator(1, 1.0), nullptr, options);
  const Eigen::MatrixXd coordinates = a.chain.states;
  a.tree = dwplan::DiffusionWaveletTree::build(a.chain.P, dwplan::TreeOptions{}, &coordinates);
  return a;
}

double max_row_error(const dwplan::TransitionMatrix& P) {
  double e = 0;
  for (int n = 0; n < P.rows(); ++n) e = std::max(e, std::abs(P.row(n).sum() - 1));
  return e;
}

int fail(const std::string& what) {
  std::cerr << "kronecker_model: check failed: " << what << "\n";
  return 1;
}

}  // namespace

int main() {
  dwplan::ChainOptions options;
  options.h = 0.01;
  const Axis x = build_axis(40, options), y = build_axis(30, options);
  if (!(max_row_error(x.chain.P) < 1e-12 && max_row_error(y.chain.P) < 1e-12))
    return fail("rows of P sum to 1");
  std::cout << "axes: " << x.chain.P.rows() << " x " << y.chain.P.rows() << " states, "
            << x.tree.levels() << " / " << y.tree.levels() << " tree levels\n";

  // The product states (x, y) in the Kronecker order: index i · ñ + k, the last axis fastest.
  const dwplan::StateSet s = dwplan::kronecker_states({x.chain.states, y.chain.states});
  const Eigen::Index nx = x.chain.P.rows(), ny = y.chain.P.rows();

  // Exact check at full resolution: for q = q̄ ⊕ q̃ the Perron pair is (λ̄ λ̃, z̄ ⊗ z̃).
  dwplan::Task tx{Eigen::VectorXd(x.chain.states.col(0)) * 2.0, options.h};
  dwplan::Task ty{(Eigen::VectorXd::Ones(ny) - y.chain.states.col(0)) * 3.0, options.h};
  const Eigen::VectorXd wx = tx.weights(), wy = ty.weights();
  const dwplan::EigenResult ex = dwplan::power_iteration(dwplan::QPOperator(x.chain.P, wx), {});
  const dwplan::EigenResult ey = dwplan::power_iteration(dwplan::QPOperator(y.chain.P, wy), {});
  dwplan::Task separable{Eigen::VectorXd(s.rows()), options.h};
  for (Eigen::Index i = 0; i < nx; ++i)
    for (Eigen::Index k = 0; k < ny; ++k) separable.q[i * ny + k] = tx.q[i] + ty.q[k];
  dwplan::KroneckerPlannerOptions full;
  full.level = 0;
  full.coarsest = 0;  // solve level 0 only: Q (P̄ ⊗ P̃), matrix-free
  full.tolerance = 1e-12;
  const dwplan::PlanResult product =
      dwplan::plan_kronecker(x.chain.P, x.tree, y.chain.P, y.tree, separable, full);
  const double lambda_error = std::abs(product.lambda / (ex.lambda * ey.lambda) - 1);
  std::cout << "separable cost: lambda " << product.lambda << " = lambda_x lambda_y "
            << ex.lambda * ey.lambda << " (relative error " << lambda_error << ")\n";
  if (!ex.ok() || !ey.ok() || !(lambda_error < 1e-8)) return fail("lambda = lambda_x lambda_y");

  // A cost that is not separable: a goal disk (0) in a field of 1. The planner expands the
  // weights exp(−h q) as a short sum of products, so M_j costs a few axis-sized contractions.
  dwplan::Task goal{Eigen::VectorXd(s.rows()), options.h};
  for (Eigen::Index n = 0; n < s.rows(); ++n)
    goal.q[n] = std::hypot(s(n, 0) - 0.8, s(n, 1) - 0.7) < 0.15 ? 0.0 : 1.0;
  dwplan::KroneckerPlannerOptions planner;
  planner.level = std::min(x.tree.levels(), y.tree.levels()) / 2;
  const dwplan::PlanResult plan =
      dwplan::plan_kronecker(x.chain.P, x.tree, y.chain.P, y.tree, goal, planner);
  const Eigen::Index corner = 0;  // state (0, 0), far from the goal
  std::cout << "goal disk: level " << plan.level << " (" << plan.at(plan.level).dim << " = "
            << x.tree.dim(plan.level) << " x " << y.tree.dim(plan.level) << " bases), lambda "
            << plan.lambda << ", v_hat(0, 0) " << plan.v[corner] << "\n";
  if (plan.status != dwplan::EigenStatus::converged) return fail("plan converged");
  if (!(plan.lambda > 0 && plan.lambda <= 1 + 1e-12)) return fail("lambda in (0, 1]");
  if (!plan.v.allFinite()) return fail("v_hat finite");
  return 0;
}
