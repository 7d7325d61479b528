// Passive transition from a continuous state (eq. approx_Gaussian), the optimal chain's laws
// (eqs. opt_tran1, opt_tran2) and the receding-horizon control of Proposition 1 (eq. opt_con).
#include <gtest/gtest.h>

#include <Eigen/Dense>

#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "dwplan/control/passive_transition.hpp"
#include "dwplan/control/receding_horizon.hpp"
#include "dwplan/error.hpp"
#include "dwplan/world/fractal_world.hpp"
#include "dwplan/world/state_set.hpp"

namespace dwplan {
namespace {

constexpr double kRowTol = 1e-12;      // passive transition vs a row of P
constexpr double kSumTol = 1e-12;      // laws sum to 1
constexpr double kClosedForm = 1e-12;  // u* against its closed form (relative)
constexpr double kMeanReach = 1e-9;    // Proposition 1: |μ_c(τ) − y_new|

// Compares a sparse vector with row n of a row-major sparse matrix entry by entry.
void expect_matches_row(const Eigen::SparseVector<double>& p, const TransitionMatrix& P,
                        Eigen::Index n, double tol) {
  Eigen::SparseVector<double> row = P.row(n).transpose();
  ASSERT_EQ(p.size(), row.size());
  ASSERT_EQ(p.nonZeros(), row.nonZeros()) << "row " << n;
  Eigen::SparseVector<double>::InnerIterator a(p);
  Eigen::SparseVector<double>::InnerIterator b(row);
  for (; a && b; ++a, ++b) {
    ASSERT_EQ(a.index(), b.index()) << "row " << n;
    EXPECT_NEAR(a.value(), b.value(), tol) << "row " << n << " col " << a.index();
  }
}

double sum_of(const Eigen::SparseVector<double>& p) {
  double s = 0;
  for (Eigen::SparseVector<double>::InnerIterator it(p); it; ++it) s += it.value();
  return s;
}

// The depth-1 fractal (5 rooms, 500 states) and its single-integrator chain (Section VI-A).
struct FractalChain {
  FractalWorld fw;
  SingleIntegrator dynamics{2, 1.0};
  ChainOptions options;
  MarkovChain chain;
  explicit FractalChain(bool weights = true) : fw(make_fractal_world(depth1())) {
    options.h = 0.01;
    options.importance_weights = weights;
    options.threads = 1;
    chain = build_markov_chain(fw.states, dynamics, &fw.world, options);
  }
  static FractalOptions depth1() {
    FractalOptions o;
    o.depth = 1;
    return o;
  }
};

const FractalChain& fractal() {
  static const FractalChain c;
  return c;
}

// ---- passive transition ----------------------------------------------------------------------

TEST(PassiveTransition, ReproducesEveryRowOfTheFractalChainAtTheSamples) {
  const FractalChain& f = fractal();
  const kernels::NeighbourIndex index(f.chain.states);
  for (Eigen::Index n = 0; n < f.chain.states.rows(); ++n) {
    const Eigen::VectorXd x = f.chain.states.row(n).transpose();
    const Eigen::SparseVector<double> p =
        passive_transition_from(f.chain, index, f.dynamics, &f.fw.world, f.options, x);
    expect_matches_row(p, f.chain.P, n, kRowTol);
  }
}

TEST(PassiveTransition, ReproducesRowsWithoutImportanceWeights) {
  const FractalChain f(false);
  const PassiveTransitionModel model(f.chain, f.dynamics, &f.fw.world, f.options);
  for (Eigen::Index n = 0; n < f.chain.states.rows(); n += 7)
    expect_matches_row(model(f.chain.states.row(n).transpose()), f.chain.P, n, kRowTol);
}

TEST(PassiveTransition, ReproducesRowsOfAnAnisotropicDoubleIntegratorChain) {
  // Σ(h) singular in the Euler form → linearized moments (correlated, anisotropic); no world.
  const DoubleIntegrator dynamics(1.0, 1.0);
  ChainOptions options;
  options.h = 0.1;
  options.allow_self_loops = true;
  options.threads = 1;
  const StateSet states =
      grid_states(Eigen::Vector2d(-1, -1), Eigen::Vector2d(1, 1), std::vector<int>{41, 21});
  const MarkovChain chain = build_markov_chain(states, dynamics, nullptr, options);
  const PassiveTransitionModel model(chain, dynamics, nullptr, options);
  // States the chain left isolated (self-loop added) have no admissible sample: InputError.
  Eigen::Index compared = 0;
  for (Eigen::Index n = 0; n < states.rows(); ++n) {
    const Eigen::VectorXd x = states.row(n).transpose();
    const bool isolated = chain.P.row(n).nonZeros() == 1 && chain.P.coeff(n, n) == 1.0;
    if (isolated) {  // either no candidate at all (throws) or only itself (the same self-loop)
      try {
        expect_matches_row(model(x), chain.P, n, kRowTol);
      } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("no admissible sample"), std::string::npos);
      }
      continue;
    }
    expect_matches_row(model(x), chain.P, n, kRowTol);
    ++compared;
  }
  EXPECT_GT(compared, states.rows() * 9 / 10);
}

