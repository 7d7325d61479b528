// Algorithm 2 on a Kronecker chain with localized subspace trees: the Galerkin pencil per level,
// dense or iterative on the truncated, Kronecker-whitened basis (kronecker_galerkin_planner.hpp).
#include "dwplan/quadrotor/kronecker_galerkin_planner.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <sstream>
#include <string>
#include <utility>

#include "dwplan/error.hpp"
#include "dwplan/planning/galerkin_planner.hpp"
#include "dwplan/planning/plan_assembly.hpp"
#include "dwplan/quadrotor/kronecker_planner.hpp"
#include "sweep_options_check.hpp"

namespace dwplan {
namespace {

// Checks 2 or 3 subspaces with trees of their chains' sizes; returns the common levels.
int check_subspaces(const char* what, const std::vector<LocalizedKroneckerSubspace>& subspaces) {
  DWPLAN_REQUIRE(subspaces.size() == 2 || subspaces.size() == 3,
                 what << ": " << subspaces.size() << " subspaces, must be 2 or 3");
  int common = 0;
  std::int64_t n = 1;
  for (std::size_t f = 0; f < subspaces.size(); ++f) {
    const LocalizedKroneckerSubspace& s = subspaces[f];
    DWPLAN_REQUIRE(s.P != nullptr && s.tree != nullptr,
                   what << ": subspace " << f << " has a null chain or tree");
    DWPLAN_REQUIRE(s.P->rows() == s.P->cols() && s.P->rows() >= 1,
                   what << ": subspace " << f << ": P is " << s.P->rows() << " x " << s.P->cols()
                        << ", must be square and non-empty");
    DWPLAN_REQUIRE(s.tree->states() == s.P->rows(), what << ": subspace " << f << ": the tree has "
                                                         << s.tree->states()
                                                         << " states, the chain " << s.P->rows());
    DWPLAN_REQUIRE(n <= (std::int64_t{1} << 40) / s.P->rows(), what << ": more than 2^40 states");
    n *= s.P->rows();
    common = f == 0 ? s.tree->levels() : std::min(common, s.tree->levels());
  }
  return common;
}

// Whether the step j → j+1 keeps V_j in subspace f (C_j = I; LocalizedTreeOptions::identity_ratio).
bool identity_step(const LocalizedTree& tree, int j) {
  return tree.summary().levels[static_cast<std::size_t>(j)].identity_basis &&
         tree.dim(j) == tree.dim(j + 1);
}

// Φ^(f)_j = I in every subspace: every step below j kept V_0.
bool unit_level(const std::vector<LocalizedKroneckerSubspace>& s, int j) {
  for (const LocalizedKroneckerSubspace& f : s)
    for (int i = 0; i < j; ++i)
      if (!identity_step(*f.tree, i)) return false;
  return true;
}

std::vector<SubspaceBasis> level_subspaces(const std::vector<LocalizedKroneckerSubspace>& s,
                                           int j) {
  std::vector<SubspaceBasis> out;
  for (const LocalizedKroneckerSubspace& f : s)
    out.emplace_back(*f.P, f.tree->scaling_functions(j));
  return out;
}

// G_j = ⊗_f G^(f)_j, dense.
Eigen::MatrixXd dense_gram(const std::vector<LocalizedKroneckerSubspace>& s, int j) {
  std::vector<KroneckerFactor> g;
  for (const LocalizedKroneckerSubspace& f : s) g.emplace_back(f.tree->gram(j));
  return Eigen::MatrixXd(SparseMatrixD(kronecker_matrix(g)));
}

// The symmetric whitening of one subspace's Gram matrix, truncated: G = U Λ Uᵀ, kept the
// eigenvalues ≥ cutoff · max Λ, W = U_r Λ_r^{-1/2} (k × r; WᵀGW = I) and its left inverse on the
// kept span W⁺ = Λ_r^{1/2} U_rᵀ (r × k). B = Φ W is an orthonormal basis of the numerically
// resolved part of span Φ.
struct Whitening {
  Eigen::MatrixXd W, W_plus;
  SparseMatrixD basis;  // B = Φ W (n × r), stored sparse for SubspaceBasis
};

Whitening whiten(const LocalizedTree& tree, int j, double cutoff) {
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es{Eigen::MatrixXd(tree.gram(j))};
  const Eigen::VectorXd& ev = es.eigenvalues();  // ascending
  const double top = ev[ev.size() - 1];
  Eigen::Index first = 0;
  while (first < ev.size() - 1 && !(ev[first] >= cutoff * top)) ++first;
  const Eigen::Index r = ev.size() - first;
  const Eigen::MatrixXd U = es.eigenvectors().rightCols(r);
  const Eigen::ArrayXd lam = ev.tail(r).array();
  Whitening out;
  out.W = U * lam.rsqrt().matrix().asDiagonal();
  out.W_plus = lam.sqrt().matrix().asDiagonal() * U.transpose();
  const Eigen::MatrixXd B = tree.scaling_functions(j) * out.W;
  out.basis = B.sparseView();
  return out;
}

}  // namespace

std::vector<KroneckerFactor> kronecker_localized_basis(
    const std::vector<LocalizedKroneckerSubspace>& subspaces, int j) {
  const int levels = check_subspaces("kronecker_localized_basis", subspaces);
  DWPLAN_REQUIRE(j >= 0 && j <= levels,
                 "kronecker_localized_basis: level " << j << " not in [0, " << levels << "]");
  std::vector<KroneckerFactor> out;
  for (const LocalizedKroneckerSubspace& s : subspaces)
    out.emplace_back(s.tree->scaling_functions(j));
  return out;
}

KroneckerGalerkinPencil kronecker_galerkin_pencil(
    const std::vector<LocalizedKroneckerSubspace>& subspaces, const Eigen::VectorXd& weights, int j,
    int threads) {
  const int levels = check_subspaces("kronecker_galerkin_pencil", subspaces);
  DWPLAN_REQUIRE(j >= 0 && j <= levels,
                 "kronecker_galerkin_pencil: level " << j << " not in [0, " << levels << "]");
  KroneckerGalerkinPencil out;
  out.M = kronecker_compressed_matrix(level_subspaces(subspaces, j), weights, threads);
  out.G = dense_gram(subspaces, j);
  return out;
}

void KroneckerGalerkinOptions::validate(int levels) const {
  detail::validate_sweep_options(*this, levels, "KroneckerGalerkinOptions");
  DWPLAN_REQUIRE(gram_cutoff >= 0 && gram_cutoff < 1,
                 "KroneckerGalerkinOptions.gram_cutoff = " << gram_cutoff << " must be in [0, 1)");
}

PlanResult plan_kronecker_galerkin(const std::vector<LocalizedKroneckerSubspace>& subspaces,
                                   const Task& task, const KroneckerGalerkinOptions& options) {
  const auto t_start = std::chrono::steady_clock::now();
  const int common = check_subspaces("plan_kronecker_galerkin", subspaces);
  const std::size_t K = subspaces.size();
  std::int64_t N = 1;
  std::vector<KroneckerFactor> chain;
  std::vector<Eigen::Index> sizes;
  for (const LocalizedKroneckerSubspace& s : subspaces) {
    N *= s.P->rows();
    chain.emplace_back(*s.P);
    sizes.push_back(s.P->rows());
  }
  task.validate(N);
  options.validate(common);
  const int l = options.level;
  const int J = options.coarsest < 0 ? common : options.coarsest;
  const Eigen::VectorXd weights = task.weights();
  KroneckerWeightExpansion expansion;  // shared by the explicit levels (computed lazily)

  PlanResult result;
  result.level = l;
  result.coarsest = J;
  result.levels.resize(static_cast<std::size_t>(J - l + 1));
  Eigen::VectorXd w_next;  // w_{j+1}
  for (int j = J; j >= l; --j) {
    PlannerLevel& out = result.levels[static_cast<std::size_t>(j - l)];
    out.level = j;
    out.dim = 1;
    std::vector<Eigen::Index> dims;
    bool identity = j < J;
    for (const LocalizedKroneckerSubspace& s : subspaces) {
      dims.push_back(s.tree->dim(j));
      out.dim *= s.tree->dim(j);
      identity = identity && identity_step(*s.tree, j);
    }
    if (identity) {
      // V_j = V_{j+1} in every subspace: level j+1's pencil and solution.
      const PlannerLevel& coarser = result.levels[static_cast<std::size_t>(j + 1 - l)];
      const int level = out.level;
      out = coarser;
      out.level = level;
      out.method = "identity";
      out.iterations = out.matvecs = 0;
      out.seconds = out.compress_seconds = 0;
      continue;
    }
    // Φ_j = I in every subspace (G_j = I, M_j = Q ⊗ P_f), or the whitened reduced basis
    // B_j = ⊗_f Φ^(f)_j W_f (orthonormal): S_j = B_jᵀ Q (⊗ P_f) B_j, w_j = (⊗ W_f) y.
    const bool unit = unit_level(subspaces, j);
    std::vector<Whitening> white;
    std::vector<SubspaceBasis> reduced;
    std::vector<KroneckerFactor> to_level, from_level;  // ⊗ W_f and ⊗ W_f⁺
    std::int64_t rdim = out.dim;
    const auto t_compress = std::chrono::steady_clock::now();
    if (!unit) {
      rdim = 1;
      for (const LocalizedKroneckerSubspace& s : subspaces) {
        white.push_back(whiten(*s.tree, j, options.gram_cutoff));
        rdim *= white.back().W.cols();
      }
      for (std::size_t f = 0; f < K; ++f) {
        reduced.emplace_back(*subspaces[f].P, white[f].basis);
        to_level.emplace_back(white[f].W);
        from_level.emplace_back(white[f].W_plus);
      }
    }
    const bool dense = rdim <= options.dense_max_size;
    const bool explicit_level = dense || (!unit && rdim <= options.explicit_max_size);
    Eigen::MatrixXd S;
    std::unique_ptr<LinearOperator> op;
    if (explicit_level) {
      if (unit) {
        S = weights.asDiagonal() * Eigen::MatrixXd(kronecker_matrix(chain));
      } else {
        if (expansion.sizes.empty())
          expansion = kronecker_weight_expansion(weights, sizes, options.threads);
        S = kronecker_compressed_matrix(reduced, expansion, options.threads);
      }
      out.nnz = rdim * rdim;
      op = std::make_unique<DenseOperator>(S);
    } else if (unit) {
      op = std::make_unique<KroneckerOperator>(chain, weights, options.threads);
    } else {
      op = std::make_unique<KroneckerCompressedOperator>(reduced, weights, options.threads);
    }
    out.compress_seconds = detail::seconds_since(t_compress);
    result.compress_seconds += out.compress_seconds;

    // Warm start w̃_j = (⊗ C^(f)_j) w_{j+1} (Alg. 2 line 6), y₀ = (⊗ W_f⁺) w̃_j.
    Eigen::VectorXd start, y0;
    if (j == J) {
      start = Eigen::VectorXd::Ones(out.dim);
    } else {
      std::vector<KroneckerFactor> change;
      for (const LocalizedKroneckerSubspace& s : subspaces)
        change.emplace_back(s.tree->basis_change(j));
      start = detail::usable_start(kronecker_apply(change, w_next, options.threads));
    }
    y0 = detail::usable_start(unit ? start : kronecker_apply(from_level, start, options.threads));

    const auto t_solve = std::chrono::steady_clock::now();
    Eigen::VectorXd y;
    const std::string suffix = std::string(unit ? "" : "/whitened");
    if (dense) {
      out.method = "dense" + suffix;
      const PencilSolution sol =
          solve_pencil_dense(S, Eigen::MatrixXd::Identity(rdim, rdim), options.tolerance);
      out.status = sol.status;
      out.message = sol.message;
      out.lambda = sol.lambda;
      out.residual = sol.residual;
      out.iterations = out.matvecs = sol.iterations;
      y = sol.w.size() == rdim ? sol.w : y0;
    } else {
      EigenOptions eo = detail::level_eigen_options(options);
      if (eo.krylov_dimension > rdim) eo.krylov_dimension = 0;
      eo.start = y0;
      const EigenResult solved = detail::solve_level(options.solver, *op, eo);
      out.method =
          std::string(to_string(options.solver)) + suffix + (explicit_level ? "" : "/kronecker");
      out.status = solved.status;
      out.message = solved.message;
      out.lambda = solved.lambda;
      out.residual = solved.residual;
      out.iterations = solved.iterations;
      out.matvecs = solved.matvecs;
      y = solved.z.size() == rdim ? solved.z : y0;
    }
    out.seconds = detail::seconds_since(t_solve);
    result.solve_seconds += out.seconds;
    result.total_matvecs += out.matvecs;
    Eigen::VectorXd w = unit ? y : kronecker_apply(to_level, y, options.threads);
    // Orientation: Σ Φ_J w ≥ 0 at the coarsest level (column sums of each Φ^(f)_J), else along
    // the warm start.
    double dot = 0;
    if (j == J) {
      std::vector<KroneckerFactor> sums;
      for (const LocalizedKroneckerSubspace& s : subspaces) {
        const SparseMatrixD& phi = s.tree->scaling_functions(j);
        sums.emplace_back(Eigen::MatrixXd(Eigen::RowVectorXd::Ones(phi.rows()) * phi));
      }
      dot = kronecker_apply(sums, w, options.threads)[0];
    } else {
      dot = w.dot(start);
    }
    if (dot < 0) w = -w;
    out.w = w;
    w_next = w;
  }
  detail::summarize_level_statuses(result);

  const auto t_unpack = std::chrono::steady_clock::now();
  const PlannerLevel& finest = result.levels[0];
  result.lambda = finest.lambda;
  Eigen::VectorXd z_raw =
      kronecker_apply(kronecker_localized_basis(subspaces, l), finest.w, options.threads);
  z_raw = detail::usable_desirability(std::move(z_raw), result);
  FlooredDesirability fd = floor_desirability(z_raw, options.z_floor);
  z_raw.resize(0);
  result.z = std::move(fd.z);
  result.v = std::move(fd.v);
  result.nonpositive = fd.nonpositive;
  result.floored = fd.floored;
  result.unpack_seconds = detail::seconds_since(t_unpack);
  result.seconds = detail::seconds_since(t_start);
  return result;
}

}  // namespace dwplan
