#include <Spectra/SymEigsSolver.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <vector>

#include "dwplan/error.hpp"
#include "dwplan/kernels/parallel.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "perron_common.hpp"

namespace dwplan {
namespace {

constexpr std::int64_t kRowGrain = 2048;

// Value of row n of a row-major sparse matrix at column m (0 when not stored).
double entry(const TransitionMatrix& A, Eigen::Index n, Eigen::Index m) {
  const auto* inner = A.innerIndexPtr();
  const auto begin = A.outerIndexPtr()[n];
  const auto end = A.isCompressed() ? A.outerIndexPtr()[n + 1] : begin + A.innerNonZeroPtr()[n];
  const auto* it = std::lower_bound(inner + begin, inner + end, static_cast<int>(m));
  if (it == inner + end || *it != m) return 0.0;
  return A.valuePtr()[it - inner];
}

// Checks, for every stored P_nm > 0 (n ≠ m), that |f(n,m) − f(m,n)| ≤ tolerance · max(...) with
// f(n, m) = scale_row[n] · P_nm · scale_col[m]. Fills the asymmetry fields of `check`.
void check_edges(const TransitionMatrix& P, const Eigen::VectorXd& scale_row,
                 const Eigen::VectorXd& scale_col, double tolerance, ReversibilityCheck& check) {
  check.max_asymmetry = 0;
  check.worst_row = check.worst_col = -1;
  for (Eigen::Index n = 0; n < P.outerSize(); ++n) {
    for (TransitionMatrix::InnerIterator it(P, n); it; ++it) {
      const Eigen::Index m = it.col();
      if (m == n || it.value() == 0) continue;
      const double forward = scale_row[n] * it.value() * scale_col[m];
      const double backward = scale_row[m] * entry(P, m, n) * scale_col[n];
      const double denom = std::max(std::abs(forward), std::abs(backward));
      const double asym = denom > 0 ? std::abs(forward - backward) / denom : 0.0;
      if (!(asym <= check.max_asymmetry)) {  // also catches NaN
        check.max_asymmetry = std::isnan(asym) ? std::numeric_limits<double>::infinity() : asym;
        check.worst_row = n;
        check.worst_col = m;
      }
    }
  }
  check.reversible = check.max_asymmetry <= tolerance;
  if (!check.reversible) {
    std::ostringstream why;
    why << "max asymmetry " << check.max_asymmetry << " at (" << check.worst_row << ", "
        << check.worst_col << ") exceeds tolerance " << tolerance;
    check.message = why.str();
  }
}

// B x = a ⊙ (P (b ⊙ x)), the symmetrized Q P.
class SymmetrizedOp {
 public:
  using Scalar = double;
  SymmetrizedOp(const TransitionMatrix& P, const Eigen::VectorXd& a, const Eigen::VectorXd& b,
                int threads)
      : P_(P), a_(a), b_(b), tmp_(P.rows()), threads_(threads) {}
  Eigen::Index rows() const { return P_.rows(); }
  Eigen::Index cols() const { return P_.rows(); }
  void perform_op(const double* x, double* y) const {
    const Eigen::Index n = P_.rows();
    for (Eigen::Index i = 0; i < n; ++i) tmp_[i] = b_[i] * x[i];
    const auto* outer = P_.outerIndexPtr();
    const auto* inner = P_.innerIndexPtr();
    const double* values = P_.valuePtr();
    const bool compressed = P_.isCompressed();
    const auto* nnz = P_.innerNonZeroPtr();
    const double* t = tmp_.data();
    kernels::parallel_for_chunks(n, kRowGrain, threads_, [&](std::int64_t lo, std::int64_t hi) {
      for (std::int64_t i = lo; i < hi; ++i) {
        const auto begin = outer[i];
        const auto end = compressed ? outer[i + 1] : begin + nnz[i];
        double sum = 0;
        for (auto k = begin; k < end; ++k) sum += values[k] * t[inner[k]];
        y[i] = a_[i] * sum;
      }
    });
  }