TEST(PassiveTransition, ContinuousStateGivesALawOnTheFreeSideOfTheWalls) {
  const FractalChain& f = fractal();
  const PassiveTransitionModel model(f.chain, f.dynamics, &f.fw.world, f.options);
  // Just left of the wall between the left room (cell 0,1) and the centre room (cell 1,1), away
  // from the door (centred at y = 1.5): nothing may land in the centre room.
  const Eigen::Vector2d x(0.93, 1.15);
  const Eigen::SparseVector<double> p = model(x);
  EXPECT_NEAR(sum_of(p), 1.0, kSumTol);
  const double r = f.options.mahalanobis_radius * std::sqrt(f.options.h);  // σ = 1
  for (Eigen::SparseVector<double>::InnerIterator it(p); it; ++it) {
    const Eigen::Vector2d y = f.chain.states.row(it.index()).transpose();
    EXPECT_GT(it.value(), 0.0);
    EXPECT_LE((y - x).norm(), r * (1 + 1e-12));
    EXPECT_LT(y[0], 0.95) << "sample " << it.index() << " is behind the wall";
  }
  // Brute force over all samples: the same support (radius, segment tests).
  int expected = 0;
  for (Eigen::Index m = 0; m < f.chain.states.rows(); ++m) {
    const Eigen::Vector2d y = f.chain.states.row(m).transpose();
    if ((y - x).norm() <= r && f.fw.world.segment_free(x.data(), y.data())) ++expected;
  }
  EXPECT_EQ(p.nonZeros(), expected);
}

TEST(PassiveTransition, MatchesTheFormulaAtAContinuousState) {
  // p(x_m|x) ∝ exp(−|x_m − x|² / (2h)) / Ψ(x_m) over the admissible samples (σ = 1, f = 0).
  const FractalChain& f = fractal();
  const PassiveTransitionModel model(f.chain, f.dynamics, &f.fw.world, f.options);
  const Eigen::Vector2d x(1.37, 1.61);
  const Eigen::SparseVector<double> p = model(x);
  double total = 0;
  std::vector<double> w(static_cast<std::size_t>(f.chain.states.rows()), 0.0);
  for (Eigen::SparseVector<double>::InnerIterator it(p); it; ++it) {
    const Eigen::Vector2d y = f.chain.states.row(it.index()).transpose();
    w[static_cast<std::size_t>(it.index())] =
        std::exp(-(y - x).squaredNorm() / (2 * f.options.h)) / f.chain.density[it.index()];
    total += w[static_cast<std::size_t>(it.index())];
  }
  for (Eigen::SparseVector<double>::InnerIterator it(p); it; ++it)
    EXPECT_NEAR(it.value(), w[static_cast<std::size_t>(it.index())] / total, 1e-13);
}

TEST(PassiveTransition, StateWithoutAdmissibleSampleThrowsNamingIt) {
  const FractalChain& f = fractal();
  const PassiveTransitionModel model(f.chain, f.dynamics, &f.fw.world, f.options);
  // Inside the solid corner block (cell 0, 0): every segment is blocked.
  try {
    model(Eigen::Vector2d(0.5, 0.5));
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("x_cur = (0.5, 0.5)"), std::string::npos) << msg;
    EXPECT_NE(msg.find("no admissible sample"), std::string::npos) << msg;
  }
  // Far from every sample, no world.
  const PassiveTransitionModel open(f.chain, f.dynamics, nullptr, f.options);
  EXPECT_THROW(open(Eigen::Vector2d(10, 10)), InputError);
  EXPECT_THROW(open(Eigen::Vector3d(1, 1, 1)), InputError);
  EXPECT_THROW(open(Eigen::Vector2d(std::nan(""), 1)), InputError);
}

