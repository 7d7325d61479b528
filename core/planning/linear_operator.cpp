#include "dwplan/planning/linear_operator.hpp"

#include <cmath>

#include "dwplan/error.hpp"
#include "dwplan/kernels/parallel.hpp"

namespace dwplan {
namespace {

// Rows per parallel task: large enough to amortize scheduling, small enough to balance 2 cores.
constexpr std::int64_t kRowGrain = 2048;

// y_n = scale_n · Σ_k A_nk x_k in storage order (one fixed operation sequence per row).
template <class Scale>
void sparse_matvec(const TransitionMatrix& A, const double* x, double* y, int threads,
                   const Scale& scale) {
  const auto* outer = A.outerIndexPtr();
  const auto* inner = A.innerIndexPtr();
  const double* values = A.valuePtr();
  const bool compressed = A.isCompressed();
  const auto* nnz = A.innerNonZeroPtr();
  kernels::parallel_for_chunks(A.rows(), kRowGrain, threads, [&](std::int64_t b, std::int64_t e) {
    for (std::int64_t n = b; n < e; ++n) {
      const auto begin = outer[n];
      const auto end = compressed ? outer[n + 1] : begin + nnz[n];
      double sum = 0;
      for (auto k = begin; k < end; ++k) sum += values[k] * x[inner[k]];
      y[n] = scale(n) * sum;
    }
  });
}

}  // namespace

QPOperator::QPOperator(const TransitionMatrix& P, const Eigen::VectorXd& q_weights, int threads)
    : P_(P), q_(q_weights), threads_(threads) {
  DWPLAN_REQUIRE(P.rows() == P.cols(),
                 "QPOperator: P is " << P.rows() << " x " << P.cols() << ", must be square");
  DWPLAN_REQUIRE(q_weights.size() == P.rows(),
                 "QPOperator: " << q_weights.size() << " weights for " << P.rows() << " states");
  for (Eigen::Index n = 0; n < q_weights.size(); ++n)
    DWPLAN_REQUIRE(
        std::isfinite(q_weights[n]) && q_weights[n] >= 0,
        "QPOperator: weight[" << n << "] = " << q_weights[n] << " must be finite and >= 0");
  DWPLAN_REQUIRE(threads >= 0, "QPOperator: threads = " << threads << " must be >= 0");
}

void QPOperator::perform_op(const double* x, double* y) const {
  const double* q = q_.data();
  sparse_matvec(P_, x, y, threads_, [q](std::int64_t n) { return q[n]; });
}

SparseOperator::SparseOperator(const TransitionMatrix& A, int threads) : A_(A), threads_(threads) {
  DWPLAN_REQUIRE(A.rows() == A.cols(), "SparseOperator: matrix is " << A.rows() << " x " << A.cols()
                                                                    << ", must be square");
  DWPLAN_REQUIRE(threads >= 0, "SparseOperator: threads = " << threads << " must be >= 0");
}

void SparseOperator::perform_op(const double* x, double* y) const {
  sparse_matvec(A_, x, y, threads_, [](std::int64_t) { return 1.0; });
}

DenseOperator::DenseOperator(const Eigen::MatrixXd& A) : A_(A) {
  DWPLAN_REQUIRE(A.rows() == A.cols(), "DenseOperator: matrix is " << A.rows() << " x " << A.cols()
                                                                   << ", must be square");
}

void DenseOperator::perform_op(const double* x, double* y) const {
  Eigen::Map<const Eigen::VectorXd> xv(x, A_.cols());
  Eigen::Map<Eigen::VectorXd> yv(y, A_.rows());
  yv.noalias() = A_ * xv;
}

TransitionMatrix qp_matrix(const TransitionMatrix& P, const Eigen::VectorXd& q_weights) {
  DWPLAN_REQUIRE(q_weights.size() == P.rows(),
                 "qp_matrix: " << q_weights.size() << " weights for " << P.rows() << " rows");
  TransitionMatrix A = P;
  A.makeCompressed();
  for (Eigen::Index n = 0; n < A.outerSize(); ++n)
    for (TransitionMatrix::InnerIterator it(A, n); it; ++it) it.valueRef() *= q_weights[n];
  return A;
}

}  // namespace dwplan
