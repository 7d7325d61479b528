#pragma once
// Phase (iii): multiscale global planning on compressed MDPs (paper Section IV-B, Algorithm 2).
//
// Given a diffusion wavelet tree of the chain (built once, reused across tasks) and a task, solve
//   λ̂_j w_j = M_j w_j,   M_j = Φ_jᵀ Q P Φ_j                               (eq. lin_Bellman3)
// coarse to fine:
//   M_l = Φ_lᵀ (Q P Φ_l)                              (Alg. 2 line 1; sparse products, never a
//                                                      dense |X| × |X|; M_0 = Q P itself)
//   M_{j+1} = [Φ_{j+1}]ᵀ M_j [Φ_{j+1}],  j = l … J−1   (Alg. 2 lines 2–4)
//   w_J = solve(M_J, 1)                                (Alg. 2 line 5)
//   w_j = solve(M_j, w̃_j),  w̃_j = [Φ_{j+1}] w_{j+1}  (Alg. 2 lines 6–9, warm starts)
//   ẑ_l = Φ_l w_l                                      (Alg. 2 line 10)
// Levels with |X_j| ≤ dense_max_size are solved with the dense Eigen::EigenSolver (coarse levels
// are small and their top eigenvalues cluster, so power iteration there can need tens of
// thousands of steps); larger ones by power iteration (the paper's choice) or Spectra Arnoldi,
// from the warm start.
//
// Nonpositive ẑ policy: ẑ_l is a projection and can have entries ≤ 0; see
// dwplan/planning/desirability_policy.hpp. The default (NonpositivePolicy::bellman_completion)
// re-solves the entries below z_floor from the linear Bellman equation with the others fixed; the
// alternative raises them to z_floor. Either way v̂ = −log ẑ is finite: never NaN or Inf.
#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <cstdint>
#include <string>
#include <vector>

#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/planning/desirability_policy.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "dwplan/planning/task.hpp"
#include "dwplan/tree/diffusion_wavelet_tree.hpp"

