#pragma once
// Phase (iv), issue 15: local planning (paper Section IV-C, Algorithm 3, eqs. opt_tran1 and
// opt_tran2) on the localized tree (dwplan/tree/localized_tree.hpp), whose bases are not
// orthonormal, refining a global plan of plan_galerkin (dwplan/planning/galerkin_planner.hpp):
//   P*  = diag(P ẑ)⁻¹ P diag(ẑ)                               (Alg. 3 line 1)
//   p₁  ∝ p(·|x_cur) ẑ                                         (eq. opt_tran1)
//   d   = (1/k_LP) Σ_{k=1}^{k_LP} Pr(x[k] | x_cur, π*)          (eq. opt_tran2, Alg. 3 lines 3–10)
//   s   = d |Ψ_{0:l−1}|, Ψ_j = tree.wavelet_functions(j)        (Alg. 3 line 11)
//   Ψ_LP ⊂ Ψ_{0:l−1} by score (top-K or a threshold)           (Alg. 3 line 12)
//   (Bᵀ Q P B) w = λ (Bᵀ B) w,  B = [Φ_l, Ψ_LP], from [w_l; 0]  (Alg. 3 line 13, as a pencil)
//   ẑ   = B w, with the planner's nonpositive policy             (Alg. 3 line 14)
// With V_j = V_{j+1} ⊕ W_j on this tree, [Φ_l, Ψ_{l−1}, …, Ψ_0] spans V_0: adding every wavelet
// gives the full-resolution solution, adding none gives the global plan.
//
// Where it differs from the orthonormal LocalPlanner (dwplan/local/local_planner.hpp), and why:
//  - The Galerkin pencil with G = BᵀB on the right, not the Euclidean projection BᵀQPB alone:
//    Φ_l and the wavelets are neither orthonormal nor orthogonal to each other.
//  - P* and p₁ are built from the plan's v̂ (log domain): P*_nm = P_nm e^{−(v̂_m − c_n)} / Σ_m'
//    P_nm' e^{−(v̂_m' − c_n)} with c_n = min over row n's support, so ẑ below 1e-308 (depth ≥ 4)
//    never divides 0 by 0.
//  - The occupancy is computed at full resolution by k_LP sparse steps p ← p P* (cost k_LP ·
//    nnz P; measured in bench/localized_local_benchmark.cpp). The compressed route of Alg. 3
//    lines 3–10 would need G_l⁻¹ on every step (Φ_l is not orthonormal) and lose the density's
//    positivity, which is what the scores are made of.
//  - The pencil is balanced (LocalizedLocalOptions::balanced): with d_k = v̂ at the anchor of
//    function k and D = diag(e^{−d}), the pencil (D⁻¹ M D) s = λ (D⁻¹ G D) s, w = D s, has the same
//    eigenvalues and a solution of small range, and ẑ is unpacked in the log domain
//    (v̂_n = −log Σ_k B_nk s_k e^{−d_k}, a signed log-sum-exp). This is the iterative
//    (shift-invert) path. The dense path ("dense_qr") orthonormalizes B by a pivoted QR instead
//    (B is numerically rank deficient) and forms ẑ = U y unbalanced (fine while v̂ spans ≲ 30).
//  - M = Bᵀ Q P B is formed blockwise with sparse products: the Φ_l block is the global plan's
//    M_l = GalerkinOperators::galerkin_matrix (the task's region rows only), Ψᵀ Q K_l uses K_l =
//    P Φ_l by rows, and the rest touches only the selected wavelets' supports.
//
// Typical use:
//   const GalerkinOperators ops = GalerkinOperators::build(tree, P, l);      // once per tree
//   const PlanResult global = plan_galerkin(tree, ops, P, task, {});         // level l
//   LocalizedLocalPlanner local(tree, ops, P, task, global, {});  // P*, M_l, Ψ_{0:l−1}: once
//   LocalizedLocalResult r = local.plan(p_passive);   // per re-plan; r.v is the local v̂
//
// Measured (tests/localized_local_planner_test.cpp, depth-2 fractal, room level l = 8, 25 bases;
// errors = mean |v − v̂| after the weighted-median offset, weights = the occupancy over 4 · 2^l
// steps / the rooms on the way):
//   defaults (k_LP = 4 · 2^l, K = 10 % of |X|):  0.250 → 0.629, 0.382 → 0.602, 640 completed
//   k_LP = 16 · 2^l, K = 1 % of |X|:             0.250 → 0.150, 0.382 → 0.125, none completed
// Within 4 · 2^l steps the occupancy never reaches the goal, whose 0-cost disk V_l cannot resolve
// and which sets the value scale (λ̂ stays 0.991392, exact 0.991932), and B w goes negative where
// many wavelets are added; a horizon that reaches the goal fixes λ̂. Not monotone in K.
// Cost (bench/localized_local_benchmark.cpp, depth 3): 2.4 s with k_LP = 16 · 2^l, K = 1 % (the
// room-level global plan takes 17 ms); the defaults reach dim 1,375 > dense_max_size and the
// shift-invert path stalls on the ill-conditioned pencil.
//
// Every parallel loop writes disjoint outputs in a fixed order: 1 and 2 threads give the same bits.
#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <cstdint>
#include <string>
#include <vector>

