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
template <class Out>
void store_desirability(Out& out, NonpositivePolicy policy, const TransitionMatrix& P,
                        const Eigen::VectorXd& q_weights, double lambda,
                        const Eigen::VectorXd& z_raw, double z_floor) {
  FlooredDesirability fd =
      apply_nonpositive_policy(policy, P, q_weights, lambda > 0 ? lambda : 1.0, z_raw, z_floor);
  out.z = std::move(fd.z);
  out.v = std::move(fd.v);
  out.nonpositive = fd.nonpositive;
  out.floored = fd.floored;
  out.completed = fd.completed;
}

}  // namespace dwplan::detail