 private:
  const TransitionMatrix& P_;
  const Eigen::VectorXd& a_;
  const Eigen::VectorXd& b_;
  mutable Eigen::VectorXd tmp_;
  int threads_;
};

}  // namespace

ReversibilityCheck check_reversibility(const TransitionMatrix& P, const Eigen::VectorXd& r,
                                       double tolerance) {
  DWPLAN_REQUIRE(P.rows() == P.cols(),
                 "check_reversibility: P is " << P.rows() << " x " << P.cols());
  DWPLAN_REQUIRE(r.size() == P.rows(), "check_reversibility: r has " << r.size() << " values for "
                                                                     << P.rows() << " states");
  DWPLAN_REQUIRE(tolerance > 0, "check_reversibility: tolerance = " << tolerance << " must be > 0");
  for (Eigen::Index n = 0; n < r.size(); ++n)
    DWPLAN_REQUIRE(std::isfinite(r[n]) && r[n] > 0, "check_reversibility: r["
                                                        << n << "] = " << r[n]
                                                        << " must be positive and finite");
  ReversibilityCheck check;
  check.r = r;
  check_edges(P, r, Eigen::VectorXd::Ones(r.size()), tolerance, check);
  return check;
}

ReversibilityCheck detect_reversibility(const TransitionMatrix& P, double tolerance) {
  DWPLAN_REQUIRE(P.rows() == P.cols(),
                 "detect_reversibility: P is " << P.rows() << " x " << P.cols());
  DWPLAN_REQUIRE(tolerance > 0,
                 "detect_reversibility: tolerance = " << tolerance << " must be > 0");
  const Eigen::Index n = P.rows();
  ReversibilityCheck check;
  std::vector<double> log_r(n, 0.0);
  std::vector<int> component(n, -1);
  std::vector<Eigen::Index> queue;
  queue.reserve(n);
  int components = 0;
  for (Eigen::Index root = 0; root < n; ++root) {
    if (component[root] >= 0) continue;
    component[root] = components;
    queue.assign(1, root);
    for (std::size_t head = 0; head < queue.size(); ++head) {
      const Eigen::Index i = queue[head];
      for (TransitionMatrix::InnerIterator it(P, i); it; ++it) {
        const Eigen::Index j = it.col();
        if (j == i || it.value() == 0) continue;
        const double back = entry(P, j, i);
        if (!(back > 0)) {
          std::ostringstream why;
          why << "pattern not symmetric: P(" << i << ", " << j << ") = " << it.value() << " but P("
              << j << ", " << i << ") = " << back;
          check.message = why.str();
          check.worst_row = i;
          check.worst_col = j;
          check.max_asymmetry = 1;
          return check;
        }
        if (component[j] < 0) {
          component[j] = components;
          log_r[j] = log_r[i] + std::log(it.value()) - std::log(back);
          queue.push_back(j);
        }
      }
    }
    // Scale the component to max r = 1.
    double top = -std::numeric_limits<double>::infinity();
    for (Eigen::Index k : queue) top = std::max(top, log_r[k]);
    for (Eigen::Index k : queue) log_r[k] -= top;
    ++components;
  }
  check.r.resize(n);
  for (Eigen::Index k = 0; k < n; ++k) {
    check.r[k] = std::exp(log_r[k]);
    if (!(check.r[k] > 0)) {
      std::ostringstream why;
      why << "measure underflows: log r[" << k << "] = " << log_r[k];
      check.message = why.str();
      check.max_asymmetry = std::numeric_limits<double>::infinity();
      return check;
    }
  }
  check_edges(P, check.r, Eigen::VectorXd::Ones(n), tolerance, check);
  return check;
}

EigenResult lanczos_reversible(const QPOperator& A, const Eigen::VectorXd& r,
                               const EigenOptions& options, double symmetry_tolerance) {
  detail::WallTimer timer;
  const Eigen::Index n = A.rows();
  options.validate(n);
  DWPLAN_REQUIRE(n >= 3, "lanczos: needs n >= 3 (n = " << n << ")");
  DWPLAN_REQUIRE(r.size() == n, "lanczos: r has " << r.size() << " values for " << n << " states");
  const Eigen::VectorXd& q = A.weights();
  for (Eigen::Index i = 0; i < n; ++i) {
    DWPLAN_REQUIRE(std::isfinite(r[i]) && r[i] > 0,
                   "lanczos: r[" << i << "] = " << r[i] << " must be positive and finite");
    DWPLAN_REQUIRE(q[i] > 0, "lanczos: Q weight[" << i << "] = " << q[i] << " must be > 0");
  }
  const Eigen::VectorXd a = (r.array() * q.array()).sqrt().matrix();
  const Eigen::VectorXd b = (q.array() / r.array()).sqrt().matrix();
  ReversibilityCheck symmetry;
  check_edges(A.P(), a, b, symmetry_tolerance, symmetry);
  DWPLAN_REQUIRE(
      symmetry.reversible,
      "lanczos: diag(sqrt(r Q)) P diag(sqrt(Q / r)) is not symmetric: " << symmetry.message);

  EigenResult result;
  SymmetrizedOp op(A.P(), a, b, A.threads());
  const int ncv = detail::krylov_dimension(options, n);
  Eigen::VectorXd u0 = detail::start_vector(options, n).cwiseQuotient(b);
  // Lanczos converges on B's residual ‖B u − θ u‖ / ‖u‖; the residual on Q P of z = b ⊙ u can be
  // larger by up to max b / min b. When it is, retry (warm, from u) with a tighter library
  // tolerance, at most 3 times.
  double library_tolerance = options.tolerance;
  bool claimed = false;
  std::string detail;
  for (int attempt = 0; attempt < 4; ++attempt) {
    Spectra::SymEigsSolver<SymmetrizedOp> eigs(op, 1, ncv);
    eigs.init(u0.data());
    claimed = false;
    try {
      eigs.compute(Spectra::SortRule::LargestAlge, options.max_iterations, library_tolerance);
      claimed = eigs.info() == Spectra::CompInfo::Successful;
    } catch (const std::exception& e) {
      detail = std::string("Spectra threw: ") + e.what();
    }
    result.iterations += eigs.num_iterations();
    result.matvecs += eigs.num_operations();
    if (!claimed) {
      if (detail.empty()) detail = "Spectra: NotConverging";
      break;
    }
    const Eigen::MatrixXd vectors = eigs.eigenvectors();
    if (vectors.cols() < 1) break;
    u0 = vectors.col(0);
    result.z = u0.cwiseProduct(b);
    detail::verify_residual(A, result);
    if (result.residual <= options.tolerance || !std::isfinite(result.residual)) break;
    library_tolerance *= std::max(1e-6, 0.5 * options.tolerance / result.residual);
  }
  detail::finalize(A, options, claimed, false, detail, result);
  result.seconds = timer.seconds();
  return result;
}

}  // namespace dwplan