TEST(PassiveTransition, MismatchedIndexOrDensityThrows) {
  const FractalChain& f = fractal();
  const StateSet other = f.chain.states.topRows(10);
  const kernels::NeighbourIndex wrong(other);
  EXPECT_THROW(passive_transition_from(f.chain, wrong, f.dynamics, &f.fw.world, f.options,
                                       Eigen::Vector2d(1.5, 1.5)),
               InputError);
  MarkovChain no_density = f.chain;
  no_density.density.resize(0);
  EXPECT_THROW(PassiveTransitionModel(no_density, f.dynamics, &f.fw.world, f.options), InputError);
  const SingleIntegrator three(3, 1.0);
  EXPECT_THROW(PassiveTransitionModel(f.chain, three, &f.fw.world, f.options), InputError);
}

// ---- the optimal chain ---------------------------------------------------------------------

// A positive desirability increasing to the right (towards the fractal's goal).
Eigen::VectorXd test_desirability(const StateSet& states) {
  Eigen::VectorXd z(states.rows());
  for (Eigen::Index n = 0; n < states.rows(); ++n)
    z[n] = std::exp(1.5 * states(n, 0) - 0.3 * std::abs(states(n, 1) - 1.5));
  return z;
}

TEST(OptimalPropagator, MatrixIsDiagPzInversePDiagZ) {
  const FractalChain& f = fractal();
  const Eigen::VectorXd z = test_desirability(f.chain.states);
  const OptimalPropagator pi(f.chain.P, z);
  const Eigen::MatrixXd P = Eigen::MatrixXd(f.chain.P);
  const Eigen::VectorXd pz = P * z;
  const Eigen::MatrixXd ref = pz.cwiseInverse().asDiagonal() * P * z.asDiagonal();
  const Eigen::MatrixXd got = Eigen::MatrixXd(pi.matrix());
  EXPECT_LE((got - ref).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_LE((got.rowwise().sum().array() - 1.0).abs().maxCoeff(), kSumTol);
}

TEST(OptimalPropagator, LawsAgreeWithDenseMatrixPowers) {
  const FractalChain& f = fractal();
  const Eigen::VectorXd z = test_desirability(f.chain.states);
  const OptimalPropagator pi(f.chain.P, z);
  const PassiveTransitionModel model(f.chain, f.dynamics, &f.fw.world, f.options);
  const Eigen::Vector2d x(0.41, 1.52);
  const Eigen::SparseVector<double> p = model(x);
  // eq. opt_tran1 by hand.
  Eigen::VectorXd p1 = Eigen::VectorXd(p).cwiseProduct(z);
  p1 /= p1.sum();
  const Eigen::SparseVector<double> first = pi.first_step(p);
  EXPECT_LE((Eigen::VectorXd(first) - p1).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_EQ(first.nonZeros(), p.nonZeros());
  // eq. opt_tran2: k − 1 products with the dense P*.
  const Eigen::MatrixXd pstar = Eigen::MatrixXd(pi.matrix());
  Eigen::RowVectorXd ref = p1.transpose();
  for (int k = 1; k <= 12; ++k) {
    const Eigen::SparseVector<double> law = pi.law_after(p, k);
    EXPECT_NEAR(sum_of(law), 1.0, kSumTol) << "k = " << k;
    EXPECT_LE((Eigen::VectorXd(law).transpose() - ref).cwiseAbs().maxCoeff(), 1e-15) << "k = " << k;
    ref = ref * pstar;
  }
  // step() is one product, with the same bits as law_after's internal steps.
  const Eigen::SparseVector<double> two = pi.step(pi.first_step(p));
  const Eigen::SparseVector<double> two_ref = pi.law_after(p, 2);
  ASSERT_EQ(two.nonZeros(), two_ref.nonZeros());
  EXPECT_EQ((Eigen::VectorXd(two) - Eigen::VectorXd(two_ref)).cwiseAbs().maxCoeff(), 0.0);
}

TEST(OptimalPropagator, RejectsBadDesirabilities) {
  const FractalChain& f = fractal();
  Eigen::VectorXd z = Eigen::VectorXd::Ones(f.chain.states.rows());
  z[3] = 0;
  EXPECT_THROW(OptimalPropagator(f.chain.P, z), InputError);
  z[3] = std::numeric_limits<double>::infinity();
  EXPECT_THROW(OptimalPropagator(f.chain.P, z), InputError);
  EXPECT_THROW(OptimalPropagator(f.chain.P, Eigen::VectorXd::Ones(4)), InputError);
  const OptimalPropagator pi(f.chain.P, Eigen::VectorXd::Ones(f.chain.states.rows()));
  EXPECT_THROW(pi.law_after(Eigen::SparseVector<double>(f.chain.states.rows()), 0), InputError);
  EXPECT_THROW(pi.first_step(Eigen::SparseVector<double>(f.chain.states.rows())), InputError);
  EXPECT_THROW(pi.step(Eigen::SparseVector<double>(7)), InputError);
}

// ---- control of Proposition 1 --------------------------------------------------------------

TEST(ControlPlan, SingleIntegratorIsTheStraightLineVelocity) {
  // A = 0, G = I, Σ(τ) = τσ² I: u*(t) = (y_new − x_cur)/τ for all t.
  const SingleIntegrator dynamics(2, 0.7);
  const Eigen::Vector2d x(0.3, -1.2), y(0.45, -1.1);
  const double tau = 0.1;
  const ControlPlan plan(dynamics, x, y, tau);
  const Eigen::Vector2d expected = (y - x) / tau;
  for (double t : {0.0, 0.013, 0.05, 0.0999, 0.1}) {
    const Eigen::VectorXd u = plan.control(t);
    EXPECT_LE((u - expected).norm(), kClosedForm * expected.norm()) << "t = " << t;
  }
}

TEST(ControlPlan, DoubleIntegratorMatchesTheMinimumEnergyClosedForm) {
  // A = [[0, 1], [0, 0]], G = (0, g): Σ(τ) = g²σ² [[τ³/3, τ²/2], [τ²/2, τ]], e^{Aᵀs} = [[1, 0],
  // [s, 1]], so u*(t) = −(12 / (g τ⁴)) [((τ−t)τ − τ²/2) e_r + (τ³/3 − (τ−t)τ²/2) e_v],
  // e = μ(τ) − y_new, μ(τ) = (r + τ v, v).
  const double g = -9.81, sigma = 0.3, tau = 0.25;
  const DoubleIntegrator dynamics(g, sigma);
  const Eigen::Vector2d x(0.2, -0.4), y(0.1, 0.3);
  const ControlPlan plan(dynamics, x, y, tau);
  const Eigen::Vector2d e = Eigen::Vector2d(x[0] + tau * x[1], x[1]) - y;
  for (double t : {0.0, 0.05, 0.125, 0.2, 0.25}) {
    const double s = tau - t;
    const double expected =
        -(12.0 / (g * std::pow(tau, 4))) *
        ((s * tau - tau * tau / 2) * e[0] + (tau * tau * tau / 3 - s * tau * tau / 2) * e[1]);
    const Eigen::VectorXd u = plan.control(t);
    ASSERT_EQ(u.size(), 1);
    EXPECT_NEAR(u[0], expected, 1e-10 * std::abs(expected) + 1e-12) << "t = " << t;
  }
}

// Integrates dμ_c/dt = A μ_c + G u*(t) + c by classical RK4 with n steps.
Eigen::VectorXd controlled_mean(const ControlPlan& plan, int n) {
  const double dt = plan.tau() / n;
  Eigen::VectorXd mu = plan.x_cur();
  auto rhs = [&](double t, const Eigen::VectorXd& m) {
    return Eigen::VectorXd(plan.A() * m + plan.G() * plan.control(t) + plan.c());
  };
  for (int i = 0; i < n; ++i) {
    const double t = i * dt;
    const Eigen::VectorXd k1 = rhs(t, mu);
    const Eigen::VectorXd k2 = rhs(t + dt / 2, mu + dt / 2 * k1);
    const Eigen::VectorXd k3 = rhs(t + dt / 2, mu + dt / 2 * k2);
    const Eigen::VectorXd k4 = rhs(std::min(t + dt, plan.tau()), mu + dt * k3);
    mu += dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
  }
  return mu;
}

TEST(ControlPlan, ControlledMeanOfADampedOscillatorReachesYNew) {
  // Proposition 1 on a linear system: μ_c(τ) = y_new. RK4 with 2000 steps: error ~ (τ/2000)⁴.
  Eigen::Matrix2d a;
  a << 0, 1, -4, -0.6;
  const LinearDynamics dynamics(a, Eigen::Vector2d(0.3, -0.2), Eigen::Vector2d(0, 1.5), 0.8);
  const Eigen::Vector2d x(0.5, -0.1), y(0.2, 0.4);
  const ControlPlan plan(dynamics, x, y, 0.7);
  EXPECT_LE((controlled_mean(plan, 2000) - y).norm(), kMeanReach);
  // Without control the mean would miss y_new by far (the test has teeth).
  EXPECT_GT((plan.passive_mean() - y).norm(), 0.1);
}

TEST(ControlPlan, ControlledMeanOfAThreeStateTwoInputSystemReachesYNew) {
  Eigen::Matrix3d a;
  a << -0.5, 1.0, 0.2, 0.0, -0.3, 1.0, 0.4, -1.0, -0.8;
  Eigen::Matrix<double, 3, 2> g;
  g << 1, 0, 0, 0, 0.5, 1;
  const LinearDynamics dynamics(a, Eigen::Vector3d(0.1, 0.0, -0.3), g, 1.3);
  const Eigen::Vector3d x(1.0, -0.5, 0.25), y(0.6, 0.1, 0.0);
  const ControlPlan plan(dynamics, x, y, 0.4);
  EXPECT_LE((controlled_mean(plan, 2000) - y).norm(), kMeanReach);
}

TEST(ControlPlan, UncontrollablePairAndBadArgumentsThrow) {
  // G = (1, 0) with A = 0: the second coordinate gets no noise, Σ(τ) is singular.
  const LinearDynamics stuck(Eigen::Matrix2d::Zero(), Eigen::Vector2d::Zero(),
                             Eigen::Vector2d(1, 0), 1.0);
  try {
    ControlPlan(stuck, Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 1), 0.1);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("not controllable"), std::string::npos) << e.what();
  }
  const SingleIntegrator si(2, 1.0);
  EXPECT_THROW(ControlPlan(si, Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 1), 0.0), InputError);
  EXPECT_THROW(ControlPlan(si, Eigen::Vector2d(0, 0), Eigen::Vector3d(1, 1, 1), 0.1), InputError);
  const ControlPlan plan(si, Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 1), 0.1);
  EXPECT_THROW(plan.control(-0.01), InputError);
  EXPECT_THROW(plan.control(0.11), InputError);
  EXPECT_NO_THROW(plan.control(0.1 * (1 + 1e-13)));
}

