#pragma once
// Internal to the Galerkin planner: balanced pencils in the log domain (issue 14's multiscale
// part; dwplan/planning/galerkin_planner.hpp, "Balancing"). With d_k the guess of v at the anchor
// of function k and D = diag(e^{−d}), the pencil D⁻¹ M D s = λ D⁻¹ G D s has the eigenvalues of
// (M, G) and the solution s = D⁻¹ w, whose range is small when d ≈ v at the anchors.
#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <cstdint>

#include "dwplan/tree/diffusion_wavelet_tree.hpp"

namespace dwplan::detail {

/// A'_ab = A_ab e^{d_a − d_b} (A's pattern). Entries couple overlapping functions only, whose
/// anchors are near each other, so the factors stay moderate.
SparseMatrixD balance_pencil_matrix(const SparseMatrixD& A, const Eigen::VectorXd& d);

/// A signed sum Σ_k a_k e^{−d_k} in the log domain: value = sign · e^{−neg_log}.
struct SignedLog {
  int sign = 0;        ///< −1, 0 or +1
  double neg_log = 0;  ///< −log |sum| (meaningful when sign ≠ 0)
};

/// out[r] = row r of A times the vector s ⊙ e^{−d} (all rows, in parallel), each a signed
/// log-sum-exp, so no e^{−d} over d's whole range is formed.
void signed_log_product(const Eigen::SparseMatrix<double, Eigen::RowMajor>& A,
                        const Eigen::VectorXd& s, const Eigen::VectorXd& d, int threads,
                        SignedLog* out);

}  // namespace dwplan::detail
