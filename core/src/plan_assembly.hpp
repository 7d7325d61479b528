#pragma once
// Internal helpers shared by the multiscale planners (plan_multiscale, plan_kronecker): the
// bookkeeping of a coarse-to-fine sweep that does not depend on how each level is represented.
// Not installed.
#include <Eigen/Core>

#include <chrono>
#include <sstream>

#include "dwplan/multiscale_planner.hpp"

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

}  // namespace dwplan::detail
