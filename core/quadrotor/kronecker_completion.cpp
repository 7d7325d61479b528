// The matrix-free Bellman completion on a Kronecker chain (kronecker_completion.hpp).
#include "dwplan/quadrotor/kronecker_completion.hpp"

#include <Eigen/IterativeLinearSolvers>
#include <Eigen/SparseCore>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>
#include <unsupported/Eigen/IterativeSolvers>
#include <utility>

#include "dwplan/error.hpp"

namespace dwplan {
namespace {

// A = λ̂ I − Q_F P_FF on the |F| entries of F, applied through the |X|-state Kronecker operator
// Q P (the pattern of Eigen's matrix-free solver example). Not thread-safe (scratch vectors);
// used by one solver in one function.
class MaskedBellmanMatrix;

}  // namespace
}  // namespace dwplan

namespace Eigen::internal {
template <>
struct traits<dwplan::MaskedBellmanMatrix>
    : public Eigen::internal::traits<Eigen::SparseMatrix<double>> {};
}  // namespace Eigen::internal

namespace dwplan {
namespace {

class MaskedBellmanMatrix : public Eigen::EigenBase<MaskedBellmanMatrix> {
 public:
  using Scalar = double;
  using RealScalar = double;
  using StorageIndex = int;
  enum {
    ColsAtCompileTime = Eigen::Dynamic,
    MaxColsAtCompileTime = Eigen::Dynamic,
    IsRowMajor = false
  };

  MaskedBellmanMatrix(const KroneckerOperator& qp, std::vector<Eigen::Index> members,
                      double lambda_hat)
      : qp_(qp),
        members_(std::move(members)),
        lambda_(lambda_hat),
        full_x_(Eigen::VectorXd::Zero(qp.rows())),
        full_y_(qp.rows()) {}

  Eigen::Index rows() const { return static_cast<Eigen::Index>(members_.size()); }
  Eigen::Index cols() const { return rows(); }

  template <typename Rhs>
  Eigen::Product<MaskedBellmanMatrix, Rhs, Eigen::AliasFreeProduct> operator*(
      const Eigen::MatrixBase<Rhs>& x) const {
    return Eigen::Product<MaskedBellmanMatrix, Rhs, Eigen::AliasFreeProduct>(*this, x.derived());
  }

  /// y += alpha · A x (x, y of size |F|).
  template <typename X, typename Y>
  void add_product(const X& x, Y& y, double alpha) const {
    const Eigen::Index m = rows();
    for (Eigen::Index r = 0; r < m; ++r) full_x_[members_[static_cast<std::size_t>(r)]] = x[r];
    qp_.perform_op(full_x_.data(), full_y_.data());
    for (Eigen::Index r = 0; r < m; ++r)
      y[r] += alpha * (lambda_ * x[r] - full_y_[members_[static_cast<std::size_t>(r)]]);
    ++products_;
  }

  std::int64_t products() const { return products_; }

 private:
  const KroneckerOperator& qp_;
  std::vector<Eigen::Index> members_;
  double lambda_;
  mutable Eigen::VectorXd full_x_, full_y_;  // full_x_ is zero off F
  mutable std::int64_t products_ = 0;
};

// Jacobi preconditioner with a given inverse diagonal (the preconditioner concept of Eigen's
// iterative solvers: compute/analyzePattern/factorize/solve/info).
class InverseDiagonal {
 public:
  InverseDiagonal() = default;
  template <typename M>
  InverseDiagonal& analyzePattern(const M&) {
    return *this;
  }
  template <typename M>
  InverseDiagonal& factorize(const M&) {
    return *this;
  }
  template <typename M>
  InverseDiagonal& compute(const M&) {
    return *this;
  }
  void set(Eigen::VectorXd inverse) { inverse_ = std::move(inverse); }
  template <typename Rhs>
  Eigen::VectorXd solve(const Rhs& b) const {
    return inverse_.cwiseProduct(b);
  }
  Eigen::ComputationInfo info() const { return Eigen::Success; }

 private:
  Eigen::VectorXd inverse_;
};

}  // namespace
}  // namespace dwplan

namespace Eigen::internal {
template <typename Rhs>
struct generic_product_impl<dwplan::MaskedBellmanMatrix, Rhs, SparseShape, DenseShape, GemvProduct>
    : generic_product_impl_base<dwplan::MaskedBellmanMatrix, Rhs,
                                generic_product_impl<dwplan::MaskedBellmanMatrix, Rhs>> {
  using Scalar = typename Product<dwplan::MaskedBellmanMatrix, Rhs>::Scalar;
  template <typename Dest>
  static void scaleAndAddTo(Dest& dst, const dwplan::MaskedBellmanMatrix& lhs, const Rhs& rhs,
                            const Scalar& alpha) {
    lhs.add_product(rhs, dst, alpha);
  }
};
}  // namespace Eigen::internal

