// Algorithm 2 on the localized tree: the coarse-to-fine sweep over the Galerkin pencils
// (dwplan/planning/galerkin_planner.hpp).
#include "dwplan/planning/galerkin_planner.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <vector>

#include "dwplan/error.hpp"
#include "dwplan/kernels/parallel.hpp"
#include "dwplan/planning/balanced_solve.hpp"
#include "dwplan/planning/goal_ball_solve.hpp"
#include "dwplan/planning/plan_assembly.hpp"
#include "galerkin_balancing.hpp"
#include "galerkin_products.hpp"

namespace dwplan {
namespace {

/// Whether the step j → j+1 kept V_j (C_j = I, LocalizedTreeOptions::identity_ratio).
bool identity_step(const LocalizedTree& tree, int j) {
  return tree.summary().levels[static_cast<std::size_t>(j)].identity_basis &&
         tree.dim(j) == tree.dim(j + 1);
}

/// One pencil solve by the level's method (see the top of the header).
PencilSolution solve_level(const SparseMatrixD& M, const SparseMatrixD& G,
                           const Eigen::VectorXd& start, bool dense, bool full,
                           const GalerkinPlannerOptions& o) {
  if (dense) return solve_pencil_dense(Eigen::MatrixXd(M), Eigen::MatrixXd(G), o.tolerance);
  if (full)
    return solve_pencil_dense_shift_invert(Eigen::MatrixXd(M), Eigen::MatrixXd(G), start,
                                           o.tolerance, o.max_iterations, o.max_refactorizations);
  return solve_pencil_shift_invert(M, G, start, o.tolerance, o.max_iterations,
                                   o.max_refactorizations);
}

}  // namespace

void GalerkinPlannerOptions::validate(const LocalizedTree& tree, int level) const {
  const int J = tree.levels();
  DWPLAN_REQUIRE(level >= 0 && level <= J, "GalerkinPlannerOptions: the output level "
                                               << level << " must be in [0, " << J
                                               << "] (the tree's levels)");
  DWPLAN_REQUIRE(coarsest == -1 || (coarsest >= level && coarsest <= J),
                 "GalerkinPlannerOptions.coarsest = " << coarsest << " must be -1 or in [" << level
                                                      << ", " << J << "]");
  DWPLAN_REQUIRE(
      dense_max_size >= 0 && dense_max_size <= 3000,
      "GalerkinPlannerOptions.dense_max_size = " << dense_max_size << " must be in [0, 3000]");
  DWPLAN_REQUIRE(dense_fill > 0 && dense_fill <= 1,
                 "GalerkinPlannerOptions.dense_fill = " << dense_fill << " must be in (0, 1]");
  DWPLAN_REQUIRE(std::isfinite(tolerance) && tolerance > 0,
                 "GalerkinPlannerOptions.tolerance = " << tolerance << " must be > 0");
  DWPLAN_REQUIRE(max_iterations >= 1,
                 "GalerkinPlannerOptions.max_iterations = " << max_iterations << " must be >= 1");
  DWPLAN_REQUIRE(max_refactorizations >= 0, "GalerkinPlannerOptions.max_refactorizations = "
                                                << max_refactorizations << " must be >= 0");
  DWPLAN_REQUIRE(z_floor > 0 && z_floor < 1,
                 "GalerkinPlannerOptions.z_floor = " << z_floor << " must be in (0, 1)");
  DWPLAN_REQUIRE(trusted_range >= 0,
                 "GalerkinPlannerOptions.trusted_range = " << trusted_range << " must be >= 0");
  DWPLAN_REQUIRE(threads >= 0, "GalerkinPlannerOptions.threads = " << threads << " must be >= 0");
  DWPLAN_REQUIRE(initial_value.size() == 0 ||
                     (initial_value.size() == tree.states() && initial_value.allFinite()),
                 "GalerkinPlannerOptions.initial_value has "
                     << initial_value.size() << " entries (finite) , the tree has " << tree.states()
                     << " states (or leave it empty)");
  goal_eigenvalue_options.validate();
  DWPLAN_REQUIRE(balance_rounds >= 1,
                 "GalerkinPlannerOptions.balance_rounds = " << balance_rounds << " must be >= 1");
  DWPLAN_REQUIRE(std::isfinite(balance_range) && balance_range > 0,
                 "GalerkinPlannerOptions.balance_range = " << balance_range << " must be > 0");
  DWPLAN_REQUIRE(
      resolve_threshold > 0 && resolve_threshold < 1,
      "GalerkinPlannerOptions.resolve_threshold = " << resolve_threshold << " must be in (0, 1)");
}

PlanResult plan_galerkin(const LocalizedTree& tree, const GalerkinOperators& ops,
                         const TransitionMatrix& P, const Task& task,
                         const GalerkinPlannerOptions& options, GalerkinPlanTimes* times) {
  const auto t0 = std::chrono::steady_clock::now();
  DWPLAN_REQUIRE(ops.level() >= 0, "plan_galerkin: the GalerkinOperators are not built");
  options.validate(tree, ops.level());
  DWPLAN_REQUIRE(P.rows() == tree.states() && P.cols() == tree.states(),
                 "plan_galerkin: P is " << P.rows() << "x" << P.cols() << ", the tree has "
                                        << tree.states() << " states");
  DWPLAN_REQUIRE(ops.states() == tree.states() && ops.dim() == tree.dim(ops.level()) &&
                     ops.chain_fingerprint() == tree.chain_fingerprint(),
                 "plan_galerkin: the GalerkinOperators ("
                     << ops.states() << " states, " << ops.dim() << " bases at level "
                     << ops.level() << ") were built for another tree");
  task.validate(tree.states());
  const int l = ops.level();
  const int J = options.coarsest < 0 ? tree.levels() : options.coarsest;
  GalerkinPlanTimes local_times;
  GalerkinPlanTimes& tm = times ? *times : local_times;
  tm = GalerkinPlanTimes{};
  const Eigen::VectorXd weights = task.weights();

  PlanResult result;
  result.level = l;
  result.coarsest = J;
  result.levels.resize(static_cast<std::size_t>(J - l + 1));

  // Alg. 2 lines 1–4: M_l from the operators, then M_{j+1} = C_jᵀ M_j C_j.
  std::vector<SparseMatrixD> M(static_cast<std::size_t>(J - l + 1));
  auto tc = std::chrono::steady_clock::now();
  M[0] = ops.galerkin_matrix(weights, options.threads, &tm.region_rows);
  tm.form_seconds = detail::seconds_since(tc);
  result.levels[0].compress_seconds = tm.form_seconds;
  for (int j = l; j < J; ++j) {
    tc = std::chrono::steady_clock::now();
    if (identity_step(tree, j)) {
      M[j + 1 - l] = M[j - l];  // C_j = I: the same pencil
    } else {
      const SparseMatrixD& C = tree.basis_change(j);
      const SparseMatrixD Ct = C.transpose();
      const SparseMatrixD MC = detail::blocked_product(M[j - l], C, options.threads);
      M[j + 1 - l] = detail::blocked_product(Ct, MC, options.threads);
    }
    result.levels[j + 1 - l].compress_seconds = detail::seconds_since(tc);
    tm.recursion_seconds += result.levels[j + 1 - l].compress_seconds;
  }

  // Alg. 2 lines 5–9: coarse to fine, warm starts w̃_j = C_j w_{j+1}; balanced: d per level.
  const bool balanced = options.balanced || options.initial_value.size() > 0;
  Eigen::VectorXd w_next, d_next;  // level j+1's w (plain) or s and d (balanced)
  Eigen::VectorXd plain_next;      // balanced: level j+1's unbalanced w (its eigenvalue guide)
  for (int j = J; j >= l; --j) {
    PlannerLevel& out = result.levels[j - l];
    const SparseMatrixD& Mj = M[j - l];
    const SparseMatrixD& Gj = tree.gram(j);
    const Eigen::Index n = Mj.rows();
    out.level = j;
    out.dim = n;
    if (j < J && identity_step(tree, j)) {
      // V_j = V_{j+1} (C_j = I): the pencil and its solution are level j+1's.
      const PlannerLevel& coarser = result.levels[j + 1 - l];
      out.nnz = coarser.nnz;
      out.method = "identity";
      out.status = coarser.status;
      out.message = coarser.message;
      out.lambda = coarser.lambda;
      out.residual = coarser.residual;
      out.w = coarser.w;
      continue;
    }
    const bool dense = n <= options.dense_max_size;
    // A sparse LU does not pay on a pencil this full (coarse functions overlap widely).
    const bool full = static_cast<double>(Mj.nonZeros()) >
                      options.dense_fill * static_cast<double>(n) * static_cast<double>(n);
    out.nnz = dense || full ? out.dim * out.dim : Mj.nonZeros();
    out.method = dense ? "dense" : full ? "dense_shift_invert" : "shift_invert";
    Eigen::VectorXd start, d;
    if (!balanced) {
      start =
          j == J ? Eigen::VectorXd::Ones(n) : detail::usable_start(tree.basis_change(j) * w_next);
    } else if (j == J) {
      d = Eigen::VectorXd::Zero(n);
      if (options.initial_value.size() > 0)
        for (Eigen::Index k = 0; k < n; ++k)
          d[k] = options.initial_value[tree.anchors(j)[static_cast<std::size_t>(k)]];
      start = Eigen::VectorXd::Ones(n);
    } else {
      // d = level j+1's v̂ at level j's anchors, −log Σ_m Φ_{j+1}[a_k, m] s_m e^{−d_m} (the rows
      // of the unpacked Φ_{j+1} at the anchors, gathered in one pass over its entries); anchors
      // where that sum is ≤ 0 take the largest d of level j+1.
      const SparseMatrixD& phi_next = tree.scaling_functions(j + 1);
      const std::vector<std::int64_t>& anchors = tree.anchors(j);
      std::vector<Eigen::Index> position(static_cast<std::size_t>(tree.states()), -1);
      for (std::size_t k = 0; k < anchors.size(); ++k)
        position[static_cast<std::size_t>(anchors[k])] = static_cast<Eigen::Index>(k);
      std::vector<Eigen::Triplet<double>> at_anchors;
      for (Eigen::Index c = 0; c < phi_next.outerSize(); ++c)
        for (SparseMatrixD::InnerIterator it(phi_next, c); it; ++it)
          if (position[static_cast<std::size_t>(it.row())] >= 0)
            at_anchors.emplace_back(position[static_cast<std::size_t>(it.row())], c, it.value());
      Eigen::SparseMatrix<double, Eigen::RowMajor> rows(n, phi_next.cols());
      rows.setFromTriplets(at_anchors.begin(), at_anchors.end());
      std::vector<detail::SignedLog> v_at(static_cast<std::size_t>(n));
      detail::signed_log_product(rows, w_next, d_next, options.threads, v_at.data());
      // Level j+1's orientation is arbitrary in sign: make most anchors' sums positive.
      std::int64_t positive = 0, negative = 0;
      for (const detail::SignedLog& e : v_at) (e.sign > 0 ? positive : negative) += e.sign != 0;
      if (negative > positive) {
        for (detail::SignedLog& e : v_at) e.sign = -e.sign;
        w_next = -w_next;
      }
      const double fallback = d_next.maxCoeff();
      d.resize(n);
      for (Eigen::Index k = 0; k < n; ++k) {
        const detail::SignedLog& e = v_at[static_cast<std::size_t>(k)];
        d[k] = e.sign > 0 ? e.neg_log : fallback;
      }
      // Warm start D⁻¹ C_j w_{j+1}: s̃_k = e^{d_k} Σ_m C_km s_m e^{−d_m}, in the log domain.
      const Eigen::SparseMatrix<double, Eigen::RowMajor> C = tree.basis_change(j);
      std::vector<detail::SignedLog> u(static_cast<std::size_t>(n));
      detail::signed_log_product(C, w_next, d_next, options.threads, u.data());
      start.resize(n);
      for (Eigen::Index k = 0; k < n; ++k) {
        const detail::SignedLog& e = u[static_cast<std::size_t>(k)];
        start[k] = e.sign * std::exp(std::clamp(d[k] - e.neg_log, -700.0, 700.0));
      }
      start = detail::usable_start(start);
    }
    PencilSolution s, plain;
    double seconds = 0, sigma = 0;
    std::int64_t iterations = 0;
    if (balanced) {
      // The eigenvalue from the unbalanced pencil (its symmetric G keeps the dense reduction and
      // the warm shift reliable; a shift from a balanced start can miss the top), then every
      // round's balanced vector by inverse iteration at σ just above it.
      const Eigen::VectorXd plain_start =
          j == J ? Eigen::VectorXd::Ones(n)
                 : detail::usable_start(tree.basis_change(j) * plain_next);
      plain = solve_level(Mj, Gj, plain_start, dense, full, options);
      if (plain.w.size() != n) plain.w = plain_start;
      if (j < J && plain.w.dot(plain_start) < 0) plain.w = -plain.w;
      plain_next = plain.w;
      sigma = plain.lambda + 1e-10 * std::max(std::abs(plain.lambda), 1e-300);
      seconds += plain.seconds;
      iterations += plain.iterations;
    }
    for (int round = 0; round < (balanced ? options.balance_rounds : 1); ++round) {
      const SparseMatrixD Mb = balanced ? detail::balance_pencil_matrix(Mj, d) : SparseMatrixD();
      const SparseMatrixD Gb = balanced ? detail::balance_pencil_matrix(Gj, d) : SparseMatrixD();
      if (balanced) {
        s = dense || full ? solve_pencil_dense_shift_invert(
                                Eigen::MatrixXd(Mb), Eigen::MatrixXd(Gb), start, options.tolerance,
                                options.max_iterations, options.max_refactorizations, sigma)
                          : solve_pencil_shift_invert(Mb, Gb, start, options.tolerance,
                                                      options.max_iterations,
                                                      options.max_refactorizations, sigma);
        if (plain.status != EigenStatus::converged && s.status == EigenStatus::converged) {
          s.status = plain.status;
          s.message = plain.message;
        }
      } else {
        s = solve_level(Mj, Gj, start, dense, full, options);
      }
      seconds += s.seconds;
      iterations += s.iterations;
      if (s.w.size() != start.size()) s.w = start;
      if (j == J || dense || balanced) {
        // Orientation: Σ Φ_J w ≥ 0 at the coarsest level (the column sums of the unpacked Φ_J;
        // balanced: of s, whose entries should all be positive), else along the warm start.
        double dot = 0;
        if (j < J && balanced) {
          dot = s.w.dot(start.cwiseSign());  // start's magnitudes span many orders
        } else if (j < J) {
          dot = s.w.dot(start);
        } else if (balanced) {
          dot = s.w.sum();
        } else {
          dot = (Eigen::RowVectorXd::Ones(tree.states()) * tree.scaling_functions(J)).dot(s.w);
        }
        if (dot < 0) s.w = -s.w;
      }
      if (!balanced) break;
      // Coefficients may be negative in a non-orthogonal basis: balance their magnitudes.
      const double top = s.w.cwiseAbs().maxCoeff();
      if (!(top > 0)) break;
      double low = 0;
      for (Eigen::Index k = 0; k < n; ++k)
        if (std::abs(s.w[k]) >= options.resolve_threshold * top)
          low = std::min(low, std::log(std::abs(s.w[k]) / top));
      std::int64_t unresolved = 0;
      for (Eigen::Index k = 0; k < n; ++k)
        unresolved += std::abs(s.w[k]) < options.resolve_threshold * top ? 1 : 0;
      if ((unresolved == 0 && -low <= options.balance_range) || round + 1 == options.balance_rounds)
        break;
      start = s.w / top;
      for (Eigen::Index k = 0; k < n; ++k) {
        if (std::abs(s.w[k]) < options.resolve_threshold * top) {
          // Unresolved: v there is at least −log(resolve_threshold) above the guess's minimum.
          d[k] -= std::log(options.resolve_threshold);
          continue;
        }
        d[k] -= std::log(std::abs(s.w[k]) / top);
        start[k] = s.w[k] > 0 ? 1.0 : -1.0;  // the unresolved keep their (small) size
      }
    }
    out.status = s.status;
    out.message = s.message;
    out.lambda = s.lambda;
    out.residual = s.residual;
    out.iterations = iterations;
    out.matvecs = iterations;
    out.seconds = seconds;
    out.w = balanced ? Eigen::VectorXd(s.w.array() * (-(d.array() - d.minCoeff())).exp()) : s.w;
    result.total_matvecs += iterations;
    tm.solve_seconds += seconds;
    w_next = s.w;
    d_next = d;
  }
  detail::summarize_level_statuses(result);
  result.lambda = result.levels[0].lambda;
  for (const PlannerLevel& lv : result.levels) result.compress_seconds += lv.compress_seconds;
  result.solve_seconds = tm.solve_seconds;

  // Alg. 2 line 10: ẑ_l = Φ_l w_l, rows in parallel (each row's dot product by one task).
  auto tu = std::chrono::steady_clock::now();
  const Eigen::SparseMatrix<double, Eigen::RowMajor>& phi_rows = ops.scaling_rows();
  const Eigen::Index N = tree.states();
  // λ for the completion and the result (GalerkinPlannerOptions::goal_eigenvalue): the goal's
  // Dirichlet problems.
  // The seeds: the task's goal, the states of least cost (largest weight e^{−h q}); a task of
  // constant cost has no goal, and the states of least v̂ are taken instead. (v̂ alone is not
  // reliable: measured on the depth-4 task room86, every goal-disk row of the balanced room-level
  // plan unpacks to a nonpositive sum, and the rule "positive rows with v̂ ≤ min v̂ + 1" found no
  // seed, leaving λ̂ off by 5e-4: route error 162 % of the v range, 8.2 % with these seeds.)
  const std::vector<Eigen::Index> goal_states = least_cost_states(weights);
  GoalEigenvalue goal;  // the last Dirichlet ball, for the goal-ball completion below
  auto use_goal_eigenvalue = [&](std::vector<Eigen::Index> seeds, const Eigen::VectorXd& z_start) {
    if (!goal_states.empty()) seeds = goal_states;
    if (!options.goal_eigenvalue || seeds.empty()) return;
    goal = goal_region_eigenvalue(P, weights, seeds, options.goal_eigenvalue_options, z_start,
                                  ops.log_reversibility());
    const GoalEigenvalue& g = goal;
    tm.goal_eigenvalue_seconds = g.seconds;
    tm.goal_eigenvalue_states = g.states;
    if (g.converged && g.lambda > 0) {
      result.lambda = g.lambda;
    } else {
      result.message += (result.message.empty() ? "" : "; ") +
                        std::string("goal eigenvalue not used: ") + g.message;
    }
  };
  if (!balanced) {
    const Eigen::VectorXd& wl = w_next;
    Eigen::VectorXd z_raw(N);
    kernels::parallel_for_chunks(N, 4096, options.threads, [&](std::int64_t r0, std::int64_t r1) {
      for (std::int64_t r = r0; r < r1; ++r) {
        double acc = 0;
        for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(phi_rows, r); it; ++it)
          acc += it.value() * wl[it.col()];
        z_raw[r] = acc;
      }
    });
    z_raw = detail::usable_desirability(std::move(z_raw), result);
    tm.unpack_seconds = detail::seconds_since(tu);
    if (options.goal_eigenvalue) {
      // The seeds: ẑ within a factor e of its largest (after the completion's sign fix).
      const double sign = z_raw.sum() < 0 ? -1.0 : 1.0;
      const double top = (sign * z_raw).maxCoeff();
      std::vector<Eigen::Index> seeds;
      for (Eigen::Index n = 0; n < N; ++n)
        if (top > 0 && sign * z_raw[n] >= std::exp(-1.0) * top) seeds.push_back(n);
      use_goal_eigenvalue(seeds, (sign * z_raw).cwiseMax(0.0));
    }
    auto tp = std::chrono::steady_clock::now();
    detail::store_desirability(result, options.nonpositive_policy, P, weights, result.lambda, z_raw,
                               options.z_floor, ops.log_reversibility());
    tm.completion_seconds = detail::seconds_since(tp);
  } else {
    // v̂_n = −log Σ_k Φ_nk s_k e^{−d_k}; rows with a nonpositive sum take the largest d of their
    // functions (the whole level's when the row is empty) and are completed on the balanced
    // chain.
    std::vector<detail::SignedLog> u(static_cast<std::size_t>(N));
    detail::signed_log_product(phi_rows, w_next, d_next, options.threads, u.data());
    // Orientation Σ sign ẑ > 0 (the values span too many orders for Σ ẑ).
    std::int64_t positive = 0, negative = 0;
    for (const detail::SignedLog& e : u) (e.sign > 0 ? positive : negative) += e.sign != 0;
    if (negative > positive)
      for (detail::SignedLog& e : u) e.sign = -e.sign;
    Eigen::VectorXd v0(N), z_tilde(N);
    const double fallback = d_next.maxCoeff();
    for (Eigen::Index r = 0; r < N; ++r) {
      const detail::SignedLog& e = u[static_cast<std::size_t>(r)];
      if (e.sign > 0) {
        v0[r] = e.neg_log;
        z_tilde[r] = 1;
      } else {
        double worst = -std::numeric_limits<double>::infinity();
        for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(phi_rows, r); it; ++it)
          worst = std::max(worst, d_next[it.col()]);
        v0[r] = std::isfinite(worst) ? worst : fallback;
        z_tilde[r] = 0;
      }
    }
    v0.array() -= v0.minCoeff();
    std::int64_t nonpositive_rows = 0;
    for (Eigen::Index r = 0; r < N; ++r) nonpositive_rows += z_tilde[r] == 0;
    // Rows beyond trusted_range of the least v̂ of a positive row are re-solved too (the plain
    // path's z_floor of 1e-12 does the same beyond 27.6): see GalerkinPlannerOptions::
    // trusted_range. (The least v0 overall may sit on a nonpositive row, whose v0 is a fallback:
    // measured at depth 5, every positive row was more than 15 above it.)
    double least_positive = std::numeric_limits<double>::infinity();
    for (Eigen::Index r = 0; r < N; ++r)
      if (z_tilde[r] > 0) least_positive = std::min(least_positive, v0[r]);
    const Eigen::VectorXd positive_rows = z_tilde;  // the fallback below
    std::int64_t untrusted = 0;
    for (Eigen::Index r = 0; r < N; ++r)
      if (z_tilde[r] > 0 && v0[r] > least_positive + options.trusted_range) {
        z_tilde[r] = 0;
        ++untrusted;
      }
    tm.unpack_seconds = detail::seconds_since(tu);
    if (options.goal_eigenvalue) {
      std::vector<Eigen::Index> seeds;
      for (Eigen::Index n = 0; n < N; ++n)
        if (z_tilde[n] > 0 && v0[n] <= 1.0) seeds.push_back(n);
      Eigen::VectorXd z_start(N);  // e^{−v̂} on the rows with a positive sum (underflow is fine)
      for (Eigen::Index n = 0; n < N; ++n) z_start[n] = z_tilde[n] > 0 ? std::exp(-v0[n]) : 0.0;
      use_goal_eigenvalue(seeds, z_start);
    }
    auto tp = std::chrono::steady_clock::now();
    if (!std::isfinite(least_positive)) {
      // No row of ẑ is positive: nothing to serve as boundary values; keep the guess (finite).
      result.v = v0;
      result.nonpositive = nonpositive_rows;
      result.floored = N;
      result.z = (-result.v.array()).exp().matrix();
      result.message += (result.message.empty() ? "" : "; ") +
                        std::string(
                            "no row of the unpacked plan is positive: v-hat is the coarse "
                            "guess, not completed");
      tm.completion_seconds = detail::seconds_since(tp);
      result.unpack_seconds = tm.unpack_seconds + tm.completion_seconds;
      result.seconds = detail::seconds_since(t0);
      return result;
    }
    // B = D⁻¹ Q P D is in detailed balance with r e^{−2 v0} / Q when P is with r: the
    // completions below are then Cholesky factorizations (mmatrix_solver.hpp).
    auto balanced_log_r = [&](const Eigen::VectorXd& guess) {
      const Eigen::VectorXd& log_r = ops.log_reversibility();
      if (log_r.size() != N) return Eigen::VectorXd();
      return Eigen::VectorXd(log_r.array() - 2 * guess.array() - weights.array().log());
    };
    const bool completion = options.nonpositive_policy == NonpositivePolicy::bellman_completion;
    // The floor guards z's range in the plain path; here the completed s = e^{v0 − v} is a ratio
    // to the guess, and v = v0 − log s is representable for every positive s. Flooring s at
    // z_floor · max s (1e-12) would fix v = v0 + 27.6 wherever the guess v0 is low by more than
    // that — measured: 5,555 rows of the depth-4 task room332 — so the completion keeps every
    // positive s (the LU of this M-matrix resolves them far below 1e-16 of the largest: on the
    // depth-4 tasks, fixing only s ≥ 1e-8 of the largest and re-solving the rest in further
    // rounds gave the same values), and only the rows it leaves nonpositive take the plain floor
    // v0 − log z_floor (not v0 + 708).
    const double lambda = result.lambda > 0 ? result.lambda : 1.0;
    const double floor = completion ? std::numeric_limits<double>::min() : options.z_floor;

