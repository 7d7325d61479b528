// Singular values above a threshold by the inertia of AᵀA − tau² I (see
// dwplan/kernels/singular_value_count.hpp).
#include "dwplan/kernels/singular_value_count.hpp"

#include <Eigen/SparseCholesky>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "dwplan/error.hpp"

namespace dwplan::kernels {

std::int64_t count_singular_values_at_least(const Eigen::SparseMatrix<double>& A, double tau) {
  using SpMat = Eigen::SparseMatrix<double>;
  DWPLAN_REQUIRE(std::isfinite(tau) && tau > 0,
                 "count_singular_values_at_least: tau = " << tau << " must be finite and > 0");
  const Eigen::Index n = A.cols();
  if (n == 0) return 0;
  // ‖A‖₁ (largest column sum) and ‖A‖_∞ (largest row sum) bound ‖A‖₂² ≤ ‖A‖₁ ‖A‖_∞.
  std::vector<double> row_sum(static_cast<std::size_t>(A.rows()), 0.0);
  double norm_1 = 0;
  for (Eigen::Index c = 0; c < A.outerSize(); ++c) {
    double col_sum = 0;
    for (SpMat::InnerIterator it(A, c); it; ++it) {
      DWPLAN_REQUIRE(std::isfinite(it.value()), "count_singular_values_at_least: A("
                                                    << it.row() << ", " << it.col()
                                                    << ") = " << it.value() << " is not finite");
      col_sum += std::abs(it.value());
      row_sum[static_cast<std::size_t>(it.row())] += std::abs(it.value());
    }
    norm_1 = std::max(norm_1, col_sum);
  }
  const double norm_inf = row_sum.empty() ? 0.0 : *std::max_element(row_sum.begin(), row_sum.end());
  const double unit_roundoff = std::numeric_limits<double>::epsilon() / 2;
  if (tau * tau < 64 * unit_roundoff * norm_1 * norm_inf) return -1;  // the band would exceed 1 %

  SpMat G = SpMat(A.transpose()) * A;
  SpMat shift(n, n);
  shift.setIdentity();
  G -= (tau * tau) * shift;
  Eigen::SimplicialLDLT<SpMat> ldlt(G);
  if (ldlt.info() != Eigen::Success) return -1;
  const Eigen::VectorXd D = ldlt.vectorD();
  std::int64_t negative = 0;
  for (Eigen::Index k = 0; k < D.size(); ++k) {
    if (!std::isfinite(D[k]) || D[k] == 0) return -1;
    if (D[k] < 0) ++negative;
  }
  return static_cast<std::int64_t>(n) - negative;
}

}  // namespace dwplan::kernels