// ---- one receding-horizon step on the fractal -----------------------------------------------

TEST(RecedingHorizon, PlanFromASampleFollowsTheOptimalChain) {
  const FractalChain& f = fractal();
  const Eigen::VectorXd z = test_desirability(f.chain.states);
  const OptimalPropagator pi(f.chain.P, z);
  const PassiveTransitionModel model(f.chain, f.dynamics, &f.fw.world, f.options);
  const Eigen::MatrixXd pstar = Eigen::MatrixXd(pi.matrix());
  RecedingHorizonOptions ro;
  ro.k_rhc = 10;
  const Eigen::MatrixXd X = f.chain.states;
  for (Eigen::Index n : {0, 123, 250, 499}) {
    const Eigen::VectorXd x = X.row(n).transpose();
    const RecedingHorizonPlan plan = plan_receding_horizon(model, pi, x, ro);
    // From a sample, Pr(x[1]) is row n of P*, Pr(x[k]) row n of (P*)^k.
    EXPECT_LE((Eigen::VectorXd(plan.first_step).transpose() - pstar.row(n)).cwiseAbs().maxCoeff(),
              1e-12);
    Eigen::RowVectorXd law = pstar.row(n);
    for (int k = 1; k < ro.k_rhc; ++k) law = law * pstar;
    EXPECT_LE((Eigen::VectorXd(plan.law).transpose() - law).cwiseAbs().maxCoeff(), 1e-12);
    const Eigen::VectorXd y = (law * X).transpose();
    EXPECT_LE((plan.y_new() - y).norm(), 1e-12);
    EXPECT_DOUBLE_EQ(plan.control.tau(), f.options.h * ro.k_rhc);
    // The single integrator's control is the straight-line velocity to y_new.
    const Eigen::VectorXd u = plan.control.control(0.0);
    EXPECT_LE((u - (y - x) / plan.control.tau()).norm(), 1e-10);
  }
  ro.k_rhc = 0;
  EXPECT_THROW(plan_receding_horizon(model, pi, X.row(0).transpose(), ro), InputError);
}

}  // namespace
}  // namespace dwplan
