#include "dwplan/planning/multiscale_planner.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <memory>
#include <sstream>

#include "dwplan/error.hpp"
#include "dwplan/planning/linear_operator.hpp"
#include "dwplan/planning/plan_assembly.hpp"
#include "dwplan/planning/planning_metrics.hpp"

namespace dwplan {

const char* to_string(LevelSolver solver) {
  return solver == LevelSolver::power ? "power" : "arnoldi";
}

void PlannerOptions::validate(const DiffusionWaveletTree& tree) const {
  const int J = tree.levels();
  const int last = coarsest < 0 ? J : coarsest;
  DWPLAN_REQUIRE(coarsest >= -1 && coarsest <= J,
                 "PlannerOptions.coarsest = " << coarsest << " must be -1 or in [0, " << J
                                              << "] (the tree has " << J << " levels)");
  DWPLAN_REQUIRE(
      level >= 0 && level <= last,
      "PlannerOptions.level = " << level << " must be in [0, coarsest = " << last << "]");
  DWPLAN_REQUIRE(dense_max_size >= 0 && dense_max_size <= 3000,
                 "PlannerOptions.dense_max_size = " << dense_max_size << " must be in [0, 3000]");
  DWPLAN_REQUIRE(std::isfinite(tolerance) && tolerance > 0,
                 "PlannerOptions.tolerance = " << tolerance << " must be > 0");
  DWPLAN_REQUIRE(max_iterations >= 1,
                 "PlannerOptions.max_iterations = " << max_iterations << " must be >= 1");
  DWPLAN_REQUIRE(krylov_dimension >= 0,
                 "PlannerOptions.krylov_dimension = " << krylov_dimension << " must be >= 0");
  DWPLAN_REQUIRE(z_floor > 0 && z_floor < 1,
                 "PlannerOptions.z_floor = " << z_floor << " must be in (0, 1)");
  DWPLAN_REQUIRE(threads >= 0, "PlannerOptions.threads = " << threads << " must be >= 0");
}

Eigen::VectorXd unpack_to_states(const DiffusionWaveletTree& tree, int j,
                                 const Eigen::VectorXd& w) {
  DWPLAN_REQUIRE(j >= 0 && j <= tree.levels(),
                 "unpack_to_states: level " << j << " not in [0, " << tree.levels() << "]");
  DWPLAN_REQUIRE(w.size() == tree.dim(j), "unpack_to_states: w has "
                                              << w.size() << " values, level " << j << " has "
                                              << tree.dim(j));
  if (j == 0) return w;
  return tree.scaling_functions(j) * w;
}

const PlannerLevel& PlanResult::at(int j) const {
  DWPLAN_REQUIRE(j >= level && j < level + static_cast<int>(levels.size()),
                 "PlanResult::at: level " << j << " was not solved (levels " << level << " … "
                                          << level + static_cast<int>(levels.size()) - 1 << ")");
  return levels[j - level];
}

PlanResult plan_multiscale(const DiffusionWaveletTree& tree, const TransitionMatrix& P,
                           const Task& task, const PlannerOptions& options) {
  const auto t_start = std::chrono::steady_clock::now();
  DWPLAN_REQUIRE(P.rows() == P.cols(), "plan: P is " << P.rows() << " x " << P.cols());
  DWPLAN_REQUIRE(tree.levels() >= 0 && tree.states() == P.rows(),
                 "plan: the tree has " << tree.states() << " states, the chain " << P.rows());
  task.validate(P.rows());
  options.validate(tree);
  const int l = options.level;
  const int J = options.coarsest < 0 ? tree.levels() : options.coarsest;

  PlanResult result;
  result.level = l;
  result.coarsest = J;
  result.levels.resize(J - l + 1);

  // Fine to coarse: the compressed operators (Alg. 2 lines 1–4), kept column-major for the
  // products and row-major for the parallel mat-vec.
  const auto t_compress = std::chrono::steady_clock::now();
  const Eigen::VectorXd weights = task.weights();
  // Levels whose M_j is denser than kDenseFraction are kept (and multiplied) as dense matrices:
  // sparse × sparse products with nearly dense results are far slower than dense products.
  // Either way each entry is the same fixed sequence of operations (thread-independent).
  constexpr double kDenseFraction = 0.1;
  std::vector<TransitionMatrix> M(J - l + 1);
  std::vector<Eigen::MatrixXd> Md(J - l + 1);
  std::vector<char> is_dense(J - l + 1, 0);
  {
    auto t0 = std::chrono::steady_clock::now();
    const TransitionMatrix qp = qp_matrix(P, weights);
    SparseMatrixD current;
    Eigen::MatrixXd current_dense;
    bool dense_now = false;
    if (l == 0) {
      M[0] = qp;
      current = qp;
    } else {
      const SparseMatrixD& phi = tree.scaling_functions(l);
      const SparseMatrixD qp_phi = qp * phi;
      current = SparseMatrixD(phi.transpose()) * qp_phi;
      M[0] = current;
    }
    auto maybe_densify = [&](int k) {
      const double dim = static_cast<double>(current.rows());
      if (!dense_now && static_cast<double>(current.nonZeros()) > kDenseFraction * dim * dim) {
        dense_now = true;
        current_dense = Eigen::MatrixXd(current);
        current.resize(0, 0);
        M[k].resize(0, 0);
      }
      if (dense_now) {
        Md[k] = current_dense;
        is_dense[k] = 1;
      }
    };
    maybe_densify(0);
    result.levels[0].compress_seconds = detail::seconds_since(t0);
    for (int j = l; j < J; ++j) {
      t0 = std::chrono::steady_clock::now();
      const SparseMatrixD& B = tree.basis_change(j);
      const int k = j + 1 - l;
      if (dense_now) {
        const Eigen::MatrixXd MB = current_dense * B;
        current_dense = SparseMatrixD(B.transpose()) * MB;
      } else {
        const SparseMatrixD MB = current * B;
        current = SparseMatrixD(B.transpose()) * MB;
        M[k] = current;
      }
      maybe_densify(k);
      result.levels[k].compress_seconds = detail::seconds_since(t0);
    }
  }
  result.compress_seconds = detail::seconds_since(t_compress);

  // Coarse to fine (Alg. 2 lines 5–9).
  const auto t_solve = std::chrono::steady_clock::now();
  Eigen::VectorXd w_next;  // w_{j+1}
  for (int j = J; j >= l; --j) {
    PlannerLevel& out = result.levels[j - l];
    const bool stored_dense = is_dense[j - l] != 0;
    const TransitionMatrix& Mj = M[j - l];
    const Eigen::MatrixXd& Mjd = Md[j - l];
    out.level = j;
    out.dim = stored_dense ? Mjd.rows() : Mj.rows();
    out.nnz = stored_dense ? Mjd.size() : Mj.nonZeros();
    DWPLAN_DEMAND(out.dim == tree.dim(j),
                  "M_" << j << " has " << out.dim << " rows, tree dim " << tree.dim(j));
    Eigen::VectorXd start =
        j == J ? Eigen::VectorXd::Ones(out.dim) : Eigen::VectorXd(tree.basis_change(j) * w_next);
    const EigenOptions eo = detail::level_eigen_options(options);
    EigenResult solved;
    if (detail::solves_densely(options.solver, options.dense_max_size, out.dim)) {
      out.method = "dense";
      solved = dense_eigen(stored_dense ? Mjd : Eigen::MatrixXd(Mj), eo);
    } else {
      std::unique_ptr<LinearOperator> op_holder;
      if (stored_dense)
        op_holder = std::make_unique<DenseOperator>(Mjd);
      else
        op_holder = std::make_unique<SparseOperator>(Mj, options.threads);
      const LinearOperator& op = *op_holder;
      out.method = to_string(options.solver);
      auto run = [&](const Eigen::VectorXd& s) {
        EigenOptions o = eo;
        o.start = s;
        if (o.krylov_dimension > out.dim) o.krylov_dimension = 0;
        return detail::solve_level(options.solver, op, o);
      };
      start = detail::usable_start(std::move(start));
      solved = run(start);
      if (options.cold_start_reference) {
        const EigenResult cold = run(Eigen::VectorXd::Ones(out.dim));
        out.cold_iterations = cold.iterations;
        out.cold_matvecs = cold.matvecs;
        out.cold_seconds = cold.seconds;
        out.cold_status = cold.status;
        result.total_cold_matvecs += cold.matvecs;
      }
    }
    detail::record_level_solve(solved, out, result);
    out.w = detail::oriented_level_vector(solved, start, j == J, [&](const Eigen::VectorXd& w) {
      return unpack_to_states(tree, j, w).sum();
    });
    w_next = out.w;
  }
  // Worst status over the levels; message of the first (coarsest) non-converged one.
  detail::summarize_level_statuses(result);
  result.solve_seconds = detail::seconds_since(t_solve);

  // ẑ_l = Φ_l w_l (Alg. 2 line 10) and the floor policy.
  const auto t_unpack = std::chrono::steady_clock::now();
  const PlannerLevel& finest = result.levels[0];
  result.lambda = finest.lambda;
  Eigen::VectorXd z_raw = unpack_to_states(tree, l, finest.w);
  z_raw = detail::usable_desirability(std::move(z_raw), result);
  detail::store_desirability(result, options.nonpositive_policy, P, task.weights(), result.lambda,
                             z_raw, options.z_floor);
  result.unpack_seconds = detail::seconds_since(t_unpack);
  result.seconds = detail::seconds_since(t_start);
  return result;
}

namespace {

std::vector<LevelAccuracy> accuracy_table(
    const TransitionMatrix& P, const PlanResult& plan, double lambda, const Eigen::VectorXd& z,
    int threads, const std::function<FlooredDesirability(const PlannerLevel&)>& policy) {
  DWPLAN_REQUIRE(z.size() == P.rows(), "plan_accuracy: reference z has "
                                           << z.size() << " values for " << P.rows() << " states");
  DWPLAN_REQUIRE(z.allFinite() && z.minCoeff() > 0, "plan_accuracy: reference z must be > 0");
  const Eigen::VectorXd v = value_from_desirability(z);
  std::vector<LevelAccuracy> table;
  for (const PlannerLevel& lv : plan.levels) {
    LevelAccuracy row;
    row.level = lv.level;
    row.dim = lv.dim;
    row.method = lv.method;
    row.iterations = lv.iterations;
    row.cold_iterations = lv.cold_iterations;
    row.seconds = lv.seconds;
    row.cold_seconds = lv.cold_seconds;
    const FlooredDesirability fd = policy(lv);
    row.nonpositive = fd.nonpositive;
    row.floored = fd.floored;
    row.completed = fd.completed;
    const AccuracyReport rep = accuracy_report(P, lambda, v, lv.lambda, fd.v, threads);
    row.rms_v = rep.value.rms;
    row.max_v = rep.value.max;
    row.lambda_error = rep.lambda_relative_error;
    row.mean_kl = rep.mean_kl;
    table.push_back(row);
  }
  std::sort(table.begin(), table.end(),
            [](const LevelAccuracy& a, const LevelAccuracy& b) { return a.level < b.level; });
  return table;
}

}  // namespace

std::vector<LevelAccuracy> plan_accuracy(const DiffusionWaveletTree& tree,
                                         const TransitionMatrix& P, const Task& task,
                                         const PlanResult& plan, double lambda,
                                         const Eigen::VectorXd& z, const PlannerOptions& options) {
  const Eigen::VectorXd q_weights = task.weights();
  return accuracy_table(P, plan, lambda, z, options.threads, [&](const PlannerLevel& lv) {
    return apply_nonpositive_policy(options.nonpositive_policy, P, q_weights,
                                    lv.lambda > 0 ? lv.lambda : 1.0,
                                    unpack_to_states(tree, lv.level, lv.w), options.z_floor);
  });
}

std::vector<LevelAccuracy> plan_accuracy(const DiffusionWaveletTree& tree,
                                         const TransitionMatrix& P, const PlanResult& plan,
                                         double lambda, const Eigen::VectorXd& z, double z_floor,
                                         int threads) {
  return accuracy_table(P, plan, lambda, z, threads, [&](const PlannerLevel& lv) {
    return floor_desirability(unpack_to_states(tree, lv.level, lv.w), z_floor);
  });
}

}  // namespace dwplan
