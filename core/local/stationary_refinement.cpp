// The stationary refinement (beyond the paper; dwplan/local/stationary_refinement.hpp): the
// stationary law of the compressed optimal chain P̄* (Alg. 3 line 4) and the Galerkin
// eigenproblem on [Φ_l^K, e_R] (a variant of Alg. 3 line 13 with unit vectors for wavelets).
#include "dwplan/local/stationary_refinement.hpp"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <vector>

#include "dwplan/error.hpp"
#include "dwplan/planning/linear_operator.hpp"
#include "dwplan/planning/plan_assembly.hpp"
#include "local_internal.hpp"

namespace dwplan {
namespace {

using detail::galerkin_matrix;
using detail::seconds_since;

}  // namespace

AugmentedSolution solve_region_galerkin(const DiffusionWaveletTree& tree, const TransitionMatrix& P,
                                        const Task& task, int level,
                                        const std::vector<Eigen::Index>& region,
                                        const LocalPlanOptions& options) {
  options.validate();
  const Eigen::Index N = P.rows();
  DWPLAN_REQUIRE(P.rows() == P.cols() && tree.states() == N,
                 "solve_region_galerkin: P is " << P.rows() << " x " << P.cols()
                                                << ", the tree has " << tree.states() << " states");
  DWPLAN_REQUIRE(
      level >= 0 && level <= tree.levels(),
      "solve_region_galerkin: level l = " << level << " must be in [0, " << tree.levels() << "]");
  task.validate(N);
  std::vector<Eigen::Index> position(static_cast<std::size_t>(N), -1);
  for (std::size_t j = 0; j < region.size(); ++j) {
    const Eigen::Index n = region[j];
    DWPLAN_REQUIRE(n >= 0 && n < N,
                   "solve_region_galerkin: region state " << n << " not in [0, " << N << ")");
    DWPLAN_REQUIRE(position[static_cast<std::size_t>(n)] < 0,
                   "solve_region_galerkin: region state " << n << " given twice");
    position[static_cast<std::size_t>(n)] = static_cast<Eigen::Index>(j);
  }
  AugmentedSolution out;
  out.method = "region_galerkin";
  const auto t_form = std::chrono::steady_clock::now();
  // Φ_l^K: Φ_l with the region's rows set to 0, then orthonormalized through the eigenvectors of
  // its Gram matrix (columns inside the region drop out).
  const SparseMatrixD& phi = tree.scaling_functions(level);
  const Eigen::Index L = phi.cols();
  SparseMatrixD phi_k = phi;
  for (Eigen::Index c = 0; c < phi_k.outerSize(); ++c)
    for (SparseMatrixD::InnerIterator it(phi_k, c); it; ++it)
      if (position[static_cast<std::size_t>(it.row())] >= 0) it.valueRef() = 0;
  phi_k.prune(0.0, 0.0);
  const Eigen::MatrixXd gram = Eigen::MatrixXd(SparseMatrixD(phi_k.transpose() * phi_k));
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(gram);
  DWPLAN_DEMAND(es.info() == Eigen::Success, "solve_region_galerkin: Gram eigensolver failed");
  const double cut = 1e-10 * std::max(1.0, es.eigenvalues().cwiseAbs().maxCoeff());
  std::vector<Eigen::Index> keep;
  for (Eigen::Index j = 0; j < L; ++j)
    if (es.eigenvalues()[j] > cut) keep.push_back(j);
  const auto Lk = static_cast<Eigen::Index>(keep.size());
  const auto R = static_cast<Eigen::Index>(region.size());
  out.dim = Lk + R;
  DWPLAN_REQUIRE(out.dim >= 1 && out.dim <= 3000,
                 "solve_region_galerkin: the augmented basis has "
                     << out.dim << " columns (" << Lk << " coarse + " << R
                     << " region states), must be in [1, 3000] (it is solved densely)");
  Eigen::MatrixXd T(L, Lk);
  for (Eigen::Index j = 0; j < Lk; ++j)
    T.col(j) = es.eigenvectors().col(keep[static_cast<std::size_t>(j)]) /
               std::sqrt(es.eigenvalues()[keep[static_cast<std::size_t>(j)]]);
  const SparseMatrixD coarse = phi_k * SparseMatrixD(T.sparseView(0.0, 0.0));
  std::vector<Eigen::Triplet<double>> entries;
  entries.reserve(static_cast<std::size_t>(coarse.nonZeros() + R));
  for (Eigen::Index c = 0; c < coarse.outerSize(); ++c)
    for (SparseMatrixD::InnerIterator it(coarse, c); it; ++it)
      if (it.value() != 0) entries.emplace_back(it.row(), c, it.value());
  for (Eigen::Index j = 0; j < R; ++j)
    entries.emplace_back(region[static_cast<std::size_t>(j)], Lk + j, 1.0);
  SparseMatrixD B(N, out.dim);
  B.setFromTriplets(entries.begin(), entries.end());
  B.makeCompressed();
  const TransitionMatrix M = galerkin_matrix(P, task, B);
  out.nnz = M.nonZeros();
  out.form_seconds = seconds_since(t_form);

  const auto t_solve = std::chrono::steady_clock::now();
  EigenOptions eo;
  eo.tolerance = options.tolerance;
  eo.max_iterations = options.max_iterations;
  eo.perron = false;  // coordinates in B need not be positive
  const EigenResult solved = dense_eigen(Eigen::MatrixXd(M), eo);
  out.status = solved.status;
  out.message = solved.message;
  out.lambda = solved.lambda;
  out.residual = solved.residual;
  Eigen::VectorXd w = solved.z.size() == out.dim && solved.z.allFinite()
                          ? solved.z
                          : Eigen::VectorXd::Ones(out.dim).eval();
  Eigen::VectorXd z_raw = B * w;
  if (z_raw.sum() < 0) {
    w = -w;
    z_raw = -z_raw;
  }
  out.w = w;
  if (!z_raw.allFinite() || !(z_raw.maxCoeff() > 0) || !(out.lambda > 0)) {
    out.status = EigenStatus::numerical_issue;
    out.message += out.message.empty() ? "" : "; ";
    out.message += "no usable Perron vector on the augmented basis";
    if (!z_raw.allFinite() || !(z_raw.maxCoeff() > 0)) z_raw = Eigen::VectorXd::Ones(N);
  }
  detail::store_desirability(out, options.nonpositive_policy, P, task.weights(), out.lambda, z_raw,
                             options.z_floor);
  out.solve_seconds = seconds_since(t_solve);
  return out;
}

Eigen::VectorXd compressed_stationary_law(const DiffusionWaveletTree& tree,
                                          const CompressedOptimalChain& chain) {
  const std::int64_t N = tree.states();
  DWPLAN_REQUIRE(chain.level >= 0 && chain.level <= tree.levels() &&
                     chain.P_bar_t.rows() == tree.dim(chain.level),
                 "compressed_stationary_law: the compressed chain (level "
                     << chain.level << ", " << chain.P_bar_t.rows()
                     << " abstract states) does not belong to this tree");
  const Eigen::VectorXd uniform = Eigen::VectorXd::Constant(N, 1.0 / static_cast<double>(N));
  Eigen::VectorXd p =
      chain.level == 0 ? uniform
                       : Eigen::VectorXd(tree.scaling_functions(chain.level).transpose() * uniform);
  const SparseOperator op(chain.P_bar_t, 1);
  Eigen::VectorXd next(p.size());
  for (int it = 0; it < 100000; ++it) {
    op.perform_op(p.data(), next.data());
    const double sum = next.sum();
    DWPLAN_DEMAND(std::isfinite(sum) && sum != 0,
                  "compressed_stationary_law: the compressed chain lost all mass");
    next /= sum;
    const double change = (next - p).lpNorm<1>();
    p.swap(next);
    if (change <= 1e-12) break;
  }
  if (chain.level == 0) return p;
  return tree.scaling_functions(chain.level) * p;
}

}  // namespace dwplan
