// Balanced Galerkin pencils and log-domain unpacking (core/planning/galerkin_balancing.hpp).
#include "galerkin_balancing.hpp"

#include <cmath>
#include <limits>

#include "dwplan/error.hpp"
#include "dwplan/kernels/parallel.hpp"

namespace dwplan::detail {

SparseMatrixD balance_pencil_matrix(const SparseMatrixD& A, const Eigen::VectorXd& d) {
  DWPLAN_DEMAND(A.rows() == d.size() && A.cols() == d.size(),
                "A " << A.rows() << "x" << A.cols() << ", d " << d.size());
  SparseMatrixD out = A;
  out.makeCompressed();
  for (Eigen::Index c = 0; c < out.outerSize(); ++c)
    for (SparseMatrixD::InnerIterator it(out, c); it; ++it)
      it.valueRef() *= std::exp(d[it.row()] - d[c]);
  return out;
}

void signed_log_product(const Eigen::SparseMatrix<double, Eigen::RowMajor>& A,
                        const Eigen::VectorXd& s, const Eigen::VectorXd& d, int threads,
                        SignedLog* out) {
  DWPLAN_DEMAND(A.cols() == s.size() && s.size() == d.size(),
                "A " << A.rows() << "x" << A.cols() << ", s " << s.size() << ", d " << d.size());
  using Row = Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator;
  kernels::parallel_for_chunks(A.rows(), 2048, threads, [&](std::int64_t r0, std::int64_t r1) {
    for (std::int64_t r = r0; r < r1; ++r) {
      // log|a_k s_k| − d_k per term; the largest sets the scale of the sum.
      double top = -std::numeric_limits<double>::infinity();
      for (Row it(A, r); it; ++it) {
        const double term = it.value() * s[it.col()];
        if (term != 0) top = std::max(top, std::log(std::abs(term)) - d[it.col()]);
      }
      SignedLog result;
      if (std::isfinite(top)) {
        double sum = 0;
        for (Row it(A, r); it; ++it) {
          const double term = it.value() * s[it.col()];
          if (term != 0)
            sum += (term > 0 ? 1.0 : -1.0) * std::exp(std::log(std::abs(term)) - d[it.col()] - top);
        }
        if (sum != 0) {
          result.sign = sum > 0 ? 1 : -1;
          result.neg_log = -(top + std::log(std::abs(sum)));
        }
      }
      out[r] = result;
    }
  });
}

}  // namespace dwplan::detail
