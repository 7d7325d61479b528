// `dwplan fractal`, phase (iii) baseline: the full-resolution reference, certified (issue 14).
// The plain solve (solve_exact_reference: shift-invert at residual 1e-12) resolves z = e^{−v}
// only to ≈ 1e-13 of its largest entry, so beyond v ≈ 28 its v is noise (depth 4: v at the start
// 34 where the certified value is 93). When config.balanced asks for it, balanced_solve
// (on B = D⁻¹ Q P D, D = diag(e^{−v₀}), by the plain solve's solver) starts from the plain v —
// through complete_solution (balanced_reference.hpp), the path `plan` and `solve` take — until
// the log-form Bellman certificate max |r| ≤ 1e-10; the certified v is then the reference of
// every later stage, and the plain v is kept beside it (its own closed loop shows what its noise
// costs). Declared in fractal_run.hpp.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <iostream>
#include <limits>
#include <sstream>
#include <string>
#include <utility>

#include "balanced_reference.hpp"
#include "dwplan/error.hpp"
#include "fractal_run.hpp"

namespace dwplan::cli::fractal {
namespace {

// −log z where z > 0; the plain solver's z is positive (max 1), but a noise entry at or below 0
// would make v infinite: such entries get the largest finite v (they are "far", nothing more is
// known) and are counted in the message of the balanced decision.
Eigen::VectorXd plain_value(const Eigen::VectorXd& z, std::int64_t& nonpositive) {
  Eigen::VectorXd v(z.size());
  double largest = 0;
  nonpositive = 0;
  for (Eigen::Index n = 0; n < z.size(); ++n) {
    if (z[n] > 0 && std::isfinite(z[n])) {
      v[n] = -std::log(z[n]);
      largest = std::max(largest, v[n]);
    } else {
      v[n] = std::numeric_limits<double>::quiet_NaN();
      ++nonpositive;
    }
  }
  for (Eigen::Index n = 0; n < v.size(); ++n)
    if (std::isnan(v[n])) v[n] = largest;
  return v;
}

Eigen::Index nearest_state(const StateSet& states, const Eigen::Vector2d& x) {
  Eigen::Index best = 0;
  double best_d = std::numeric_limits<double>::infinity();
  for (Eigen::Index n = 0; n < states.rows(); ++n) {
    const double d = (Eigen::Vector2d(states(n, 0), states(n, 1)) - x).squaredNorm();
    if (d < best_d) {
      best_d = d;
      best = n;
    }
  }
  return best;
}

}  // namespace

void solve_reference(FractalRun& run) {
  run.task.h = run.config.h;
  run.task.q = run.world().cost(run.chain.states);
  run.task.validate(run.chain.states.rows());
  run.start_state = nearest_state(run.chain.states, run.world().start);
  ExactReference reference =
      solve_exact_reference(run.chain.P, run.task, run.common.threads, "fractal");
  run.exact_solver = reference.solver;
  std::int64_t nonpositive = 0;
  run.v_plain = plain_value(reference.result.z, nonpositive);

  // The plain-then-balanced path of `dwplan plan` and `solve` (balanced_reference.hpp), with its
  // auto threshold resolve_threshold(1e-12) = max(1e-9, 1e4 · 1e-12) = 1e-8 (the fractal had a
  // fixed 1e-9): one rule for every command. It changes no decision at the default depths — the
  // plain v spans 2.3 / 11.0 at depths 1 / 2 (min z ≥ 1.7e-5 max z) and ≥ 23.7 at depths 3 / 4
  // (below both thresholds). A plain z with entries <= 0 cannot seed it (its auto mode then does
  // not balance), so the fractal turns auto into on there: such entries are the plain solve's
  // noise, exactly what balancing is for.
  EigenOptions eigen;
  eigen.tolerance = 1e-12;  // solve_exact_reference's tolerance
  const BalanceMode requested = parse_balance_mode(run.config.balanced);
  const BalanceMode mode =
      requested == BalanceMode::automatic && nonpositive > 0 ? BalanceMode::on : requested;
  const double threshold = resolve_threshold(eigen.tolerance);
  FullSolution solution =
      complete_solution(mode, run.exact_solver, std::move(reference.result), run.chain.P, run.task,
                        eigen, BalancedOptions{}.certificate_tolerance, run.common.threads);
  run.exact = std::move(solution.plain);
  run.balanced_used = solution.balanced;
  std::ostringstream why;
  why << "balanced = " << run.config.balanced << "; the plain z "
      << (nonpositive > 0 || solution.needs_balancing ? "spans more than" : "is within")
      << " the resolved range (min z >= " << threshold << " max z";
  if (nonpositive > 0) why << ", " << nonpositive << " entries <= 0";
  why << ")";
  run.balanced_reason = why.str();
  if (!run.balanced_used) {
    // The plain solve is the reference: the same bits as before balancing existed.
    // complete_solution certified −log(plain z) when every entry was positive (then = v_plain).
    run.plain_certificate = nonpositive == 0 ? solution.certificate
                                             : bellman_certificate(run.chain.P, run.task,
                                                                   run.v_plain, run.common.threads);
    run.v = run.v_plain;
    run.lambda = run.exact.lambda;
    run.z_reference = run.exact.z;
    return;
  }
  run.plain_certificate =
      bellman_certificate(run.chain.P, run.task, run.v_plain, run.common.threads);
  run.balanced = std::move(solution.balancing);
  DWPLAN_DEMAND(run.balanced.v.size() == run.v_plain.size() && run.balanced.v.allFinite(),
                "balanced_solve returned " << run.balanced.v.size() << " values for "
                                           << run.v_plain.size() << " states");
  if (!run.balanced.converged)
    std::cerr << "dwplan fractal: warning: the balanced reference is not certified: "
              << run.balanced.message << " (max |r| " << run.balanced.certificate.max_abs << ")\n";
  run.v = run.balanced.v;
  run.lambda = run.balanced.lambda;
  run.z_reference = (-(run.v.array() - run.v.minCoeff())).exp().matrix();
}

}  // namespace dwplan::cli::fractal