namespace dwplan {
namespace {

using Clock = std::chrono::steady_clock;

constexpr int kGmresRestart = 50;
constexpr int kBicgstabPasses = 3;

// diag(P) of the Kronecker product: Π_f F_f(i_f, i_f).
Eigen::VectorXd kronecker_diagonal(const std::vector<KroneckerFactor>& factors) {
  std::vector<Eigen::VectorXd> diagonals;
  for (const KroneckerFactor& f : factors) {
    Eigen::VectorXd d = Eigen::VectorXd::Zero(f.rows());
    if (f.is_dense()) {
      d = f.dense().diagonal();
    } else {
      const TransitionMatrix& s = f.sparse();
      for (Eigen::Index r = 0; r < s.outerSize(); ++r)
        for (TransitionMatrix::InnerIterator it(s, r); it; ++it)
          if (it.index() == r) d[r] += it.value();
    }
    diagonals.push_back(std::move(d));
  }
  return kronecker_vector(diagonals);
}

}  // namespace

void KroneckerCompletionOptions::validate() const {
  DWPLAN_REQUIRE(std::isfinite(tolerance) && tolerance > 0 && tolerance < 1,
                 "KroneckerCompletionOptions.tolerance = " << tolerance << " must be in (0, 1)");
  DWPLAN_REQUIRE(max_iterations >= 1, "KroneckerCompletionOptions.max_iterations = "
                                          << max_iterations << " must be >= 1");
  DWPLAN_REQUIRE(z_floor > 0 && z_floor < 1,
                 "KroneckerCompletionOptions.z_floor = " << z_floor << " must be in (0, 1)");
  DWPLAN_REQUIRE(
      std::isfinite(resolve_below) && resolve_below >= 0 && resolve_below < 1,
      "KroneckerCompletionOptions.resolve_below = " << resolve_below << " must be in [0, 1)");
  DWPLAN_REQUIRE(threads >= 0,
                 "KroneckerCompletionOptions.threads = " << threads << " must be >= 0");
}

KroneckerCompletion complete_desirability_kronecker(
    const std::vector<KroneckerFactor>& chain_factors, const Eigen::VectorXd& q_weights,
    double lambda_hat, const Eigen::VectorXd& z_raw, const std::vector<char>& region,
    const KroneckerCompletionOptions& options) {
  const auto t0 = Clock::now();
  options.validate();
  const KroneckerOperator qp(chain_factors, q_weights, options.threads);  // checks the weights
  const Eigen::Index N = qp.rows();
  DWPLAN_REQUIRE(q_weights.size() == N && z_raw.size() == N,
                 "complete_desirability_kronecker: the chain has "
                     << N << " states, q has " << q_weights.size() << " and z has " << z_raw.size()
                     << " values");
  DWPLAN_REQUIRE(region.empty() || static_cast<Eigen::Index>(region.size()) == N,
                 "complete_desirability_kronecker: the region has "
                     << region.size() << " entries for " << N << " states");
  DWPLAN_REQUIRE(std::isfinite(lambda_hat) && lambda_hat > 0,
                 "complete_desirability_kronecker: lambda_hat = " << lambda_hat << " must be > 0");
  const double z_floor = options.z_floor;
  KroneckerCompletion result;
  FlooredDesirability& out = result.desirability;
  out.z = normalize_desirability(z_raw, z_floor);
  result.method = "none";

  // F = the region and the entries below the floor (or resolve_below), in state order.
  const double below = std::max(z_floor, options.resolve_below);
  std::vector<Eigen::Index> members;
  for (Eigen::Index n = 0; n < N; ++n) {
    if (out.z[n] <= 0) ++out.nonpositive;
    const bool in_region = !region.empty() && region[static_cast<std::size_t>(n)] != 0;
    if (in_region || out.z[n] < below) members.push_back(n);
  }
  const Eigen::Index m = static_cast<Eigen::Index>(members.size());
  result.solved = m;
  if (m == N || m == 0) {
    // Nothing to solve, or nothing left as boundary values: keep the projection (floored).
    finish_floored(out, z_floor);
    result.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    return result;
  }

  // b = Q_F P_FK ẑ_K: Q P applied to ẑ with zeros on F, restricted to F.
  Eigen::VectorXd boundary = out.z;
  for (Eigen::Index n : members) boundary[n] = 0;
  Eigen::VectorXd qpz(N);
  qp.perform_op(boundary.data(), qpz.data());
  Eigen::VectorXd rhs(m), guess(m), inverse_diagonal(m);
  const Eigen::VectorXd p_diagonal = kronecker_diagonal(chain_factors);
  for (Eigen::Index r = 0; r < m; ++r) {
    const Eigen::Index n = members[static_cast<std::size_t>(r)];
    rhs[r] = qpz[n];
    guess[r] = std::max(out.z[n], 0.0);
    const double d = lambda_hat - q_weights[n] * p_diagonal[n];
    inverse_diagonal[r] = d != 0 && std::isfinite(d) ? 1 / d : 1.0;
  }

  const MaskedBellmanMatrix A(qp, members, lambda_hat);
  Eigen::VectorXd zF = guess;
  std::ostringstream message;
  const double rhs_norm = rhs.norm();
  if (rhs_norm == 0) {
    // No path to K at all: z_F = 0 solves the system (→ floored).
    zF.setZero();
    result.method = "none";
  } else {
    auto verified = [&](const Eigen::VectorXd& x) {
      if (!x.allFinite()) return static_cast<double>(INFINITY);
      Eigen::VectorXd r = rhs;
      A.add_product(x, r, -1.0);
      return r.norm() / rhs_norm;
    };
    // BiCGSTAB, restarted from its iterate (a fresh residual) while its recurrence residual has
    // drifted from the verified one and the budget lasts.
    Eigen::BiCGSTAB<MaskedBellmanMatrix, InverseDiagonal> bicgstab;
    bicgstab.setTolerance(options.tolerance);
    bicgstab.compute(A);
    bicgstab.preconditioner().set(inverse_diagonal);
    result.method = "bicgstab/jacobi";
    result.residual = INFINITY;
    for (int pass = 0; pass < kBicgstabPasses; ++pass) {
      const int budget = options.max_iterations - static_cast<int>(result.iterations);
      if (budget <= 0) break;
      bicgstab.setMaxIterations(budget);
      const Eigen::VectorXd start = zF;
      zF = bicgstab.solveWithGuess(rhs, start);
      result.iterations += std::max<Eigen::Index>(bicgstab.iterations(), 1);
      const double previous = result.residual;
      result.residual = verified(zF);
      if (!zF.allFinite()) {
        zF = start.allFinite() ? start : guess;
        result.residual = verified(zF);
        break;
      }
      if (result.residual <= options.tolerance || !(result.residual < 0.5 * previous)) break;
    }
    const int left = options.max_iterations - static_cast<int>(result.iterations);
    if (!(result.residual <= options.tolerance) && left > 0) {
      // BiCGSTAB stalled or broke down: restarted GMRES from its iterate (or from the guess).
      Eigen::GMRES<MaskedBellmanMatrix, InverseDiagonal> gmres;
      gmres.setTolerance(options.tolerance);
      gmres.setMaxIterations(left);
      gmres.set_restart(kGmresRestart);
      gmres.compute(A);
      gmres.preconditioner().set(inverse_diagonal);
      const Eigen::VectorXd start = zF;
      zF = gmres.solveWithGuess(rhs, start);
      result.iterations += gmres.iterations();
      result.method = "bicgstab+gmres/jacobi";
      result.residual = verified(zF);
    }
    if (!zF.allFinite()) {
      result.status = EigenStatus::numerical_issue;
      message << "the iterative solve of the " << m
              << "-state Bellman completion produced non-finite values; those states are "
                 "floored";
      zF.setZero();
    } else if (!(result.residual <= options.tolerance)) {
      result.status = EigenStatus::not_converged;
      message << "the " << m << "-state Bellman completion stopped at relative residual "
              << result.residual << " > tolerance " << options.tolerance << " after "
              << result.iterations << " iterations (" << result.method << "); its iterate is used";
    }
  }
  result.message = message.str();

  for (Eigen::Index r = 0; r < m; ++r) {
    const Eigen::Index n = members[static_cast<std::size_t>(r)];
    const double value = zF[r];
    out.z[n] = std::isfinite(value) && value > 0 ? value : 0.0;  // 0: floored by finish_floored()
  }
  const double zmax = out.z.maxCoeff();
  if (zmax > 1) out.z /= zmax;  // a region holding the old maximum may exceed it
  for (Eigen::Index n : members)
    if (out.z[n] >= z_floor) ++out.completed;
  finish_floored(out, z_floor);
  result.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  return result;
}

}  // namespace dwplan
