#pragma once
// When the QR's companions (orthogonal_complement, the products and checks of
// sparse_products.hpp) switch from sparse to dense kernels. Private to kernels/src.
#include <Eigen/SparseCore>

#include <algorithm>
#include <cstdint>

namespace dwplan::kernels::detail {

// ---------------------------------------------------------------------------------------------
// Dense paths for the fine levels, where [Φ_{j+1}]_{Φ_j} fills in (often > 50 % at the fractal's
// levels 2–3): there, sparse–sparse products with dense results cost 5–10× more than dense
// BLAS-3/2 kernels on the same numbers. Used only when Q is at least kDenseShare full and the
// dense copies stay below kDenseMaxEntries doubles; Eigen runs them single-threaded (no OpenMP
// on our targets), so the results do not depend on the thread count either.
constexpr double kDenseShare = 0.1;
constexpr std::int64_t kDenseMaxEntries = std::int64_t{1} << 26;  // 512 MiB per dense copy

inline bool worth_dense(const Eigen::SparseMatrix<double>& Q, std::int64_t extra_cols = 0,
                        double min_share = kDenseShare) {
  const std::int64_t m = Q.rows(), r = Q.cols();
  if (m == 0 || r == 0) return false;
  const double share = static_cast<double>(Q.nonZeros()) / (static_cast<double>(m) * r);
  return share >= min_share && m * std::max(r, extra_cols) <= kDenseMaxEntries;
}

}  // namespace dwplan::kernels::detail