namespace dwplan {

/// The iterative solver used on levels above dense_max_size.
enum class LevelSolver { power, arnoldi };
const char* to_string(LevelSolver solver);  ///< "power" or "arnoldi"

struct PlannerOptions {
  int level = 0;      ///< l: the output level, 0 ≤ l ≤ coarsest
  int coarsest = -1;  ///< J: the coarsest level solved; −1 = tree.levels(); l ≤ J ≤ tree.levels()
  LevelSolver solver = LevelSolver::power;
  /// Levels with |X_j| ≤ this are solved densely (O(|X_j|³); ≥ 0, ≤ 3000). 0 = never dense.
  std::int64_t dense_max_size = 400;
  double tolerance = 1e-8;      ///< residual ‖M_j w − λ̂ w‖/‖w‖ at every level (> 0)
  int max_iterations = 100000;  ///< per level (power steps or Arnoldi restarts), ≥ 1
  int krylov_dimension = 0;     ///< Arnoldi ncv; 0 = min(|X_j|, 20)
  /// Also solve every iterative level from the cold start 1 (not used in the result), to report
  /// cold iteration counts and times beside the warm ones. Doubles the solve cost.
  bool cold_start_reference = false;
  double z_floor = 1e-12;  ///< floor of ẑ relative to max ẑ, in (0, 1)
  /// What happens to entries of ẑ_l below z_floor (dwplan/planning/desirability_policy.hpp).
  NonpositivePolicy nonpositive_policy = NonpositivePolicy::bellman_completion;
  int threads = 0;  ///< mat-vec threads; 0 = all cores
  /// Throws InputError naming the field, its value and the bound.
  void validate(const DiffusionWaveletTree& tree) const;
};

/// One level of the coarse-to-fine sweep.
struct PlannerLevel {
  int level = 0;
  std::int64_t dim = 0;  ///< |X_j|, the number of bases
  std::int64_t nnz = 0;  ///< nonzeros of M_j (dim² when M_j is stored densely, > 10% full)
  std::string method;    ///< "dense", "power" or "arnoldi"
  EigenStatus status = EigenStatus::not_converged;
  std::string message;
  double lambda = 0;                         ///< λ̂_j
  double residual = 0;                       ///< ‖M_j w_j − λ̂_j w_j‖/‖w_j‖
  std::int64_t iterations = 0, matvecs = 0;  ///< warm start (the coarsest: from 1)
  double seconds = 0;                        ///< solve time at this level (warm)
  /// Cold-start reference (cold_start_reference; −1 when not run or the level is dense).
  std::int64_t cold_iterations = -1, cold_matvecs = -1;
  double cold_seconds = -1;
  EigenStatus cold_status = EigenStatus::not_converged;
  double compress_seconds = 0;  ///< forming M_j
  Eigen::VectorXd w;  ///< w_j (coordinates in Φ_j), oriented like the warm start (Σ Φ_J w_J > 0)
};

struct PlanResult {
  int level = 0;                                    ///< l
  int coarsest = 0;                                 ///< J
  EigenStatus status = EigenStatus::not_converged;  ///< worst status over the solved levels
  std::string message;                              ///< the first non-converged level's message
  double lambda = 0;                                ///< λ̂_l
  Eigen::VectorXd z;  ///< ẑ_l = Φ_l w_l after the floor policy (max 1)
  Eigen::VectorXd v;  ///< v̂_l = −log ẑ_l
  std::int64_t nonpositive = 0, floored = 0, completed = 0;
  std::vector<PlannerLevel> levels;  ///< levels l … J in ascending order (levels[j − l])
  double compress_seconds = 0, solve_seconds = 0, unpack_seconds = 0, seconds = 0;
  /// Sums over levels of the warm (and cold, when run) iterative solves.
  std::int64_t total_matvecs = 0, total_cold_matvecs = 0;
  const PlannerLevel& at(int j) const;  ///< level j (l ≤ j ≤ J), InputError otherwise
};

/// Algorithm 2. `tree` must be built from this P (same |X|). Throws InputError for bad options,
/// a task of the wrong size, or a tree of another size; numerical failures are reported in the
/// statuses (the result still holds the best available ẑ, floored).
PlanResult plan_multiscale(const DiffusionWaveletTree& tree, const TransitionMatrix& P,
                           const Task& task, const PlannerOptions& options);

/// ẑ_j = Φ_j w_j (Φ_0 = I), the raw unpacked vector (no floor).
Eigen::VectorXd unpack_to_states(const DiffusionWaveletTree& tree, int j, const Eigen::VectorXd& w);

/// Accuracy of every solved level of a plan against a full-resolution reference (λ, z > 0):
/// per level j, ẑ_j = Φ_j w_j with the nonpositive policy of `options` (its λ̂_j and the task's
/// weights for the Bellman completion), then the figures of planning_metrics.hpp over all
/// states. The fractal table of issue 4.
struct LevelAccuracy {
  int level = 0;
  std::int64_t dim = 0;
  double rms_v = 0, max_v = 0, lambda_error = 0, mean_kl = 0;
  std::int64_t nonpositive = 0, floored = 0, completed = 0;
  std::int64_t iterations = 0, cold_iterations = -1;
  double seconds = 0, cold_seconds = -1;
  std::string method;
};
std::vector<LevelAccuracy> plan_accuracy(const DiffusionWaveletTree& tree,
                                         const TransitionMatrix& P, const Task& task,
                                         const PlanResult& plan, double lambda,
                                         const Eigen::VectorXd& z, const PlannerOptions& options);
/// The same with the constant floor policy (no task needed).
std::vector<LevelAccuracy> plan_accuracy(const DiffusionWaveletTree& tree,
                                         const TransitionMatrix& P, const PlanResult& plan,
                                         double lambda, const Eigen::VectorXd& z, double z_floor,
                                         int threads = 0);

}  // namespace dwplan