#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/local/augmented_wavelets.hpp"
#include "dwplan/local/local_plan_options.hpp"
#include "dwplan/planning/desirability_policy.hpp"
#include "dwplan/planning/galerkin_planner.hpp"
#include "dwplan/planning/multiscale_planner.hpp"
#include "dwplan/planning/task.hpp"
#include "dwplan/tree/localized_tree.hpp"

namespace dwplan {

struct LocalizedLocalOptions {
  /// k_LP in fine steps (≥ 1). 0 = the default 4 · 2^l (level l's functions diffuse over 2^l
  /// steps; four of them are about the time the robot needs to leave its room).
  int k_lp = 0;
  WaveletSelection selection = WaveletSelection::top_k;  ///< Alg. 3 line 12
  /// K for top_k (≥ 0). 0 = ⌊max_share · |X|⌋. Capped at the candidates and at max_share · |X|.
  std::int64_t top_k = 0;
  double score_threshold = 0.05;  ///< threshold: s ≥ this · max s (and s > 0), in (0, 1]
  /// At most ⌊max_share · |X|⌋ wavelets are added, whatever the selection, in (0, 1].
  double max_share = 0.1;
  bool balanced = true;          ///< the balanced pencil and log-domain unpacking (see the header)
  double tolerance = 1e-10;      ///< pencil residual ‖M w − λ G w‖ / ‖G w‖, > 0
  int max_iterations = 300;      ///< inverse-iteration steps (≥ 1)
  int max_refactorizations = 6;  ///< LU refactorizations with a closer shift (≥ 0)
  /// Pencils with |X_l| + |Ψ_LP| ≤ this are solved densely (dense_qr, O(|X| dim²)); larger ones by
  /// shift-invert from [w_l; 0] on the (balanced) pencil. In [0, 3000].
  std::int64_t dense_max_size = 800;
  /// Dense problems ("dense_qr"): B = [Φ_l, Ψ_LP] is orthonormalized by a column-pivoted QR
  /// (it is numerically rank deficient: see solve_reduced_dense in core/local/
  /// localized_local_planner.cpp); pivots R_kk ≤ rank_tolerance · R_00 are dropped. In [0, 1e-3].
  double rank_tolerance = 1e-13;
  double z_floor = 1e-12;  ///< floor of ẑ relative to max ẑ, in (0, 1)
  NonpositivePolicy nonpositive_policy = NonpositivePolicy::bellman_completion;
  int threads = 0;  ///< ≥ 0; 0 = all cores; results do not depend on it
  /// Throws InputError naming the field, its value and the bound.
  void validate() const;
};

/// The wavelets of levels 0 … l−1 of a localized tree side by side (Ψ_j = Φ_j[:, wavelet_indices
/// (j)], unpacked, unit-norm columns; levels with C_j = I contribute none).
struct LocalizedWaveletDictionary {
  int level = 0;                           ///< l
  SparseMatrixD psi;                       ///< |X| × Σ_j dim W_j, column-major
  std::vector<WaveletId> ids;              ///< per column: level j, column of Φ_j
  std::vector<std::int64_t> anchors;       ///< per column: the state the function is anchored at
  std::vector<std::int64_t> level_offset;  ///< first column of level j (size l + 1)
};
/// 0 ≤ level ≤ tree.levels() (InputError otherwise).
LocalizedWaveletDictionary localized_wavelet_dictionary(const LocalizedTree& tree, int level);

/// P* in the log domain from v̂ (|X| finite values; P square, row-stochastic; InputError
/// otherwise): returns (P*)ᵀ row-major, so the forward step p ← p P* is a row-parallel product.
TransitionMatrix optimal_transition_transposed(const TransitionMatrix& P,
                                               const Eigen::VectorXd& v_hat);
/// p₁ ∝ p(·|x_cur) e^{−v̂} (eq. opt_tran1), summing to 1. p_passive: ≥ 0, finite, positive sum.
Eigen::VectorXd optimal_first_step_from_values(const Eigen::SparseVector<double>& p_passive,
                                               const Eigen::VectorXd& v_hat);
/// d = (1/k_LP) Σ_{k=1}^{k_LP} p_k, p_{k+1} = p_k P* (eq. opt_tran2): k_LP − 1 sparse steps.
Eigen::VectorXd occupancy_from_transposed(const TransitionMatrix& P_star_t,
                                          const Eigen::VectorXd& p1, int k_lp, int threads = 0);

/// One augmented pencil (Alg. 3 line 13) and its solution.
struct LocalizedLocalResult {
  int level = 0, k_lp = 0;
  Eigen::VectorXd first_step, occupancy;  ///< p₁ and d (full resolution, ≥ 0, Σ = 1)
  Eigen::VectorXd scores;                 ///< s over the dictionary
  std::vector<std::int64_t> selected;     ///< dictionary columns of Ψ_LP, best first
  std::vector<WaveletId> selected_ids;
  std::int64_t candidate_wavelets = 0;  ///< dictionary size
  EigenStatus status = EigenStatus::not_converged;
  std::string message;
  std::string method;         ///< "dense_qr" or "shift_invert"
  double lambda = 0;          ///< λ̂ of the augmented pencil
  double residual = 0;        ///< of the (balanced) pencil, ‖M' s − λ G' s‖ / ‖G' s‖
  std::int64_t dim = 0;       ///< |X_l| + |Ψ_LP|
  std::int64_t wavelets = 0;  ///< |Ψ_LP|
  std::int64_t nnz = 0;       ///< nnz M
  std::int64_t rank = 0;      ///< dense_qr: numerical rank of B (rank_tolerance); else dim
  std::int64_t iterations = 0;
  Eigen::VectorXd z, v;  ///< ẑ = B w after the nonpositive policy (max 1), v̂ = −log ẑ
  std::int64_t nonpositive = 0, floored = 0, completed = 0;
  double occupancy_seconds = 0, score_seconds = 0, form_seconds = 0, solve_seconds = 0,
         unpack_seconds = 0, seconds = 0;
};

/// The augmented pencil for a chosen Ψ_LP, unbalanced: M = Bᵀ Q P B, G = Bᵀ B, B = [Φ_l, Ψ_LP].
struct AugmentedPencil {
  SparseMatrixD M, G, B;
  Eigen::VectorXd d;  ///< balancing exponents per column (v̂ at its anchor − min; 0 if unbalanced)
};

class LocalizedLocalPlanner {
 public:
  /// ops: built from this tree and P at the plan's level; plan: plan_galerkin's result on them
  /// (finite v). Keeps references to tree, ops, P and task (they must outlive the planner).
  /// InputError for bad options, mismatched sizes or levels.
  LocalizedLocalPlanner(const LocalizedTree& tree, const GalerkinOperators& ops,
                        const TransitionMatrix& P, const Task& task, const PlanResult& plan,
                        const LocalizedLocalOptions& options);

