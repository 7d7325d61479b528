#pragma once
// Internal to the Galerkin planner (core/planning/galerkin_*.cpp): sparse products split into
// column blocks of a fixed width, one task per block, so any thread count gives the same bits.
#include <Eigen/SparseCore>

#include "dwplan/tree/diffusion_wavelet_tree.hpp"

namespace dwplan::detail {

/// Columns per block of blocked_product (fixed: never derived from the thread count).
inline constexpr Eigen::Index kGalerkinColumnBlock = 64;

/// A B (column-major sparse), computed block of columns by block of columns in parallel. Each
/// column of the result is Eigen's sparse product of A with that column of B, so the bits equal
/// the serial product's column by column for any `threads`.
SparseMatrixD blocked_product(const SparseMatrixD& A, const SparseMatrixD& B, int threads);

}  // namespace dwplan::detail
