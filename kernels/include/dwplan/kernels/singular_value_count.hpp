#pragma once
// How many singular values of a sparse matrix reach a threshold, without a QR or an SVD.
//
// The diffusion wavelet tree uses it to recognise the fine levels that do not compress (paper
// Algorithm 1, line 2, at levels where T_j still has numerical rank ≈ |X_j|): there the
// Gram–Schmidt QR would spend most of the tree's time only for its result to be replaced by the
// identity (TreeOptions::identity_rank_ratio).
#include <Eigen/SparseCore>

#include <cstdint>

namespace dwplan::kernels {

/// Number of singular values of A (m × n) that are ≥ tau, by Sylvester's law of inertia: the
/// eigenvalues of AᵀA − tau² I below zero are the singular values below tau, and their number is
/// the number of negative pivots D_kk of a sparse LDLᵀ factorization of that matrix (Eigen's
/// SimplicialLDLT, AMD ordering; serial and deterministic). Cost: one sparse product AᵀA and one
/// sparse factorization, far below a QR of A when AᵀA factors with moderate fill.
///
/// Accuracy: exact in exact arithmetic. In floating point AᵀA carries an absolute error of order
/// u ‖A‖₂² (u = 2^-53), so a singular value within a relative u ‖A‖₂² / (2 tau²) of tau may be
/// counted on either side. The function refuses (returns −1) when that band would exceed 1 %:
/// tau² < 64 u ‖A‖₁ ‖A‖_∞ (‖A‖₂² ≤ ‖A‖₁ ‖A‖_∞). LDLᵀ without pivoting is not backward stable on
/// indefinite matrices; it also returns −1 when a pivot is zero or not finite. Callers must use
/// the count only for decisions that stay correct whatever it is (the tree keeps an exact
/// identity basis when it trusts the count and runs its QR otherwise).
///
/// Throws InputError if tau is not finite and > 0 or A has a non-finite entry.
std::int64_t count_singular_values_at_least(const Eigen::SparseMatrix<double>& A, double tau);

}  // namespace dwplan::kernels
