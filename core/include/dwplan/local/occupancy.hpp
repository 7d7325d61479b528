#pragma once
// The optimal chain and its occupancy (paper Section IV-C; Algorithm 3 lines 1–10, eqs. opt_pi,
// opt_tran1, opt_tran2):
//   P*  = diag(P ẑ)⁻¹ P diag(ẑ)                              (Alg. 3 line 1)
//   p₁  = Pr(x[1] | x_cur, π*) ∝ p(·|x_cur) ẑ                 (eq. opt_tran1)
//   d   = (1/k_LP) Σ_{k=1}^{k_LP} Pr(x[k] | x_cur, π*)         (occupancy, eq. opt_tran2)
//         computed in the compressed domain (Alg. 3 lines 3–10):
//         p̄ = p₁ Φ_l, P̄* = Φ_lᵀ (P*)^{2^l} Φ_l, k_LP / 2^l compressed steps, d = d̄ Φ_lᵀ
//
// Nothing of size |X| × |X| is formed densely, and (P*)^{2^l} is never formed: P̄* is obtained
// by applying P* 2^l times to the (sparse) columns of Φ_l.
#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <cstdint>

#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/tree/diffusion_wavelet_tree.hpp"

namespace dwplan {

/// The optimal transition matrix under a desirability ẑ (Alg. 3 line 1; eq. opt_pi):
///   P*_nm = P_nm ẑ_m / Σ_m' P_nm' ẑ_m'.
/// Row-stochastic (rows sum to 1 within 1e-12), with exactly P's sparsity pattern (no entry is
/// dropped, even one that underflows). Built once per ẑ.
struct OptimalTransition {
  TransitionMatrix P_star;     ///< P*, |X| × |X|, row-major
  TransitionMatrix P_star_t;   ///< (P*)ᵀ, row-major: the forward step p ← p P* is P_star_t · p
  Eigen::VectorXd expected_z;  ///< P ẑ (the normalizers, all > 0)
};

/// P* from P (square, row-stochastic) and ẑ (size |X|, finite, > 0: e.g. PlanResult::z, already
/// floored). InputError otherwise.
OptimalTransition optimal_transition(const TransitionMatrix& P, const Eigen::VectorXd& z);

/// Pr(x[1] = x | x_cur, π*) = p(x|x_cur) ẑ(x) / Σ_x' p(x'|x_cur) ẑ(x')   (eq. opt_tran1).
/// p_passive: the passive row p(·|x_cur) over the |X| samples (finite, ≥ 0, positive sum; it
/// need not be normalized). z: finite, > 0, same size. Returns a dense distribution summing to 1.
Eigen::VectorXd optimal_first_step(const Eigen::SparseVector<double>& p_passive,
                                   const Eigen::VectorXd& z);

/// Reference occupancy at full resolution (eq. opt_tran2):
///   d = (1/k_LP) Σ_{k=1}^{k_LP} p_k,  p_{k+1} = p_k P*,  p_1 = `p1`,
/// by k_LP − 1 sparse mat-vecs. p1: size |X|, finite. k_lp ≥ 1. When p1 is a distribution, d is
/// one (≥ 0, Σ d = 1 within 1e-12).
Eigen::VectorXd occupancy_full(const OptimalTransition& opt, const Eigen::VectorXd& p1, int k_lp,
                               int threads = 0);

/// P̄* = Φ_lᵀ (P*)^{2^l} Φ_l (Alg. 3 line 4), the optimal chain on the abstract states of level l
/// with time step 2^l. Built once per (ẑ, l) and reused by every re-plan with that ẑ.
struct CompressedOptimalChain {
  int level = 0;  ///< l
  int steps = 1;  ///< 2^l, fine steps per compressed step
  /// P̄*, |X_l| × |X_l|, row-major (nearly full when l ≥ 1: |X_l| is small by design; exactly
  /// P* at l = 0). Rows sum to ≈ 1 only as far as V_l carries the mass.
  TransitionMatrix P_bar;
  TransitionMatrix P_bar_t;         ///< (P̄*)ᵀ, row-major: the compressed step p̄ ← p̄ P̄*
  std::int64_t propagated_nnz = 0;  ///< nnz of (P*)^{2^l} Φ_l (|X| × |X_l|, never stored)
  double seconds = 0;
};

/// Builds P̄* by applying P* 2^l times to each column of Φ_l (sparse, 8 columns per task, over
/// the columns; never (P*)^{2^l} nor anything |X| × |X|), then P̄* = Φ_lᵀ [(P*)^{2^l} Φ_l].
/// At l = 0, P̄* = P* (Φ_0 = I). 0 ≤ l ≤ tree.levels(); the tree must have |X| states.
/// Cost: 2^l · Σ_c Σ_{m ∈ supp(col c)} nnz(P*_{:,m}) flops; memory nnz((P*)^{2^l} Φ_l).
/// l ≤ 20 (2^l steps). InputError otherwise.
CompressedOptimalChain compress_optimal_chain(const DiffusionWaveletTree& tree,
                                              const OptimalTransition& opt, int level,
                                              int threads = 0);

/// Occupancy in the compressed domain (Alg. 3 lines 3–10):
///   p̄ = p1 Φ_l;  d̄ = (1/K) Σ_{t=1}^{K} p̄ (P̄*)^{t−1},  K = k_LP / 2^l;  d = d̄ Φ_lᵀ.
/// It averages the compressed steps k = 1, 1 + 2^l, …, 1 + (K−1) 2^l, each projected on V_l,
/// so d can have small negative entries and Σ d = Σ (p1 Φ_l ...)Φ_lᵀ only approximates 1.
/// At l = 0 it equals occupancy_full bit for bit. k_lp must be a positive multiple of 2^l
/// (InputError naming k_lp and 2^l).
Eigen::VectorXd occupancy_compressed(const DiffusionWaveletTree& tree,
                                     const CompressedOptimalChain& chain, const Eigen::VectorXd& p1,
                                     int k_lp, int threads = 0);
/// Same, building the compressed chain first (use the overload above to reuse it).
Eigen::VectorXd occupancy_compressed(const DiffusionWaveletTree& tree, const OptimalTransition& opt,
                                     const Eigen::VectorXd& p1, int level, int k_lp,
                                     int threads = 0);

}  // namespace dwplan