    // The completion from the goal's Dirichlet ball (GalerkinPlannerOptions::goal_ball_always;
    // goal_ball_solve.hpp): every row re-solved from the ball's core.
    GoalBallCompletion ball;
    auto goal_ball_completion = [&]() -> bool {
      if (!completion) return false;
      GoalBallOptions go;
      go.threads = options.threads;
      ball =
          complete_from_goal_ball(P, task, lambda, goal, goal_states, ops.log_reversibility(), go);
      return ball.tried;
    };
    auto use_goal_ball = [&](FlooredDesirability& fd) {
      fd = std::move(ball.ratio);
      v0 = ball.guess;
      result.message += (result.message.empty() ? "" : "; ") +
                        std::string("completed from the goal's Dirichlet ball (") +
                        std::to_string(ball.core_rows) + " core rows)";
    };

    FlooredDesirability fd;
    bool ball_tried = false, done = false;
    if (options.goal_ball_always && goal_ball_completion()) {
      ball_tried = true;
      if (ball.ratio.floored == 0) {
        use_goal_ball(fd);
        done = true;
      }
    }
    if (!done) {
      const TransitionMatrix B = balanced_matrix(P, task, v0, options.threads);
      const Eigen::VectorXd log_r_b = balanced_log_r(v0);
      fd = apply_nonpositive_policy(options.nonpositive_policy, B, Eigen::VectorXd::Ones(N), lambda,
                                    z_tilde, floor, log_r_b);
      // A trusted range that leaves rows unresolved (the guess too far below v over a large
      // region: measured at depth 5, 54,554 of 251,992 re-solved rows came back nonpositive and
      // the route error rose from 4.2 % to 46 %) is not used: the completion then re-solves only
      // the nonpositive rows, as without it.
      if (completion && untrusted > 0 && fd.floored > 0) {
        FlooredDesirability plain_fd =
            apply_nonpositive_policy(options.nonpositive_policy, B, Eigen::VectorXd::Ones(N),
                                     lambda, positive_rows, floor, log_r_b);
        if (plain_fd.floored < fd.floored) {  // else (the goal's own rows unresolved) keep it
          fd = std::move(plain_fd);
          result.message +=
              (result.message.empty() ? "" : "; ") +
              std::string("trusted range not used: its completion left rows unresolved");
        }
      }
      // Rows still unresolved (the goal's own among them, where λ̂ I − B_FF is no longer an
      // M-matrix): the goal-ball completion, kept if it leaves fewer rows unresolved.
      if (fd.floored > 0 && (ball_tried || goal_ball_completion())) {
        if (ball.ratio.floored < fd.floored) {
          use_goal_ball(fd);
        } else {
          result.message += (result.message.empty() ? "" : "; ") +
                            std::string(
                                "completion from the goal's Dirichlet ball not used: it "
                                "left ") +
                            std::to_string(ball.ratio.floored) + " rows unresolved";
        }
      }
    }
    if (completion)
      for (Eigen::Index n = 0; n < N; ++n)
        if (fd.z[n] <= std::numeric_limits<double>::min()) fd.z[n] = options.z_floor;
    result.v = v0 - fd.z.array().log().matrix();
    result.nonpositive = nonpositive_rows;
    result.floored = fd.floored;
    result.completed = fd.completed;
    result.v.array() -= result.v.minCoeff();
    result.z = (-result.v.array()).exp().matrix();
    tm.completion_seconds = detail::seconds_since(tp);
  }
  result.unpack_seconds = tm.unpack_seconds + tm.completion_seconds;
  result.seconds = detail::seconds_since(t0);
  return result;
}

}  // namespace dwplan
