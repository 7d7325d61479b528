#include "dwplan/kronecker_planner.hpp"

#include <Eigen/QR>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <sstream>

#include "dwplan/error.hpp"
#include "dwplan/kernels/parallel.hpp"
#include "plan_assembly.hpp"

namespace dwplan {
namespace {

// Stored densely when more than this fraction of the entries is nonzero.
constexpr double kDenseFraction = 0.3;

KroneckerFactor make_factor(const SparseMatrixD& m) {
  const double entries = static_cast<double>(m.rows()) * static_cast<double>(m.cols());
  if (static_cast<double>(m.nonZeros()) > kDenseFraction * entries)
    return KroneckerFactor(Eigen::MatrixXd(m));
  return KroneckerFactor(m);
}

void check_subspaces(const char* what, const TransitionMatrix& P_bar, const SparseMatrixD& phi_bar,
                     const TransitionMatrix& P_tilde, const SparseMatrixD& phi_tilde,
                     const Eigen::VectorXd& weights) {
  DWPLAN_REQUIRE(P_bar.rows() == P_bar.cols() && P_bar.rows() >= 1,
                 what << ": P_bar is " << P_bar.rows() << " x " << P_bar.cols()
                      << ", must be square and non-empty");
  DWPLAN_REQUIRE(P_tilde.rows() == P_tilde.cols() && P_tilde.rows() >= 1,
                 what << ": P_tilde is " << P_tilde.rows() << " x " << P_tilde.cols()
                      << ", must be square and non-empty");
  DWPLAN_REQUIRE(phi_bar.rows() == P_bar.rows() && phi_bar.cols() >= 1,
                 what << ": phi_bar is " << phi_bar.rows() << " x " << phi_bar.cols()
                      << ", must have " << P_bar.rows() << " rows and >= 1 column");
  DWPLAN_REQUIRE(phi_tilde.rows() == P_tilde.rows() && phi_tilde.cols() >= 1,
                 what << ": phi_tilde is " << phi_tilde.rows() << " x " << phi_tilde.cols()
                      << ", must have " << P_tilde.rows() << " rows and >= 1 column");
  const std::int64_t n = static_cast<std::int64_t>(P_bar.rows()) * P_tilde.rows();
  DWPLAN_REQUIRE(weights.size() == n, what << ": " << weights.size() << " weights for " << n
                                           << " = " << P_bar.rows() << " x " << P_tilde.rows()
                                           << " states");
  for (Eigen::Index k = 0; k < weights.size(); ++k)
    DWPLAN_REQUIRE(std::isfinite(weights[k]) && weights[k] >= 0,
                   what << ": weight[" << k << "] = " << weights[k] << " must be finite and >= 0");
}

}  // namespace

std::vector<KroneckerFactor> kronecker_basis(const DiffusionWaveletTree& tree_bar,
                                             const DiffusionWaveletTree& tree_tilde, int j) {
  const int levels = std::min(tree_bar.levels(), tree_tilde.levels());
  DWPLAN_REQUIRE(j >= 0 && j <= levels,
                 "kronecker_basis: level " << j << " not in [0, " << levels << "]");
  return {make_factor(tree_bar.scaling_functions(j)), make_factor(tree_tilde.scaling_functions(j))};
}

SeparableExpansion separable_expansion(const Eigen::VectorXd& weights, Eigen::Index n_bar,
                                       Eigen::Index n_tilde) {
  DWPLAN_REQUIRE(n_bar >= 1 && n_tilde >= 1 && weights.size() == n_bar * n_tilde,
                 "separable_expansion: " << weights.size() << " weights for " << n_bar << " x "
                                         << n_tilde << " states");
  DWPLAN_REQUIRE(weights.allFinite(), "separable_expansion: the weights are not finite");
  const Eigen::MatrixXd W =
      Eigen::Map<const RowMajorMatrixD>(weights.data(), n_bar, n_tilde);  // W(i, k)
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(W);
  qr.setThreshold(1e-15);
  const Eigen::Index r = std::max<Eigen::Index>(1, qr.rank());
  SeparableExpansion out;
  out.alpha = qr.householderQ() * Eigen::MatrixXd::Identity(n_bar, r);
  // W Π = Q R, so W = Q_r (R_r Πᵀ) up to the dropped block (|R_tt| ≤ 1e-15 |R_00| for t ≥ r).
  const Eigen::MatrixXd R = qr.matrixR().topRows(r).triangularView<Eigen::Upper>();
  out.beta = (R * qr.colsPermutation().transpose()).transpose();
  return out;
}

Eigen::MatrixXd kronecker_compressed_matrix(const TransitionMatrix& P_bar,
                                            const SparseMatrixD& phi_bar,
                                            const TransitionMatrix& P_tilde,
                                            const SparseMatrixD& phi_tilde,
                                            const Eigen::VectorXd& weights, int threads) {
  check_subspaces("kronecker_compressed_matrix", P_bar, phi_bar, P_tilde, phi_tilde, weights);
  return kronecker_compressed_matrix(P_bar, phi_bar, P_tilde, phi_tilde,
                                     separable_expansion(weights, P_bar.rows(), P_tilde.rows()),
                                     threads);
}

Eigen::MatrixXd kronecker_compressed_matrix(const TransitionMatrix& P_bar,
                                            const SparseMatrixD& phi_bar,
                                            const TransitionMatrix& P_tilde,
                                            const SparseMatrixD& phi_tilde,
                                            const SeparableExpansion& expansion, int threads) {
  DWPLAN_REQUIRE(threads >= 0,
                 "kronecker_compressed_matrix: threads = " << threads << " must be >= 0");
  const std::int64_t nb = P_bar.rows(), nt = P_tilde.rows();
  const std::int64_t kb = phi_bar.cols(), kt = phi_tilde.cols();
  const std::int64_t r = expansion.alpha.cols();
  DWPLAN_REQUIRE(P_bar.cols() == nb && P_tilde.cols() == nt && phi_bar.rows() == nb &&
                     phi_tilde.rows() == nt && kb >= 1 && kt >= 1,
                 "kronecker_compressed_matrix: P_bar "
                     << nb << " x " << P_bar.cols() << ", phi_bar " << phi_bar.rows() << " x " << kb
                     << ", P_tilde " << nt << " x " << P_tilde.cols() << ", phi_tilde "
                     << phi_tilde.rows() << " x " << kt);
  DWPLAN_REQUIRE(r >= 1 && expansion.alpha.rows() == nb && expansion.beta.rows() == nt &&
                     expansion.beta.cols() == r,
                 "kronecker_compressed_matrix: the expansion is "
                     << expansion.alpha.rows() << " x " << r << " and " << expansion.beta.rows()
                     << " x " << expansion.beta.cols() << " for " << nb << " x " << nt
                     << " states");
  DWPLAN_REQUIRE(kb * kt <= 20000, "kronecker_compressed_matrix: M would be "
                                       << kb * kt << " x " << kb * kt
                                       << ", above the dense limit 20000");
  DWPLAN_REQUIRE(r * std::max(kb * kb, kt * kt) <= (std::int64_t{1} << 27),
                 "kronecker_compressed_matrix: the slices need rank * k^2 = "
                     << r * std::max(kb * kb, kt * kt) << " values, above 2^27");
  const Eigen::MatrixXd Fb(phi_bar), Ft(phi_tilde);
  const Eigen::MatrixXd A = P_bar * Fb;    // n̄ × k̄
  const Eigen::MatrixXd B = P_tilde * Ft;  // ñ × k̃
  // X_t = Φ̄ᵀ diag(α_t) A (k̄ × k̄), Y_t = Φ̃ᵀ diag(β_t) B (k̃ × k̃); with W = Σ_t α_t β_tᵀ,
  // M = Σ_t X_t ⊗ Y_t. Stored as rows: X.row(t) = vec(X_t), S.row(t) = vec(Y_t) (column-major,
  // entry (c, d) of Y_t at c + d·k̃).
  Eigen::MatrixXd X(r, kb * kb), S(r, kt * kt);
  kernels::parallel_for_chunks(r, 1, threads, [&](std::int64_t b, std::int64_t e) {
    for (std::int64_t t = b; t < e; ++t) {
      const Eigen::MatrixXd Xt = Fb.transpose() * (expansion.alpha.col(t).asDiagonal() * A);
      const Eigen::MatrixXd Yt = Ft.transpose() * (expansion.beta.col(t).asDiagonal() * B);
      X.row(t) = Eigen::Map<const Eigen::RowVectorXd>(Xt.data(), kb * kb);
      S.row(t) = Eigen::Map<const Eigen::RowVectorXd>(Yt.data(), kt * kt);
    }
  });
  // Block row a: R_a = C_aᵀ S with C_a(t, b) = X_t[a, b], so
  // R_a(b, c + d·k̃) = Σ_t X_t[a, b] Y_t[c, d] = M[(a,c),(b,d)].
  Eigen::MatrixXd M(kb * kt, kb * kt);
  kernels::parallel_for_chunks(kb, 1, threads, [&](std::int64_t begin, std::int64_t end) {
    for (std::int64_t a = begin; a < end; ++a) {
      Eigen::MatrixXd C(r, kb);
      for (std::int64_t b = 0; b < kb; ++b) C.col(b) = X.col(a + b * kb);
      const Eigen::MatrixXd R = C.transpose() * S;  // k̄ × k̃²
      for (std::int64_t b = 0; b < kb; ++b)
        for (std::int64_t d = 0; d < kt; ++d)
          for (std::int64_t c = 0; c < kt; ++c) M(a * kt + c, b * kt + d) = R(b, c + d * kt);
    }
  });
  return M;
}

KroneckerCompressedOperator::KroneckerCompressedOperator(const TransitionMatrix& P_bar,
                                                         const SparseMatrixD& phi_bar,
                                                         const TransitionMatrix& P_tilde,
                                                         const SparseMatrixD& phi_tilde,
                                                         Eigen::VectorXd weights, int threads)
    : weights_(std::move(weights)), threads_(threads) {
  check_subspaces("KroneckerCompressedOperator", P_bar, phi_bar, P_tilde, phi_tilde, weights_);
  DWPLAN_REQUIRE(threads >= 0,
                 "KroneckerCompressedOperator: threads = " << threads << " must be >= 0");
  const SparseMatrixD Pb(P_bar), Pt(P_tilde);
  in_ = {make_factor(SparseMatrixD(Pb * phi_bar)), make_factor(SparseMatrixD(Pt * phi_tilde))};
  out_ = {make_factor(SparseMatrixD(phi_bar.transpose())),
          make_factor(SparseMatrixD(phi_tilde.transpose()))};
  rows_ = phi_bar.cols() * phi_tilde.cols();
}

void KroneckerCompressedOperator::perform_op(const double* x, double* y) const {
  Eigen::VectorXd t(weights_.size());
  kronecker_apply(in_, x, t.data(), threads_);
  t.array() *= weights_.array();
  kronecker_apply(out_, t.data(), y, threads_);
}

void KroneckerPlannerOptions::validate(int levels) const {
  const int last = coarsest < 0 ? levels : coarsest;
  DWPLAN_REQUIRE(coarsest >= -1 && coarsest <= levels,
                 "KroneckerPlannerOptions.coarsest = " << coarsest << " must be -1 or in [0, "
                                                       << levels << "] (the trees' common levels)");
  DWPLAN_REQUIRE(
      level >= 0 && level <= last,
      "KroneckerPlannerOptions.level = " << level << " must be in [0, coarsest = " << last << "]");
  DWPLAN_REQUIRE(
      dense_max_size >= 0 && dense_max_size <= 3000,
      "KroneckerPlannerOptions.dense_max_size = " << dense_max_size << " must be in [0, 3000]");
  DWPLAN_REQUIRE(explicit_max_size >= 0 && explicit_max_size <= 20000,
                 "KroneckerPlannerOptions.explicit_max_size = " << explicit_max_size
                                                                << " must be in [0, 20000]");
  DWPLAN_REQUIRE(std::isfinite(tolerance) && tolerance > 0,
                 "KroneckerPlannerOptions.tolerance = " << tolerance << " must be > 0");
  DWPLAN_REQUIRE(max_iterations >= 1,
                 "KroneckerPlannerOptions.max_iterations = " << max_iterations << " must be >= 1");
  DWPLAN_REQUIRE(krylov_dimension >= 0, "KroneckerPlannerOptions.krylov_dimension = "
                                            << krylov_dimension << " must be >= 0");
  DWPLAN_REQUIRE(z_floor > 0 && z_floor < 1,
                 "KroneckerPlannerOptions.z_floor = " << z_floor << " must be in (0, 1)");
  DWPLAN_REQUIRE(threads >= 0, "KroneckerPlannerOptions.threads = " << threads << " must be >= 0");
}

PlanResult plan_kronecker(const TransitionMatrix& P_bar, const DiffusionWaveletTree& tree_bar,
                          const TransitionMatrix& P_tilde, const DiffusionWaveletTree& tree_tilde,
                          const Task& task, const KroneckerPlannerOptions& options) {
  const auto t_start = std::chrono::steady_clock::now();
  DWPLAN_REQUIRE(P_bar.rows() == P_bar.cols() && P_tilde.rows() == P_tilde.cols(),
                 "plan_kronecker: P_bar is " << P_bar.rows() << " x " << P_bar.cols()
                                             << ", P_tilde " << P_tilde.rows() << " x "
                                             << P_tilde.cols() << "; both must be square");
  DWPLAN_REQUIRE(tree_bar.states() == P_bar.rows() && tree_tilde.states() == P_tilde.rows(),
                 "plan_kronecker: the trees have " << tree_bar.states() << " and "
                                                   << tree_tilde.states() << " states, the chains "
                                                   << P_bar.rows() << " and " << P_tilde.rows());
  const std::int64_t N = static_cast<std::int64_t>(P_bar.rows()) * P_tilde.rows();
  task.validate(N);
  const int common = std::min(tree_bar.levels(), tree_tilde.levels());
  options.validate(common);
  const int l = options.level;
  const int J = options.coarsest < 0 ? common : options.coarsest;
  const Eigen::VectorXd weights = task.weights();
  // The weights' expansion W = Σ_t α_t β_tᵀ, shared by every explicit level (computed lazily).
  SeparableExpansion expansion;

  PlanResult result;
  result.level = l;
  result.coarsest = J;
  result.levels.resize(J - l + 1);

  Eigen::VectorXd w_next;  // w_{j+1}
  for (int j = J; j >= l; --j) {
    PlannerLevel& out = result.levels[j - l];
    out.level = j;
    out.dim = tree_bar.dim(j) * tree_tilde.dim(j);
    // The operator M_j (timed as compress_seconds).
    const auto t_compress = std::chrono::steady_clock::now();
    const bool dense_solve = out.dim <= options.dense_max_size ||
                             (options.solver == LevelSolver::arnoldi && out.dim < 3);
    const bool explicit_level = dense_solve || (j >= 1 && out.dim <= options.explicit_max_size);
    Eigen::MatrixXd M;
    std::unique_ptr<LinearOperator> op;
    if (explicit_level) {
      if (j == 0) {
        const TransitionMatrix K =
            kronecker_matrix({KroneckerFactor(P_bar), KroneckerFactor(P_tilde)});
        M = weights.asDiagonal() * Eigen::MatrixXd(K);
      } else {
        if (expansion.alpha.size() == 0)
          expansion = separable_expansion(weights, P_bar.rows(), P_tilde.rows());
        M = kronecker_compressed_matrix(P_bar, tree_bar.scaling_functions(j), P_tilde,
                                        tree_tilde.scaling_functions(j), expansion,
                                        options.threads);
      }
      out.nnz = out.dim * out.dim;
      if (!dense_solve) op = std::make_unique<DenseOperator>(M);
    } else if (j == 0) {
      op = std::make_unique<KroneckerOperator>(
          std::vector<KroneckerFactor>{KroneckerFactor(P_bar), KroneckerFactor(P_tilde)}, weights,
          options.threads);
    } else {
      op = std::make_unique<KroneckerCompressedOperator>(P_bar, tree_bar.scaling_functions(j),
                                                         P_tilde, tree_tilde.scaling_functions(j),
                                                         weights, options.threads);
    }
    out.compress_seconds = detail::seconds_since(t_compress);
    result.compress_seconds += out.compress_seconds;

    Eigen::VectorXd start = j == J ? Eigen::VectorXd::Ones(out.dim)
                                   : kronecker_apply({make_factor(tree_bar.basis_change(j)),
                                                      make_factor(tree_tilde.basis_change(j))},
                                                     w_next, options.threads);
    if (!(start.norm() > 0) || !start.allFinite()) start = Eigen::VectorXd::Ones(out.dim);
    EigenOptions eo;
    eo.tolerance = options.tolerance;
    eo.max_iterations = options.max_iterations;
    eo.krylov_dimension = options.krylov_dimension > out.dim ? 0 : options.krylov_dimension;
    eo.perron = false;  // compressed eigenvectors need not be positive
    eo.start = start;
    const auto t_solve = std::chrono::steady_clock::now();
    EigenResult solved;
    if (dense_solve) {
      out.method = "dense";
      solved = dense_eigen(M, eo);
    } else {
      out.method = to_string(options.solver);
      if (!explicit_level) out.method += "/kronecker";
      solved = options.solver == LevelSolver::power ? power_iteration(*op, eo)
                                                    : arnoldi_spectra(*op, eo);
    }
    result.solve_seconds += detail::seconds_since(t_solve);
    out.status = solved.status;
    out.message = solved.message;
    out.lambda = solved.lambda;
    out.residual = solved.residual;
    out.iterations = solved.iterations;
    out.matvecs = solved.matvecs;
    out.seconds = solved.seconds;
    result.total_matvecs += solved.matvecs;
    Eigen::VectorXd w = solved.z.size() == out.dim ? solved.z : start;
    if (j == J) {
      if (kronecker_apply(kronecker_basis(tree_bar, tree_tilde, j), w, options.threads).sum() < 0)
        w = -w;
    } else if (w.dot(start) < 0) {
      w = -w;
    }
    out.w = w;
    w_next = w;
  }
  detail::summarize_level_statuses(result);

  const auto t_unpack = std::chrono::steady_clock::now();
  const PlannerLevel& finest = result.levels[0];
  result.lambda = finest.lambda;
  Eigen::VectorXd z_raw =
      kronecker_apply(kronecker_basis(tree_bar, tree_tilde, l), finest.w, options.threads);
  z_raw = detail::usable_desirability(std::move(z_raw), result);
  FlooredDesirability fd = floor_desirability(z_raw, options.z_floor);
  result.z = std::move(fd.z);
  result.v = std::move(fd.v);
  result.nonpositive = fd.nonpositive;
  result.floored = fd.floored;
  result.unpack_seconds = detail::seconds_since(t_unpack);
  result.seconds = detail::seconds_since(t_start);
  return result;
}

}  // namespace dwplan
