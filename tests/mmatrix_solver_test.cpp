// The Bellman M-matrix solves of dwplan/planning/mmatrix_solver.hpp: the Cholesky of the
// symmetrized matrix where a detailed-balance measure is given, the LU otherwise, each checked
// against a dense solve.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstring>
#include <string>

#include "dwplan/error.hpp"
#include "dwplan/planning/desirability_policy.hpp"
#include "dwplan/planning/mmatrix_solver.hpp"
#include "planning_test_chains.hpp"

namespace dwplan {
namespace {

struct Problem {
  MMatrixSolver::RowMatrix M;   // λ I − Q_F P_FF
  Eigen::VectorXd b;            // Q_F P_FK 1_K
  Eigen::VectorXd log_measure;  // log r_F − log q_F
};

// F = every state but the first `known`; λ and q as given (q_n = e^{−h q}).
Problem bellman_problem(const TransitionMatrix& P, const Eigen::VectorXd& r,
                        const Eigen::VectorXd& w, double lambda, int known) {
  const int n = static_cast<int>(P.rows()), m = n - known;
  Problem p;
  std::vector<Eigen::Triplet<double>> t;
  p.b = Eigen::VectorXd::Zero(m);
  for (int i = known; i < n; ++i) {
    t.emplace_back(i - known, i - known, lambda);
    for (TransitionMatrix::InnerIterator it(P, i); it; ++it) {
      const double a = w[i] * it.value();
      if (it.index() >= known)
        t.emplace_back(i - known, static_cast<int>(it.index()) - known, -a);
      else
        p.b[i - known] += a;
    }
  }
  p.M.resize(m, m);
  p.M.setFromTriplets(t.begin(), t.end());
  std::vector<Eigen::Index> rows;
  for (int i = known; i < n; ++i) rows.push_back(i);
  p.log_measure = bellman_log_measure(r.array().log().matrix(), w, rows);
  return p;
}

Eigen::VectorXd dense_solve(const Problem& p) {
  return Eigen::MatrixXd(p.M).partialPivLu().solve(p.b);
}

// Solves p with its measure (or none) and checks the method used and the solution against a
// dense LU, to `tolerance` of its largest entry.
void expect_solve(const Problem& p, bool with_measure, const char* method, double tolerance) {
  MMatrixSolver solver;
  ASSERT_TRUE(with_measure ? solver.factorize(p.M, p.log_measure) : solver.factorize(p.M));
  const Eigen::VectorXd x = solver.solve(p.b);
  EXPECT_STREQ(solver.method(), method);
  const Eigen::VectorXd exact = dense_solve(p);
  ASSERT_EQ(x.size(), exact.size());
  EXPECT_LE((x - exact).cwiseAbs().maxCoeff(), tolerance * exact.cwiseAbs().maxCoeff());
}

TEST(MMatrixSolver, CholeskyOfTheSymmetrizedMatrixMatchesADenseSolve) {
  Eigen::VectorXd r;
  const TransitionMatrix P = testing::reversible_chain(300, 3, 5, &r);
  const Eigen::VectorXd w = (-0.1 * testing::random_cost(300, 6)).array().exp();
  const Problem p = bellman_problem(P, r, w, 0.999, 10);
  expect_solve(p, true, "cholmod_cholesky", 1e-12);
  expect_solve(p, false, "umfpack_lu", 1e-12);  // without a measure: the LU, the same solution
}

// A measure that does not symmetrize M (a chain that is not in detailed balance with it): the
// symmetry check sends it to the LU, which gives the right answer.
TEST(MMatrixSolver, AWrongMeasureFallsBackToTheLU) {
  const TransitionMatrix P = testing::random_chain(200, 3, 8);  // not reversible
  const Eigen::VectorXd w = Eigen::VectorXd::Constant(200, 0.98);
  const Problem p = bellman_problem(P, Eigen::VectorXd::Ones(200), w, 1.0, 5);
  expect_solve(p, true, "umfpack_lu", 1e-12);
}

// A chain only nearly in detailed balance with the measure (one transition off by 1e-9
// relative, far below what the row check of a well-conditioned solve would see): the LU.
TEST(MMatrixSolver, ANearlySymmetrizingMeasureGoesToTheLU) {
  Eigen::VectorXd r;
  TransitionMatrix P = testing::reversible_chain(200, 3, 14, &r);
  for (TransitionMatrix::InnerIterator it(P, 50); it; ++it)
    if (it.index() != 50) {
      it.valueRef() *= 1 + 1e-9;
      break;
    }
  const Eigen::VectorXd w = Eigen::VectorXd::Constant(200, 0.99);
  expect_solve(bellman_problem(P, r, w, 1.0, 4), true, "umfpack_lu", 1e-12);
}

// λ below the Perron root of Q_F P_FF: diag(μ) M is indefinite, its Cholesky fails, the LU solves.
TEST(MMatrixSolver, AnIndefiniteSymmetrizationFallsBackToTheLU) {
  Eigen::VectorXd r;
  const TransitionMatrix P = testing::reversible_chain(150, 2, 9, &r);
  const Eigen::VectorXd w = Eigen::VectorXd::Ones(150);
  const Problem p = bellman_problem(P, r, w, 0.5, 3);
  expect_solve(p, true, "umfpack_lu", 1e-9);
}

// A path of 400 states with a high cost: z falls to ~e^{−440} at the far end. The Cholesky solve
// keeps every entry accurate relative to itself (the factors of an M-matrix have off-diagonals of
// one sign): log x agrees with the LU's to 1e-10 at every entry.
TEST(MMatrixSolver, EveryEntryIsAccurateFarBelowTheLargest) {
  const int n = 400;
  std::vector<Eigen::Triplet<double>> t;
  for (int i = 0; i < n; ++i) {
    t.emplace_back(i, i, 0.5);
    if (i > 0) t.emplace_back(i, i - 1, i + 1 < n ? 0.25 : 0.5);
    if (i + 1 < n) t.emplace_back(i, i + 1, i > 0 ? 0.25 : 0.5);
  }
  TransitionMatrix P(n, n);
  P.setFromTriplets(t.begin(), t.end());
  Eigen::VectorXd r = Eigen::VectorXd::Ones(n);  // r_n P_nm = r_m P_mn: 2 at the ends
  r[0] = r[n - 1] = 0.5;
  const Eigen::VectorXd w = Eigen::VectorXd::Constant(n, std::exp(-0.6));
  const Problem p = bellman_problem(P, r, w, 1.0, 1);
  MMatrixSolver chol, lu;
  ASSERT_TRUE(chol.factorize(p.M, p.log_measure));
  ASSERT_TRUE(lu.factorize(p.M));
  const Eigen::VectorXd x = chol.solve(p.b), y = lu.solve(p.b);
  EXPECT_STREQ(chol.method(), "cholmod_cholesky");
  ASSERT_EQ(x.size(), n - 1);
  EXPECT_LT(std::log(x[n - 2]), -400.0);
  for (int i = 0; i < n - 1; ++i) {
    ASSERT_GT(x[i], 0) << i;
    EXPECT_NEAR(std::log(x[i]), std::log(y[i]), 1e-10) << i;
  }
}

// The completion with the measure gives the completion without it, to round-off.
TEST(MMatrixSolver, TheCompletionWithAMeasureEqualsTheLUCompletion) {
  Eigen::VectorXd r;
  const TransitionMatrix P = testing::reversible_chain(250, 3, 12, &r);
  const Eigen::VectorXd w = (-0.2 * testing::random_cost(250, 13)).array().exp();
  Eigen::VectorXd z = Eigen::VectorXd::Ones(250);
  for (int n = 100; n < 180; ++n) z[n] = -1;  // nonpositive: re-solved
  const FlooredDesirability a = complete_desirability(P, w, 0.995, z, 1e-12);
  const FlooredDesirability b =
      complete_desirability(P, w, 0.995, z, 1e-12, r.array().log().matrix());
  EXPECT_EQ(a.completed, 80);
  EXPECT_EQ(b.completed, 80);
  EXPECT_LE((a.v - b.v).cwiseAbs().maxCoeff(), 1e-11);
}

TEST(MMatrixSolver, AMeasureOfTheWrongSizeIsAnInputError) {
  MMatrixSolver::RowMatrix M(3, 3);
  M.setIdentity();
  MMatrixSolver solver;
  EXPECT_THROW(solver.factorize(M, Eigen::VectorXd::Zero(2)), InputError);
}

}  // namespace
}  // namespace dwplan
