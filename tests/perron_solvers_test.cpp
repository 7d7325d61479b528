#include "dwplan/planning/perron_solvers.hpp"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>

#include <cmath>
#include <limits>
#include <sstream>
#include <type_traits>

#include "dwplan/error.hpp"
#include "dwplan/planning/task.hpp"
#include "planning_test_chains.hpp"

namespace dwplan {
namespace {

constexpr double kEps = std::numeric_limits<double>::epsilon();
constexpr double kTolerance = 1e-11;                  // solver target residual
constexpr double kLambdaAgreement = 10 * kTolerance;  // |λ − λ_dense| / λ_dense
constexpr double kVectorAgreement = 1e-8;  // ‖z − z_dense‖∞ (both max-normalized)

// The dense brute-force reference: Eigen::EigenSolver on the full Q P.
struct DenseReference {
  double lambda;
  Eigen::VectorXd z;  // max-normalized, positive
};

DenseReference dense_reference(const TransitionMatrix& P, const Eigen::VectorXd& w) {
  const Eigen::MatrixXd A = w.asDiagonal() * Eigen::MatrixXd(P);
  Eigen::EigenSolver<Eigen::MatrixXd> es(A);
  Eigen::Index best = 0;
  for (Eigen::Index i = 1; i < es.eigenvalues().size(); ++i)
    if (es.eigenvalues()[i].real() > es.eigenvalues()[best].real()) best = i;
  DenseReference ref;
  ref.lambda = es.eigenvalues()[best].real();
  ref.z = es.eigenvectors().col(best).real();
  if (ref.z.sum() < 0) ref.z = -ref.z;
  ref.z /= ref.z.maxCoeff();
  return ref;
}

void expect_matches(const EigenResult& r, const DenseReference& ref, const std::string& what) {
  SCOPED_TRACE(what + ": " + r.message);
  EXPECT_EQ(r.status, EigenStatus::converged);
  ASSERT_EQ(r.z.size(), ref.z.size());
  EXPECT_LE(r.residual, kTolerance);
  EXPECT_GT(r.z.minCoeff(), 0.0) << "z must be positive";
  EXPECT_DOUBLE_EQ(r.z.maxCoeff(), 1.0) << "z is normalized to max 1";
  EXPECT_LE(std::abs(r.lambda - ref.lambda) / ref.lambda, kLambdaAgreement)
      << "lambda " << r.lambda << " vs dense " << ref.lambda;
  EXPECT_LE((r.z - ref.z).cwiseAbs().maxCoeff(), kVectorAgreement);
  EXPECT_GT(r.matvecs, 0);
  EXPECT_GT(r.iterations, 0);
  EXPECT_EQ(r.nonpositive, 0);
}

EigenOptions tight() {
  EigenOptions o;
  o.tolerance = kTolerance;
  return o;
}

// The operators keep references, so building one from a temporary must not compile (it would
// dangle: Task::weights() returns by value).
static_assert(std::is_constructible_v<QPOperator, const TransitionMatrix&, const Eigen::VectorXd&>);
static_assert(!std::is_constructible_v<QPOperator, const TransitionMatrix&, Eigen::VectorXd>);
static_assert(!std::is_constructible_v<QPOperator, TransitionMatrix, const Eigen::VectorXd&>);
static_assert(!std::is_constructible_v<SparseOperator, TransitionMatrix>);

TEST(PerronSolvers, GeneralChainAgreesWithDenseEigenSolver) {
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    const int n = 80;
    const TransitionMatrix P = testing::random_chain(n, 4, seed);
    Task task{testing::random_cost(n, seed + 10), 0.1};
    const Eigen::VectorXd w = task.weights();
    const DenseReference ref = dense_reference(P, w);
    QPOperator A(P, w, 1);
    expect_matches(power_iteration(A, tight()), ref, "power");
    expect_matches(arnoldi_spectra(A, tight()), ref, "arnoldi_spectra");
    expect_matches(arnoldi_arpack(A, tight()), ref, "arnoldi_arpack");
    expect_matches(shift_invert(A, tight()), ref, "shift_invert");
    expect_matches(solve_perron(PerronSolver::dense, A, tight()), ref, "dense");
  }
}

TEST(PerronSolvers, ReversibleChainAllSolversIncludingLanczos) {
  const int n = 90;
  Eigen::VectorXd r;
  const TransitionMatrix P = testing::reversible_chain(n, 3, 7, &r);
  Task task{testing::random_cost(n, 8), 0.05};
  const Eigen::VectorXd w = task.weights();
  const DenseReference ref = dense_reference(P, w);
  QPOperator A(P, w, 1);
  expect_matches(lanczos_reversible(A, r, tight()), ref, "lanczos (declared r)");
  expect_matches(solve_perron(PerronSolver::lanczos, A, tight()), ref, "lanczos (detected r)");
  expect_matches(power_iteration(A, tight()), ref, "power");
  expect_matches(arnoldi_spectra(A, tight()), ref, "arnoldi_spectra");
  expect_matches(arnoldi_arpack(A, tight()), ref, "arnoldi_arpack");
  expect_matches(shift_invert(A, tight()), ref, "shift_invert");
}

// EigenOptions::eigenvalue_hint: a known λ puts shift-invert's first shift next to it (one LU,
// few solves); a hint above the Collatz–Wielandt start shift is not used.
TEST(PerronSolvers, ShiftInvertStartsNextToAHintedEigenvalue) {
  const int n = 80;
  const TransitionMatrix P = testing::random_chain(n, 4, 21);
  Task task{testing::random_cost(n, 22), 0.1};
  const Eigen::VectorXd w = task.weights();
  const DenseReference ref = dense_reference(P, w);
  QPOperator A(P, w, 1);
  const EigenResult cold = shift_invert(A, tight());
  expect_matches(cold, ref, "shift_invert");
  EigenOptions hinted = tight();
  hinted.eigenvalue_hint = ref.lambda;
  const EigenResult warm = shift_invert(A, hinted);
  expect_matches(warm, ref, "shift_invert with the exact hint");
  EXPECT_EQ(warm.factorizations, 1);
  EXPECT_LE(warm.iterations, 3);
  EXPECT_LE(warm.iterations, cold.iterations);
  hinted.eigenvalue_hint = 10 * ref.lambda;  // above the bound: ignored
  const EigenResult ignored = shift_invert(A, hinted);
  expect_matches(ignored, ref, "shift_invert with a hint above the bound");
  EXPECT_EQ(ignored.iterations, cold.iterations);
  hinted.eigenvalue_hint = -1;
  EXPECT_THROW(shift_invert(A, hinted), InputError);
}

TEST(PerronSolvers, UserStartVectorIsUsed) {
  const int n = 60;
  const TransitionMatrix P = testing::random_chain(n, 3, 11);
  Task task{testing::random_cost(n, 12), 0.1};
  const Eigen::VectorXd w = task.weights();
  QPOperator A(P, w, 1);
  const EigenResult exact = shift_invert(A, tight());
  ASSERT_TRUE(exact.ok()) << exact.message;
  EigenOptions warm = tight();
  warm.start = exact.z;
  const EigenResult cold_power = power_iteration(A, tight());
  const EigenResult warm_power = power_iteration(A, warm);
  ASSERT_TRUE(warm_power.ok());
  EXPECT_LE(warm_power.iterations, 2);
  EXPECT_LT(warm_power.iterations, cold_power.iterations);
  const EigenResult warm_arnoldi = arnoldi_spectra(A, warm);
  ASSERT_TRUE(warm_arnoldi.ok()) << warm_arnoldi.message;
  EXPECT_LE(warm_arnoldi.matvecs, arnoldi_spectra(A, tight()).matvecs);
  const EigenResult warm_arpack = arnoldi_arpack(A, warm);
  ASSERT_TRUE(warm_arpack.ok()) << warm_arpack.message;
  EXPECT_LE(warm_arpack.matvecs, arnoldi_arpack(A, tight()).matvecs);
}

TEST(PerronSolvers, TinyBudgetReportsNotConverged) {
  const int n = 80;
  const TransitionMatrix P = testing::random_chain(n, 4, 5);
  Task task{testing::random_cost(n, 6), 0.1};
  const Eigen::VectorXd w = task.weights();
  QPOperator A(P, w, 1);
  EigenOptions o;
  o.tolerance = 1e-14;
  o.max_iterations = 1;
  o.krylov_dimension = 3;
  for (PerronSolver s : {PerronSolver::power, PerronSolver::arnoldi_spectra,
                         PerronSolver::arnoldi_arpack, PerronSolver::shift_invert}) {
    const EigenResult r = solve_perron(s, A, o);
    SCOPED_TRACE(to_string(s));
    EXPECT_EQ(r.status, EigenStatus::not_converged) << r.message;
    EXPECT_FALSE(r.ok());
    EXPECT_FALSE(r.message.empty());
    if (r.z.size() > 0) {
      EXPECT_GT(r.residual, o.tolerance);
      EXPECT_TRUE(r.z.allFinite());
    } else {
      EXPECT_TRUE(std::isinf(r.residual));
    }
  }
}

TEST(PerronSolvers, NonPerronTopVectorIsANumericalIssue) {
  // Dominant eigenpair λ = 3, z ∝ (1, −1, 0): converges, but z is not a Perron vector.
  Eigen::MatrixXd M(3, 3);
  M << 1, -2, 0, -2, 1, 0, 0, 0, 0.5;
  DenseOperator A(M);
  EigenOptions o;
  o.tolerance = 1e-10;
  o.start = Eigen::Vector3d(1.0, 0.3, 0.2);  // has a component along every eigenvector
  for (const EigenResult& r :
       {power_iteration(A, o), arnoldi_spectra(A, o), arnoldi_arpack(A, o), dense_eigen(M, o)}) {
    EXPECT_EQ(r.status, EigenStatus::numerical_issue) << r.message;
    EXPECT_NE(r.message.find("not a Perron vector"), std::string::npos) << r.message;
  }
  o.perron = false;  // as for compressed operators: any sign pattern is accepted
  const EigenResult r = power_iteration(A, o);
  EXPECT_EQ(r.status, EigenStatus::converged) << r.message;
  EXPECT_NEAR(r.lambda, 3.0, 1e-9);
}

TEST(PerronSolvers, StatusIsPrintable) {
  std::ostringstream out;
  out << EigenStatus::converged << ' ' << EigenStatus::not_converged << ' '
      << EigenStatus::numerical_issue;
  EXPECT_EQ(out.str(), "converged not_converged numerical_issue");
  for (const char* name :
       {"power", "arnoldi_spectra", "arnoldi_arpack", "lanczos", "shift_invert", "dense"})
    EXPECT_STREQ(to_string(parse_perron_solver(name)), name);
  EXPECT_THROW(parse_perron_solver("eigs"), InputError);
}

TEST(PerronSolvers, ReversibilityDetectedOnlyWhenItHolds) {
  const int n = 70;
  Eigen::VectorXd r;
  const TransitionMatrix P = testing::reversible_chain(n, 3, 21, &r);
  const ReversibilityCheck check = detect_reversibility(P);
  ASSERT_TRUE(check.reversible) << check.message;
  EXPECT_LE(check.max_asymmetry, 1e-12);
  // Detected r equals D / W up to one scale (the chain is connected through the ring).
  const Eigen::VectorXd ratio = check.r.cwiseQuotient(r);
  EXPECT_LE((ratio.array() / ratio[0] - 1).abs().maxCoeff(), 1e-10);
  EXPECT_TRUE(check_reversibility(P, r).reversible);

  const TransitionMatrix G = testing::random_chain(n, 3, 22);
  const ReversibilityCheck not_rev = detect_reversibility(G);
  EXPECT_FALSE(not_rev.reversible);
  EXPECT_FALSE(not_rev.message.empty());
  Task task{testing::random_cost(n, 1), 0.1};
  const Eigen::VectorXd w = task.weights();
  QPOperator A(G, w, 1);
  // Never assumed: a wrong declaration and a non-reversible chain are both refused.
  EXPECT_THROW(lanczos_reversible(A, Eigen::VectorXd::Ones(n), tight()), InputError);
  EXPECT_THROW(solve_perron(PerronSolver::lanczos, A, tight()), InputError);
  // A perturbed reversible chain fails the numerical symmetry check.
  TransitionMatrix Pp = P;
  Pp.coeffRef(0, 1) *= 1.0 + 1e-6;
  QPOperator Ap(Pp, w, 1);
  EXPECT_THROW(lanczos_reversible(Ap, r, tight()), InputError);
}

TEST(PerronSolvers, OneAndTwoThreadsGiveIdenticalBits) {
  const int n = 6000;  // several row chunks of the parallel mat-vec
  const TransitionMatrix P = testing::reversible_chain(n, 2, 31, nullptr, 20);
  Task task{testing::random_cost(n, 32), 0.2};
  const Eigen::VectorXd w = task.weights();
  QPOperator A1(P, w, 1), A2(P, w, 2);
  EigenOptions o;
  o.tolerance = 1e-9;
  for (PerronSolver s :
       {PerronSolver::power, PerronSolver::arnoldi_spectra, PerronSolver::arnoldi_arpack,
        PerronSolver::lanczos, PerronSolver::shift_invert}) {
    SCOPED_TRACE(to_string(s));
    const EigenResult r1 = solve_perron(s, A1, o), r2 = solve_perron(s, A2, o);
    EXPECT_EQ(r1.status, r2.status);
    EXPECT_EQ(r1.iterations, r2.iterations);
    EXPECT_EQ(r1.matvecs, r2.matvecs);
    EXPECT_EQ(r1.lambda, r2.lambda);
    ASSERT_EQ(r1.z.size(), r2.z.size());
    EXPECT_TRUE((r1.z.array() == r2.z.array()).all());
  }
}

TEST(PerronSolvers, BadInputThrowsNamingTheField) {
  const TransitionMatrix P = testing::random_chain(10, 2, 1);
  const Eigen::VectorXd w = Eigen::VectorXd::Ones(10);
  QPOperator A(P, w, 1);
  EigenOptions o;
  o.tolerance = -1;
  try {
    power_iteration(A, o);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("tolerance"), std::string::npos) << e.what();
  }
  o = EigenOptions{};
  o.start = Eigen::VectorXd::Ones(3);
  EXPECT_THROW(power_iteration(A, o), InputError);
  o.start = Eigen::VectorXd::Zero(10);
  EXPECT_THROW(power_iteration(A, o), InputError);
  o = EigenOptions{};
  o.krylov_dimension = 11;
  EXPECT_THROW(arnoldi_spectra(A, o), InputError);
  const Eigen::VectorXd wrong = Eigen::VectorXd::Ones(9);
  EXPECT_THROW(QPOperator(P, wrong), InputError);
  Task bad{Eigen::VectorXd::Ones(10), -0.1};
  EXPECT_THROW(bad.validate(10), InputError);
  Task nan_task{Eigen::VectorXd::Constant(10, std::nan("")), 0.1};
  EXPECT_THROW(nan_task.validate(10), InputError);
}

}  // namespace
}  // namespace dwplan
