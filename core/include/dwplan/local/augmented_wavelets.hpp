#pragma once
// The paper's Algorithm 3, lines 11–14 (Section IV-C): the wavelets Ψ_{0:l−1} scored by the
// occupancy d (occupancy.hpp), the best of them added to Φ_l, and the eigenproblem re-solved on
// the augmented basis (V_0 = V_l ⊕ W_{l−1} ⊕ … ⊕ W_0):
//   s   = d |Ψ_{0:l−1}|                                       (Alg. 3 line 11)
//   Ψ_LP ⊂ Ψ_{0:l−1} by score (top-K or a threshold)          (Alg. 3 line 12)
//   w   = top eigenvector of Bᵀ Q P B, B = [Φ_l Ψ_LP], from [w_l; 0]  (Alg. 3 line 13)
//   ẑ   = B w, with the planner's floor policy (floor_desirability)   (Alg. 3 line 14)
//
// Known limitation (measured, bench/local_planning_benchmark): line 13 is a Euclidean Galerkin
// projection of the non-symmetric Q P. On the paper's fractal task (level 8, v range 11, z down
// to 1.6e-5 away from the goal, spectral gap λ₁ − λ₂ = 0.0019) adding the best-scored 2.5–10 %
// of the wavelets leaves λ̂ unchanged (4.8e-4 relative error) but makes 360–580 entries of ẑ
// nonpositive (floored), so the d-weighted mean |v − v̂| grows from 0.69 to 6.7–7.7. Adding
// wavelets is not monotone even on mild tasks (tests/local_planner_test.cpp); only with all of
// them (V_0) is the solution exact. Callers should compare `solution.nonpositive` with the
// global plan's before trusting the local ẑ.
#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <cstdint>
#include <string>
#include <vector>

#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/local/local_plan_options.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "dwplan/planning/task.hpp"
#include "dwplan/tree/diffusion_wavelet_tree.hpp"

namespace dwplan {

/// Which wavelet a dictionary column is: column `column` of Ψ_level (0 ≤ level < l).
struct WaveletId {
  int level = 0;
  std::int64_t column = 0;
};

/// All wavelets of levels 0 … l−1, unpacked (Ψ_j = Φ_j [Ψ_j]_{Φ_j}) side by side:
/// |X| × (|X| − |X_l|) sparse, orthonormal columns (⟂ Φ_l). Built once per (tree, l).
struct WaveletDictionary {
  int level = 0;                           ///< l
  SparseMatrixD psi;                       ///< [Ψ_0 … Ψ_{l−1}], column-major
  std::vector<WaveletId> ids;              ///< per column
  std::vector<std::int64_t> level_offset;  ///< first column of level j (size l + 1)
};
/// Requires 0 ≤ l ≤ tree.levels() and a tree built with compute_wavelets (InputError
/// otherwise, unless l = 0, where the dictionary is empty).
WaveletDictionary wavelet_dictionary(const DiffusionWaveletTree& tree, int level);

/// s = d |Ψ_{0:l−1}| (Alg. 3 line 11): s_c = Σ_x d(x) |ψ_c(x)|, one dot product per column
/// (parallel over columns, deterministic). d: size |X|, finite.
Eigen::VectorXd wavelet_scores(const WaveletDictionary& dictionary, const Eigen::VectorXd& d,
                               int threads = 0);

/// Dictionary columns of Ψ_LP, in descending score order (ties: lower column index first).
/// top_k: the K highest (LocalPlanOptions::resolved_top_k); threshold: s ≥ score_threshold ·
/// max s and s > 0 (at most max_wavelets when set). Empty when there are no wavelets.
std::vector<std::int64_t> select_wavelets(const Eigen::VectorXd& scores,
                                          const LocalPlanOptions& options);

/// The augmented eigenproblem (Alg. 3 lines 13–14).
struct AugmentedSolution {
  EigenStatus status = EigenStatus::not_converged;
  std::string message;
  std::string method;         ///< "dense" or "power"
  double lambda = 0;          ///< λ̂ of Bᵀ Q P B
  double residual = 0;        ///< ‖M w − λ̂ w‖/‖w‖
  std::int64_t dim = 0;       ///< |X_l| + |Ψ_LP|
  std::int64_t wavelets = 0;  ///< |Ψ_LP|
  std::int64_t nnz = 0;       ///< nnz M
  /// Power steps from [w_l; 0] and from 1 (−1 when not run: dense without cold_start_reference;
  /// cold without cold_start_reference).
  std::int64_t warm_iterations = -1, cold_iterations = -1;
  Eigen::VectorXd w;  ///< coordinates in B, oriented so that w · [w_l; 0] ≥ 0
  Eigen::VectorXd z;  ///< ẑ = B w after the floor policy (max 1)
  Eigen::VectorXd v;  ///< −log ẑ
  std::int64_t nonpositive = 0, floored = 0, completed = 0;
  double form_seconds = 0, solve_seconds = 0;
};

/// Forms B = [Φ_l, Ψ_LP] (Ψ_LP = dictionary columns `selected`, distinct, in range), M = Bᵀ Q P B
/// by sparse products, and solves λ̂ w = M w (dense when dim ≤ dense_max_size, else power
/// iteration warm-started from [w_l; 0]). w_l: size |X_l| (PlanResult::at(l).w). With every
/// wavelet selected, B spans V_0 and ẑ is the full-resolution Perron vector (up to the solver
/// tolerance and the tree's orthonormality, ~1e-10).
AugmentedSolution solve_augmented(const DiffusionWaveletTree& tree, const TransitionMatrix& P,
                                  const Task& task, const WaveletDictionary& dictionary,
                                  const std::vector<std::int64_t>& selected,
                                  const Eigen::VectorXd& w_l, const LocalPlanOptions& options);

}  // namespace dwplan
