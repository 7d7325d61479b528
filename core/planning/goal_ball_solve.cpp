// The desirability from the goal's Dirichlet ball (dwplan/planning/goal_ball_solve.hpp).
#include "dwplan/planning/goal_ball_solve.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>

#include "dwplan/error.hpp"
#include "dwplan/planning/balanced_solve.hpp"
#include "dwplan/planning/perron_solvers.hpp"

namespace dwplan {
namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

void GoalBallOptions::validate() const {
  eigenvalue.validate();
  DWPLAN_REQUIRE(core_level > 0 && core_level <= 1,
                 "GoalBallOptions.core_level = " << core_level << " must be in (0, 1]");
  DWPLAN_REQUIRE(max_rounds >= 1, "GoalBallOptions.max_rounds = " << max_rounds << " must be >= 1");
  DWPLAN_REQUIRE(std::isfinite(max_step) && max_step > 0,
                 "GoalBallOptions.max_step = " << max_step << " must be > 0");
  DWPLAN_REQUIRE(threads >= 0, "GoalBallOptions.threads = " << threads << " must be >= 0");
}

std::vector<Eigen::Index> least_cost_states(const Eigen::VectorXd& q_weights) {
  std::vector<Eigen::Index> out;
  if (q_weights.size() == 0) return out;
  const double top = q_weights.maxCoeff();
  for (Eigen::Index n = 0; n < q_weights.size(); ++n)
    if (q_weights[n] >= top * (1 - 1e-12)) out.push_back(n);
  if (static_cast<Eigen::Index>(out.size()) == q_weights.size()) out.clear();
  return out;
}

GoalBallCompletion complete_from_goal_ball(const TransitionMatrix& P, const Task& task,
                                           double lambda, const GoalEigenvalue& goal,
                                           const std::vector<Eigen::Index>& goal_states,
                                           const Eigen::VectorXd& log_r,
                                           const GoalBallOptions& options) {
  options.validate();
  const Eigen::Index N = P.rows();
  task.validate(N);
  DWPLAN_REQUIRE(log_r.size() == 0 || log_r.size() == N, "complete_from_goal_ball: log_r has "
                                                             << log_r.size() << " entries for " << N
                                                             << " states (or is empty)");
  DWPLAN_REQUIRE(std::isfinite(lambda) && lambda > 0,
                 "complete_from_goal_ball: lambda = " << lambda << " must be > 0");
  DWPLAN_REQUIRE(
      static_cast<Eigen::Index>(goal.perron.size()) == static_cast<Eigen::Index>(goal.ball.size()),
      "complete_from_goal_ball: the ball has " << goal.ball.size() << " states and "
                                               << goal.perron.size() << " values");
  GoalBallCompletion out;
  if (!goal.converged || goal.ball.empty() || goal_states.empty()) return out;
  std::vector<char> core(static_cast<std::size_t>(N), 0);
  for (Eigen::Index n : goal_states) {
    DWPLAN_REQUIRE(n >= 0 && n < N, "complete_from_goal_ball: goal state " << n << " out of range");
    core[static_cast<std::size_t>(n)] = 1;
  }
  for (std::size_t i = 0; i < goal.ball.size(); ++i)
    if (goal.perron[static_cast<Eigen::Index>(i)] >= options.core_level)
      core[static_cast<std::size_t>(goal.ball[i])] = 1;
  // The guess: v = −log of the Perron vector on the core (the known rows, s = 1 there) and flat
  // off it, not a plan's v̂: the completed s is then z itself (up to scale), which double holds to
  // v ≈ 708 (depth 5: 301), where a room-level v̂ far off (depth 5: 146,903 rows unpack
  // nonpositive) made s span more than that (measured: 189,162 rows unresolved).
  Eigen::VectorXd v_core = Eigen::VectorXd::Zero(N), z_core = Eigen::VectorXd::Zero(N);
  double core_top = 0;
  for (std::size_t i = 0; i < goal.ball.size(); ++i) {
    const Eigen::Index n = goal.ball[i];
    if (!core[static_cast<std::size_t>(n)]) continue;
    v_core[n] = -std::log(goal.perron[static_cast<Eigen::Index>(i)]);
    core_top = std::max(core_top, v_core[n]);
    z_core[n] = 1;
    ++out.core_rows;
  }
  for (Eigen::Index n = 0; n < N; ++n)
    if (z_core[n] == 0) v_core[n] = core_top;
  // A goal state outside the last ball has no value here: the core is then incomplete.
  for (Eigen::Index n : goal_states)
    if (z_core[n] == 0) return out;
  out.tried = true;
  // The answer does not depend on the guess off the core, only its range and B's scaling do:
  // rows left unresolved are re-solved in further rounds balanced by the rows already resolved.
  // With a Cholesky (P reversible) every resolved row is accurate to round-off whatever its
  // scale (mmatrix_solver.hpp), so the rounds stop once nothing is unresolved; with the LU they
  // go on until s is within e of constant (the guess then within 1 of the answer everywhere).
  const bool has_measure = log_r.size() == N;
  const double floor = std::numeric_limits<double>::min();
  const Eigen::VectorXd ones = Eigen::VectorXd::Ones(N);
  const Eigen::ArrayXd log_q = task.weights().array().log();
  for (int round = 0; round < options.max_rounds; ++round) {
    Eigen::VectorXd v_next = v_core;
    if (round > 0)
      for (Eigen::Index n = 0; n < N; ++n)
        if (out.ratio.z[n] > floor)
          v_next[n] -= std::clamp(std::log(out.ratio.z[n]), -options.max_step, options.max_step);
    TransitionMatrix B;
    try {
      B = balanced_matrix(P, task, v_next, options.threads);
    } catch (const InputError&) {  // too steep a guess: keep the previous round, if any
      if (round == 0) {
        out.tried = false;
        return out;
      }
      break;
    }
    v_core = std::move(v_next);
    // B = D⁻¹ Q P D is in detailed balance with r e^{−2 v₀} / Q when P is with r.
    const Eigen::VectorXd log_r_b =
        has_measure ? Eigen::VectorXd(log_r.array() - 2 * v_core.array() - log_q)
                    : Eigen::VectorXd();
    out.ratio = complete_desirability(B, ones, lambda, z_core, floor, log_r_b);
    out.method = out.ratio.method;
    ++out.rounds;
    if (out.ratio.floored == 0) {
      if (std::strcmp(out.method, "cholmod_cholesky") == 0) break;
      const Eigen::ArrayXd log_s = out.ratio.z.array().log();
      if (log_s.maxCoeff() - log_s.minCoeff() <= 1.0) break;
    }
  }
  out.guess = std::move(v_core);
  return out;
}

GoalBallResult goal_ball_solve(const TransitionMatrix& P, const Task& task,
                               const GoalBallOptions& options, const Eigen::VectorXd& log_r_in) {
  const auto t0 = std::chrono::steady_clock::now();
  options.validate();
  const Eigen::Index N = P.rows();
  DWPLAN_REQUIRE(P.cols() == N && N > 0, "goal_ball_solve: P is " << P.rows() << "x" << P.cols());
  task.validate(N);
  DWPLAN_REQUIRE(log_r_in.size() == 0 || log_r_in.size() == N,
                 "goal_ball_solve: log_r has " << log_r_in.size() << " entries for " << N
                                               << " states (or is empty)");
  GoalBallResult result;
  result.v = Eigen::VectorXd::Zero(N);
  const Eigen::VectorXd weights = task.weights();
  const std::vector<Eigen::Index> goal_states = least_cost_states(weights);
  result.goal_states = static_cast<std::int64_t>(goal_states.size());
  if (goal_states.empty()) {
    result.message = "the task's cost is constant: no goal to start from";
    result.seconds = seconds_since(t0);
    return result;
  }
  Eigen::VectorXd log_r = log_r_in;
  if (log_r.size() == 0) {
    const ReversibilityCheck check = detect_reversibility(P);
    if (check.reversible) log_r = check.r.array().log().matrix();
  }
  const GoalEigenvalue goal =
      goal_region_eigenvalue(P, weights, goal_states, options.eigenvalue, Eigen::VectorXd(), log_r);
  result.eigenvalue_seconds = goal.seconds;
  result.lambda = goal.lambda;
  result.balls = goal.balls;
  result.ball_states = goal.states;
  if (!goal.converged) {
    result.message = "the goal's Dirichlet balls did not converge: " + goal.message;
    result.seconds = seconds_since(t0);
    return result;
  }
  const auto tc = std::chrono::steady_clock::now();
  const GoalBallCompletion c =
      complete_from_goal_ball(P, task, goal.lambda, goal, goal_states, log_r, options);
  result.completion_seconds = seconds_since(tc);
  if (!c.tried) {
    result.message = "the goal's ball does not hold every goal state: not completed";
    result.seconds = seconds_since(t0);
    return result;
  }
  result.core_rows = c.core_rows;
  result.rounds = c.rounds;
  result.method = c.method;
  result.unresolved = c.ratio.floored;
  Eigen::VectorXd s = c.ratio.z;
  const double z_floor = 1e-12;  // unresolved rows: v₀ + 27.6, finite (counted in `unresolved`)
  for (Eigen::Index n = 0; n < N; ++n)
    if (!(s[n] > std::numeric_limits<double>::min())) s[n] = z_floor;
  result.v = c.guess - s.array().log().matrix();
  result.v.array() -= result.v.minCoeff();
  result.converged = result.unresolved == 0;
  result.message = result.converged ? "converged"
                                    : std::to_string(result.unresolved) +
                                          " rows unresolved (v beyond the rounds' reach)";
  result.seconds = seconds_since(t0);
  return result;
}

}  // namespace dwplan
