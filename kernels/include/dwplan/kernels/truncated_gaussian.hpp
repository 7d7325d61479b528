#pragma once
// One row of the truncated Gaussian of paper eq. approx_Gaussian,
//   P(x_m | μ, Σ) ∝ N(x_m; μ, Σ) / Ψ(x_m)  for the candidates with ‖L⁻¹(x_m − μ)‖² ≤ r²,
// piece by piece. The chain's assembly (transition_assembly.hpp, every row of P) and the passive
// transition from a continuous state (dwplan/control/passive_transition.hpp, one row at x_cur)
// both call these, so that the passive transition at a sample reproduces that row of P bit for
// bit. Inline: the row loops call them once per candidate.
//
// Per row: Σ = L Lᵀ (cholesky_lower); the candidates are the states within the Euclidean
// search_radius of μ (the smallest ball holding the Mahalanobis ellipsoid); each is kept when its
// whitened distance q = mahalanobis2(...) ≤ r²; the kept ones get the weights of
// normalize_gaussian_row.
#include <cmath>
#include <cstddef>

#include "dwplan/kernels/state_matrix.hpp"
#include "dwplan/kernels/transition_assembly.hpp"

namespace dwplan::kernels {

/// In-place Cholesky of the d × d row-major SPD matrix a into its lower factor L (the upper part
/// is left as is). Returns false unless every pivot is positive and finite (Σ not positive
/// definite, or NaN/Inf in it).
inline bool cholesky_lower(double* a, int d) {
  for (int j = 0; j < d; ++j) {
    double diag = a[j * d + j];
    for (int k = 0; k < j; ++k) diag -= a[j * d + k] * a[j * d + k];
    if (!(diag > 0) || !std::isfinite(diag)) return false;
    const double ljj = std::sqrt(diag);
    a[j * d + j] = ljj;
    for (int i = j + 1; i < d; ++i) {
      double s = a[i * d + j];
      for (int k = 0; k < j; ++k) s -= a[i * d + k] * a[j * d + k];
      a[i * d + j] = s / ljj;
    }
  }
  return true;
}

/// q = ‖L⁻¹(x − μ)‖², the squared Mahalanobis distance of x from μ under Σ = L Lᵀ (l from
/// cholesky_lower), by forward substitution; d ≤ kMaxStateDim.
inline double mahalanobis2(const double* l, int d, const double* x, const double* mu) {
  double v[kMaxStateDim];
  double q = 0;
  for (int i = 0; i < d; ++i) {
    double s = x[i] - mu[i];
    for (int k = 0; k < i; ++k) s -= l[i * d + k] * v[k];
    v[i] = s / l[i * d + i];
    q += v[i] * v[i];
  }
  return q;
}

/// The Euclidean radius r·sqrt(λ_max(Σ)) that holds the ellipsoid q ≤ r² (cov is Σ, d × d
/// row-major), inflated by a few ulps so that rounding never loses a candidate the whitened test
/// accepts: q ≤ r² is what decides.
inline double search_radius(const double* cov, int d, double r) {
  return r * std::sqrt(max_eigenvalue_symmetric(cov, d)) * (1.0 + 1e-12);
}

/// A row's weights once normalized: they stand in [begin, end); sum is their sum before the
/// division (not positive or not finite: the row has no usable weight).
struct GaussianRow {
  std::size_t end = 0;
  double sum = 0;
};

/// Turns the candidates cols[k] with whitened distances vals[k], k in [begin, end) in ascending
/// column order, into the row's probabilities: weights exp(−(q − q_min)/2) / Ψ(x_m) (density =
/// Ψ, or null for none; the Gaussian's normalization and the shift by the row's smallest q,
/// q_min, cancel in the normalization and keep the weights from underflowing for any r); exact
/// zeros (only when r is huge) are dropped, moving the rest forward; the others are summed in
/// column order and divided by the sum.
template <class Index>
GaussianRow normalize_gaussian_row(Index* cols, double* vals, std::size_t begin, std::size_t end,
                                   double q_min, const double* density) {
  GaussianRow row;
  std::size_t k_out = begin;
  for (std::size_t k = begin; k < end; ++k) {
    double weight = std::exp(-0.5 * (vals[k] - q_min));
    if (density) weight /= density[cols[k]];
    if (weight == 0) continue;
    cols[k_out] = cols[k];
    vals[k_out] = weight;
    row.sum += weight;
    ++k_out;
  }
  for (std::size_t k = begin; k < k_out; ++k) vals[k] /= row.sum;
  row.end = k_out;
  return row;
}

}  // namespace dwplan::kernels
