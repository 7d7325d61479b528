#pragma once
// Internal helpers shared by the planners (plan_multiscale, plan_kronecker, the local planner):
// the bookkeeping of a sweep that does not depend on how each level is represented. Included
// only by their sources and not installed (CMakeLists.txt excludes it).
#include <Eigen/Core>

#include <chrono>
#include <sstream>
#include <utility>

#include "dwplan/planning/desirability_policy.hpp"
#include "dwplan/planning/multiscale_planner.hpp"

namespace dwplan::detail {

inline double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

/// converged < not_converged < numerical_issue.
inline int severity(EigenStatus s) {
  switch (s) {
    case EigenStatus::converged:
      return 0;
    case EigenStatus::not_converged:
      return 1;
    case EigenStatus::numerical_issue:
      return 2;
  }
  return 2;
}

/// result.status = the worst status over result.levels, result.message = the message of the
/// coarsest non-converged level (levels are stored finest first).
inline void summarize_level_statuses(PlanResult& result) {
  result.status = EigenStatus::converged;
  for (auto it = result.levels.rbegin(); it != result.levels.rend(); ++it) {
    const PlannerLevel& lv = *it;
    if (severity(lv.status) > severity(result.status)) result.status = lv.status;
    if (lv.status != EigenStatus::converged && result.message.empty()) {
      std::ostringstream m;
      m << "level " << lv.level << " (" << lv.method << "): " << to_string(lv.status) << ": "
        << lv.message;
      result.message = m.str();
    }
  }
}

/// Whether a level of `dim` coordinates is solved by dense_eigen: at most dense_max_size, or below
/// Arnoldi's minimum of 3 when Arnoldi is the level solver.
inline bool solves_densely(LevelSolver solver, int dense_max_size, Eigen::Index dim) {
  return dim <= dense_max_size || (solver == LevelSolver::arnoldi && dim < 3);
}

/// The eigensolver options of a level (Alg. 2 line 7) from the planner's options (PlannerOptions
/// or KroneckerPlannerOptions: tolerance, max_iterations, krylov_dimension), without the Perron
/// post-processing: compressed eigenvectors need not be positive. No start; the Krylov dimension
/// as given (the caller drops it to the default where it exceeds the level's size).
template <class Options>
EigenOptions level_eigen_options(const Options& options) {
  EigenOptions eo;
  eo.tolerance = options.tolerance;
  eo.max_iterations = options.max_iterations;
  eo.krylov_dimension = options.krylov_dimension;
  eo.perron = false;
  return eo;
}

/// The warm start w_j⁰ = B_j w_{j+1} unless it cannot start an iteration (zero, or not finite);
/// then all ones, as at the coarsest level.
inline Eigen::VectorXd usable_start(Eigen::VectorXd start) {
  if (!(start.norm() > 0) || !start.allFinite()) start = Eigen::VectorXd::Ones(start.size());
  return start;
}

/// One iterative level solve by the planner's level solver.
inline EigenResult solve_level(LevelSolver solver, const LinearOperator& op,
                               const EigenOptions& eo) {
  return solver == LevelSolver::power ? power_iteration(op, eo) : arnoldi_spectra(op, eo);
}

/// Stores the solve's status, message, λ, residual, counts and time in the level's record and
/// adds its mat-vecs to result.total_matvecs.
inline void record_level_solve(const EigenResult& solved, PlannerLevel& out, PlanResult& result) {
  out.status = solved.status;
  out.message = solved.message;
  out.lambda = solved.lambda;
  out.residual = solved.residual;
  out.iterations = solved.iterations;
  out.matvecs = solved.matvecs;
  out.seconds = solved.seconds;
  result.total_matvecs += solved.matvecs;
}

/// w_j (Alg. 2 line 8): the solver's vector, or the start when it returned none, with the sign of
/// the warm start (w·start ≥ 0). At the coarsest level, whose start is all ones, the sign makes
/// Σ Φ_J w ≥ 0 instead, with coarsest_sum(w) = Σ Φ_J w (each planner sums in its own
/// representation).
template <class CoarsestSum>
Eigen::VectorXd oriented_level_vector(const EigenResult& solved, const Eigen::VectorXd& start,
                                      bool coarsest, const CoarsestSum& coarsest_sum) {
  Eigen::VectorXd w = solved.z.size() == start.size() ? solved.z : start;
  if (coarsest) {
    if (coarsest_sum(w) < 0) w = -w;
  } else if (w.dot(start) < 0) {
    w = -w;
  }
  return w;
}

/// z_raw when it can be made a desirability (finite, some entry positive after the sign fix);
/// otherwise the uniform desirability 1, with result flagged numerical_issue (a failed solve).
inline Eigen::VectorXd usable_desirability(Eigen::VectorXd z_raw, PlanResult& result) {
  if (!z_raw.allFinite() || !(z_raw.cwiseAbs().maxCoeff() > 0) ||
      !((z_raw.sum() < 0 ? -z_raw : z_raw).maxCoeff() > 0)) {
    z_raw = Eigen::VectorXd::Ones(z_raw.size());
    result.status = EigenStatus::numerical_issue;
    result.message += result.message.empty() ? "" : "; ";
    result.message += "unpacked desirability unusable, replaced by 1";
  }
  return z_raw;
}

/// Applies the non-positive policy to z_raw (λ ≤ 0 is replaced by 1, as for a failed solve) and
/// stores ẑ, v̂ and the counts in `out`, a PlanResult or an AugmentedSolution (same field names).
/// log_r: P's detailed-balance measure for the completion (desirability_policy.hpp), or empty.
template <class Out>
void store_desirability(Out& out, NonpositivePolicy policy, const TransitionMatrix& P,
                        const Eigen::VectorXd& q_weights, double lambda,
                        const Eigen::VectorXd& z_raw, double z_floor,
                        const Eigen::VectorXd& log_r = Eigen::VectorXd()) {
  FlooredDesirability fd = apply_nonpositive_policy(policy, P, q_weights, lambda > 0 ? lambda : 1.0,
                                                    z_raw, z_floor, log_r);
  out.z = std::move(fd.z);
  out.v = std::move(fd.v);
  out.nonpositive = fd.nonpositive;
  out.floored = fd.floored;
  out.completed = fd.completed;
}

}  // namespace dwplan::detail