  /// Algorithm 3 from the passive row p(·|x_cur) (≥ 0, finite, positive sum, size |X|).
  LocalizedLocalResult plan(const Eigen::SparseVector<double>& p_passive) const;
  /// Alg. 3 lines 13–14 only, for a given Ψ_LP (dictionary columns, distinct, in range).
  LocalizedLocalResult solve(const std::vector<std::int64_t>& selected) const;
  /// The pencil `solve` works on (for tests and diagnostics).
  AugmentedPencil pencil(const std::vector<std::int64_t>& selected) const;

  int level() const { return level_; }
  int k_lp() const { return k_lp_; }
  const LocalizedWaveletDictionary& dictionary() const { return dictionary_; }
  const TransitionMatrix& optimal_transposed() const { return P_star_t_; }
  double setup_seconds() const { return setup_seconds_; }

 private:
  const LocalizedTree& tree_;
  const GalerkinOperators& ops_;
  const TransitionMatrix& P_;
  const Task& task_;
  LocalizedLocalOptions options_;
  int level_ = 0, k_lp_ = 1;
  Eigen::VectorXd weights_, v_global_, w_l_;
  double lambda_global_ = 0;
  TransitionMatrix P_star_t_;
  LocalizedWaveletDictionary dictionary_;
  SparseMatrixD M_l_, G_l_, phi_t_, k_t_;  // M_l, Φ_lᵀΦ_l, Φ_lᵀ, K_lᵀ (= rows of P Φ_l)
  double setup_seconds_ = 0;
};

}  // namespace dwplan
