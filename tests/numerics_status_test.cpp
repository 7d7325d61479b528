// Numerical failures are statuses, never NaNs (issue 16, "Fault injection: numerics"): a Perron
// solve that runs out of budget, a Galerkin pencil whose Gram matrix is not positive definite, and
// a task whose desirability z = e^{−v} underflows each come back with a status and a message, and
// every value vector they return is finite (so no value file written from them holds a NaN; the
// CLI's value_output.hpp refuses one anyway).
#include <gtest/gtest.h>

#include <Eigen/Dense>

#include <cfloat>
#include <cmath>
#include <string>

#include "corridor_chain.hpp"
#include "dwplan/planning/balanced_solve.hpp"
#include "dwplan/planning/desirability_policy.hpp"
#include "dwplan/planning/galerkin_planner.hpp"
#include "dwplan/planning/linear_operator.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "dwplan/tree/localized_tree.hpp"

namespace dwplan {
namespace {

using testing::Corridor;
using testing::make_corridor;

// A localized tree of the corridor with several levels (leaf blocks of 32 states).
LocalizedTree corridor_tree(const Corridor& c) {
  LocalizedTreeOptions o;
  o.threads = 1;
  o.leaf_size = 32;
  return LocalizedTree::build(c.P, o);
}

// --- A Perron solve that does not converge ----------------------------------------------------

TEST(NumericsStatus, GalerkinPlanWithABudgetOfOneReportsNotConverged) {
  const Corridor c = make_corridor(300);
  const LocalizedTree tree = corridor_tree(c);
  ASSERT_GE(tree.levels(), 2);
  GalerkinPlannerOptions o;
  o.threads = 1;
  o.dense_max_size = 0;  // every level by inverse iteration, so the budget applies everywhere
  o.max_iterations = 1;
  o.max_refactorizations = 0;
  o.tolerance = 1e-14;
  const GalerkinOperators ops = GalerkinOperators::build(tree, c.P, 0, 1);
  const PlanResult plan = plan_galerkin(tree, ops, c.P, c.task, o);
  EXPECT_NE(plan.status, EigenStatus::converged);
  EXPECT_FALSE(plan.message.empty());
  ASSERT_EQ(plan.v.size(), c.P.rows());
  EXPECT_TRUE(plan.v.allFinite());
  int unconverged = 0;
  for (const PlannerLevel& level : plan.levels) {
    if (level.status == EigenStatus::converged) continue;
    ++unconverged;
    EXPECT_FALSE(level.message.empty()) << "level " << level.level;
  }
  EXPECT_GT(unconverged, 0);
}

TEST(NumericsStatus, BalancedSolveWithABudgetOfOneReportsNotConverged) {
  const Corridor c = make_corridor(300);
  BalancedOptions o;
  o.eigen.tolerance = 1e-13;
  o.eigen.max_iterations = 1;
  const BalancedResult b = balanced_solve(PerronSolver::power, c.P, c.task, o);
  EXPECT_FALSE(b.converged);
  EXPECT_FALSE(b.message.empty());
  ASSERT_FALSE(b.rounds.empty());
  EXPECT_NE(b.rounds.front().status, EigenStatus::converged);
  EXPECT_TRUE(b.v.size() == 0 || b.v.allFinite());
}

// --- A pencil whose Gram matrix is not positive definite --------------------------------------

struct Pencil {
  Eigen::MatrixXd M, G;
};

// A nonnegative M and a symmetric G with one negative eigenvalue (indefinite), or with a zero one
// (positive semidefinite, singular): neither is a Gram matrix of independent functions.
Pencil bad_pencil(double smallest_eigenvalue) {
  const int n = 6;
  Pencil p;
  p.M = Eigen::MatrixXd::Constant(n, n, 0.1);
  p.M.diagonal().setConstant(0.5);
  const Eigen::MatrixXd Q = Eigen::HouseholderQR<Eigen::MatrixXd>(Eigen::MatrixXd::Identity(n, n) +
                                                                  0.3 * Eigen::MatrixXd::Ones(n, n))
                                .householderQ();
  Eigen::VectorXd d = Eigen::VectorXd::LinSpaced(n, 0.5, 2.0);
  d[0] = smallest_eigenvalue;
  p.G = Q * d.asDiagonal() * Q.transpose();
  p.G = 0.5 * (p.G + p.G.transpose()).eval();  // exactly symmetric: the Cholesky path
  return p;
}

TEST(NumericsStatus, IndefiniteGramMatrixIsANumericalIssue) {
  // (A singular positive semidefinite G, smallest eigenvalue 0, passes the Cholesky with a pivot
  // of ~1e-17 and is not flagged: see the iterative test below for what is promised there.)
  for (double smallest : {-0.3, -1e-6}) {
    SCOPED_TRACE(smallest);
    const Pencil p = bad_pencil(smallest);
    ASSERT_TRUE(p.G.isApprox(p.G.transpose(), 0.0));
    const PencilSolution s = solve_pencil_dense(p.M, p.G, 1e-10);
    EXPECT_EQ(s.status, EigenStatus::numerical_issue);
    EXPECT_NE(s.message.find("Cholesky"), std::string::npos) << s.message;
    EXPECT_TRUE(s.w.size() == 0 || s.w.allFinite());
  }
}

TEST(NumericsStatus, IterativePencilSolvesOfABadGramMatrixNeverReturnNaN) {
  // The inverse iterations need no Cholesky; whatever they report, a vector they return is finite,
  // and "converged" means the verified residual met the tolerance.
  for (double smallest : {-0.3, 0.0}) {
    SCOPED_TRACE(smallest);
    const Pencil p = bad_pencil(smallest);
    const Eigen::VectorXd start = Eigen::VectorXd::Ones(p.M.rows());
    const PencilSolution dense = solve_pencil_dense_shift_invert(p.M, p.G, start, 1e-10, 50, 2);
    const PencilSolution sparse =
        solve_pencil_shift_invert(p.M.sparseView(), p.G.sparseView(), start, 1e-10, 50, 2);
    for (const PencilSolution* s : {&dense, &sparse}) {
      EXPECT_TRUE(s->w.size() == 0 || s->w.allFinite());
      if (s->status == EigenStatus::converged) {
        EXPECT_LE(s->residual, 1e-10);
        EXPECT_TRUE(std::isfinite(s->lambda));
      } else {
        EXPECT_FALSE(s->message.empty());
      }
    }
  }
}

// --- A task whose desirability underflows -----------------------------------------------------

TEST(NumericsStatus, UnderflowingDesirabilityIsFlaggedAndValuesStayFinite) {
  const Corridor c = make_corridor(800);  // v up to ~1,250: e^{−v} is 0 in double
  ASSERT_GT(c.v.maxCoeff(), 745.0);
  const Eigen::VectorXd w = c.task.weights();
  const QPOperator A(c.P, w, 1);
  EigenOptions eo;
  eo.tolerance = 1e-13;
  const EigenResult plain = shift_invert(A, eo);
  // The plain z cannot carry the far values: the status of the result says so (needs_balancing),
  // or the solver itself reports the trouble.
  if (plain.ok()) {
    ASSERT_EQ(plain.z.size(), 800);
    EXPECT_TRUE(plain.z.allFinite());
    EXPECT_TRUE(needs_balancing(plain.z));
  } else {
    EXPECT_FALSE(plain.message.empty());
  }
  // The desirability policy turns whatever the plain z is into finite values (never −log 0).
  if (plain.z.size() == 800) {
    const FlooredDesirability f = apply_nonpositive_policy(NonpositivePolicy::bellman_completion,
                                                           c.P, w, plain.lambda, plain.z, 1e-12);
    EXPECT_TRUE(f.v.allFinite());
  }
  // The balanced solve carries them: converged, finite, exact.
  BalancedOptions bo;
  bo.eigen.tolerance = 1e-13;
  bo.threads = 1;
  const BalancedResult b = balanced_solve(PerronSolver::shift_invert, c.P, c.task, bo);
  EXPECT_TRUE(b.converged) << b.message;
  ASSERT_EQ(b.v.size(), 800);
  EXPECT_TRUE(b.v.allFinite());
  EXPECT_LE((b.v - c.v).cwiseAbs().maxCoeff(), 1e-8);
}

}  // namespace
}  // namespace dwplan
