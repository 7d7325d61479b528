#pragma once
// `dwplan plan --tree FILE` with a localized tree (`dwplan tree`'s default basis): the task solved
// on the compressed problem of one level by the Galerkin pencil planner (Algorithm 2 on a
// non-orthonormal basis, dwplan/planning/galerkin_planner.hpp). The tree is built once per world;
// each task then loads it, forms the task-independent products of its level
// (GalerkinOperators) and plans.
//
// The level: --level when given, else the room level (the first level with n_j ≤ 2 × rooms) when
// the chain has room labels (the fractal world), else the first level with n_j ≤ |X| / 50 (the
// same ratio on the fractal worlds: 100 states per room), else the coarsest.
//
// Balancing (--balanced): `on` balances the planner's pencils (the header's "Balancing"), `off`
// does not; `auto` balances exactly when the reference needed balancing, and always without a
// reference (nothing then says the plain plan resolves the range; the balanced plan is the same
// Galerkin solution where it does, and its completion re-solves the far rows, trusted_range).
//
// --reference exact (default) also solves the task at full resolution (the certified reference of
// `dwplan plan`, balanced_reference.hpp) and reports the plan's error against it; --reference
// none skips it — the per-task cost is then the plan alone, the point of a tree built once.
//
// Writes DIR/v_hat_<l>.csv (v̂ of the plan, finite everywhere), DIR/q.csv, with the reference
// also DIR/v.csv, DIR/log_z.csv and DIR/z.csv (value_output.hpp), and DIR/summary.json last:
// "plan" {level, level_rule, dim, status, message, lambda, balanced, nonpositive / floored /
// completed, seconds, times, certificate (log-form Bellman, bellman_certificate.hpp), and with the
// reference lambda_error, rms_v_error, max_v_error, rms_v_error_share (of the reference's v
// range), and for the fractal world's goal task route_rms_v_error(_share) over the rooms on the
// way from the start to the goal}, "levels" (per solved level: method, λ̂_j, pencil residual,
// iterations, seconds), "exact" (the reference, or null), "memory", "wall_seconds".
//
// --tasks FILE... plans several tasks on one loaded tree and one set of level products (the tree
// load and the products are paid once: 4.4 s and 0.2 s at depth 4, against 0.6–0.85 s per plan).
// Every task file is read and checked before the tree is loaded. Task k (1, 2, … in the order
// given) writes the files above into DIR/task_<k>/, with its own summary.json; DIR/summary.json,
// written last, lists them ("tasks": each task's "plan" entry and its "dir") with the shared
// "tree_load_seconds", "operators_seconds", and "plan_seconds_total" / "plan_seconds_mean".
#include <string>
#include <vector>

#include "balanced_reference.hpp"
#include "cli_common.hpp"
#include "dwplan/planning/desirability_policy.hpp"
#include "problem_options.hpp"

namespace dwplan::cli {

struct GalerkinPlanRequest {
  CommonOptions common;
  ProblemOptions problem;
  std::string tree_file;                ///< a saved localized tree of this chain
  std::vector<std::string> task_files;  ///< --tasks: several tasks on one tree (empty: one task)
  BalanceMode balance = BalanceMode::automatic;
  bool reference = true;  ///< --reference exact (true) or none
  int level = -1;         ///< −1 = the rule of the header
  int coarsest = -1;      ///< −1 = the tree's coarsest level
  double tolerance = 1e-8;
  std::int64_t dense_max_size = 400;
  NonpositivePolicy nonpositive_policy = NonpositivePolicy::bellman_completion;
  std::vector<int> write_levels;  ///< empty or {l}: only level l has a v̂ on this tree
  bool goal_ball = false;         ///< --goal-ball: GalerkinPlannerOptions::goal_ball_always
};

/// Runs the request (InputError for bad options or files; nothing is written before the plan).
void run_galerkin_plan(const GalerkinPlanRequest& request);

}  // namespace dwplan::cli
