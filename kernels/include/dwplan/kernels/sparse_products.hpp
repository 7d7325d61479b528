#pragma once
// Parallel, deterministic sparse products and the orthonormality checks of the diffusion-wavelet
// tree's QR steps (paper Algorithm 1: T_{j+1} = [Φ_{j+1}]ᵀ T_j² [Φ_{j+1}], and the invariants
// QᵀQ = I, A ≈ QQᵀA of line 2's SparseQR).
#include <Eigen/SparseCore>

namespace dwplan::kernels {

/// ‖QᵀQ − I‖_max for a sparse Q (threads: 0 = all cores). Deterministic. This, span_error and
/// orthogonal_complement switch to dense kernels when Q is at least 10 % full (and a dense copy
/// fits in 512 MiB): same definitions, far faster on the filled-in fine levels.
double orthonormality_error(const Eigen::SparseMatrix<double>& Q, int threads = 0);
/// ‖AᵀB‖_max.
double max_abs_cross(const Eigen::SparseMatrix<double>& A, const Eigen::SparseMatrix<double>& B,
                     int threads = 0);
/// ‖A − QQᵀA‖_F / ‖A‖_F (0 when A = 0). Q orthonormal. Deterministic.
double span_error(const Eigen::SparseMatrix<double>& A, const Eigen::SparseMatrix<double>& Q,
                  int threads = 0);

/// C = A·B computed by column chunks in parallel, entries with |c| ≤ prune_below dropped.
/// When A and B are both at least 25 % full (the fine tree levels' basis changes), each chunk
/// is a dense GEMM (same numbers, another summation order: equal to Eigen's serial sparse
/// product to rounding); otherwise Eigen's sparse product, bit-identical to the serial one.
/// Either way the result is bit-identical for any thread count.
Eigen::SparseMatrix<double> parallel_product(const Eigen::SparseMatrix<double>& A,
                                             const Eigen::SparseMatrix<double>& B, int threads,
                                             double prune_below = 0);

}  // namespace dwplan::kernels
