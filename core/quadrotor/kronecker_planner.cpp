#include "dwplan/quadrotor/kronecker_planner.hpp"

#include <Eigen/QR>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <sstream>
#include <utility>

#include "dwplan/error.hpp"
#include "dwplan/kernels/parallel.hpp"
#include "dwplan/planning/plan_assembly.hpp"
#include "sweep_options_check.hpp"

namespace dwplan {
namespace {

// Stored densely when more than this fraction of the entries is nonzero.
constexpr double kDenseFraction = 0.3;
// Largest explicit M (|X| × |X| doubles: 3.2 GB) and largest slice storage (1 GB).
constexpr std::int64_t kExplicitMax = detail::kKroneckerExplicitMax;
constexpr std::int64_t kSliceMax = std::int64_t{1} << 27;

KroneckerFactor make_factor(const SparseMatrixD& m) {
  const double entries = static_cast<double>(m.rows()) * static_cast<double>(m.cols());
  if (static_cast<double>(m.nonZeros()) > kDenseFraction * entries)
    return KroneckerFactor(Eigen::MatrixXd(m));
  return KroneckerFactor(m);
}

// body(0, n) inline for one thread (no nested arena when called from inside a task).
template <class Body>
void for_chunks(std::int64_t n, int threads, const Body& body) {
  if (threads == 1) {
    if (n > 0) body(0, n);
  } else {
    kernels::parallel_for_chunks(n, 1, threads, body);
  }
}

// Checks the subspaces (2 or 3, consistent shapes) and, when given, the weights; returns N.
std::int64_t check_subspaces(const char* what, const std::vector<SubspaceBasis>& subspaces,
                             const Eigen::VectorXd* weights) {
  DWPLAN_REQUIRE(subspaces.size() == 2 || subspaces.size() == 3,
                 what << ": " << subspaces.size() << " subspaces, must be 2 or 3");
  std::int64_t n = 1;
  for (std::size_t f = 0; f < subspaces.size(); ++f) {
    const SubspaceBasis& s = subspaces[f];
    DWPLAN_REQUIRE(s.P != nullptr && s.phi != nullptr,
                   what << ": subspace " << f << " has a null chain or basis");
    DWPLAN_REQUIRE(s.P->rows() == s.P->cols() && s.P->rows() >= 1,
                   what << ": subspace " << f << ": P is " << s.P->rows() << " x " << s.P->cols()
                        << ", must be square and non-empty");
    DWPLAN_REQUIRE(s.phi->rows() == s.P->rows() && s.phi->cols() >= 1,
                   what << ": subspace " << f << ": phi is " << s.phi->rows() << " x "
                        << s.phi->cols() << ", must have " << s.P->rows()
                        << " rows and >= 1 column");
    DWPLAN_REQUIRE(n <= (std::int64_t{1} << 40) / s.P->rows(), what << ": more than 2^40 states");
    n *= s.P->rows();
  }
  if (weights != nullptr) {
    DWPLAN_REQUIRE(weights->size() == n,
                   what << ": " << weights->size() << " weights for " << n << " states");
    for (Eigen::Index k = 0; k < weights->size(); ++k)
      DWPLAN_REQUIRE(
          std::isfinite((*weights)[k]) && (*weights)[k] >= 0,
          what << ": weight[" << k << "] = " << (*weights)[k] << " must be finite and >= 0");
  }
  return n;
}

// One subspace at one level as dense matrices: Φ (n × k) and A = P Φ (n × k).
struct DenseSubspace {
  Eigen::MatrixXd phi, A;
};

DenseSubspace densify(const SubspaceBasis& s) {
  DenseSubspace d;
  d.phi = Eigen::MatrixXd(*s.phi);
  d.A = *s.P * d.phi;
  return d;
}

// Row t (< coef.cols()) = vec(Φᵀ diag(coef.col(t)) A), column-major (entry (c, d) at c + d·k).
Eigen::MatrixXd slice_products(const DenseSubspace& d, const Eigen::MatrixXd& coef, int threads) {
  const std::int64_t r = coef.cols(), k = d.phi.cols();
  Eigen::MatrixXd X(r, k * k);
  for_chunks(r, threads, [&](std::int64_t b, std::int64_t e) {
    for (std::int64_t t = b; t < e; ++t) {
      const Eigen::MatrixXd Xt = d.phi.transpose() * (coef.col(t).asDiagonal() * d.A);
      X.row(t) = Eigen::Map<const Eigen::RowVectorXd>(Xt.data(), k * k);
    }
  });
  return X;
}

// M = Σ_t X_t ⊗ S_t with X.row(t) = vec(X_t) (k0 × k0) and S.row(t) = vec(S_t) (K × K), both
// column-major. Block row a: R_a = C_aᵀ S with C_a(t, b) = X_t[a, b], so
// R_a(b, c + d·K) = Σ_t X_t[a, b] S_t[c, d] = M[(a,c),(b,d)]. Each block row is one task.
Eigen::MatrixXd kronecker_sum(const Eigen::MatrixXd& X, std::int64_t k0, const Eigen::MatrixXd& S,
                              std::int64_t K, int threads) {
  const std::int64_t r = X.rows();
  Eigen::MatrixXd M(k0 * K, k0 * K);
  for_chunks(k0, threads, [&](std::int64_t begin, std::int64_t end) {
    for (std::int64_t a = begin; a < end; ++a) {
      Eigen::MatrixXd C(r, k0);
      for (std::int64_t b = 0; b < k0; ++b) C.col(b) = X.col(a + b * k0);
      const Eigen::MatrixXd R = C.transpose() * S;  // k0 × K²
      for (std::int64_t b = 0; b < k0; ++b)
        for (std::int64_t d = 0; d < K; ++d)
          for (std::int64_t c = 0; c < K; ++c) M(a * K + c, b * K + d) = R(b, c + d * K);
    }
  });
  return M;
}

// The two-factor contraction M = Σ_t (Φ_0ᵀ diag(α_t) A_0) ⊗ (Φ_1ᵀ diag(β_t) A_1).
Eigen::MatrixXd compressed_two(const DenseSubspace& a, const DenseSubspace& b,
                               const SeparableExpansion& e, int threads) {
  const Eigen::MatrixXd X = slice_products(a, e.alpha, threads);
  const Eigen::MatrixXd S = slice_products(b, e.beta, threads);
  return kronecker_sum(X, a.phi.cols(), S, b.phi.cols(), threads);
}

void check_expansion(const char* what, const SeparableExpansion& e, Eigen::Index n0,
                     Eigen::Index n1) {
  const Eigen::Index r = e.alpha.cols();
  DWPLAN_REQUIRE(r >= 1 && e.alpha.rows() == n0 && e.beta.rows() == n1 && e.beta.cols() == r,
                 what << ": the expansion is " << e.alpha.rows() << " x " << r << " and "
                      << e.beta.rows() << " x " << e.beta.cols() << " for " << n0 << " x " << n1
                      << " states");
}

// The rank-revealing factorization of separable_expansion: W Π = Q R (column pivoting), so
// W = Q_r (R_r Πᵀ) up to the dropped block (|R_tt| ≤ 1e-15 |R_00| for t ≥ r):
// α = Q[:, <r], β = (R[<r, :] Πᵀ)ᵀ, r ≥ 1.
SeparableExpansion pivoted_expansion(const Eigen::MatrixXd& W) {
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(W);
  qr.setThreshold(1e-15);
  const Eigen::Index r = std::max<Eigen::Index>(1, qr.rank());
  SeparableExpansion out;
  out.alpha = qr.householderQ() * Eigen::MatrixXd::Identity(W.rows(), r);
  const Eigen::MatrixXd R = qr.matrixR().topRows(r).triangularView<Eigen::Upper>();
  out.beta = (R * qr.colsPermutation().transpose()).transpose();
  return out;
}

// separable_expansion for a wide W (n0 × rest, rest > n0, e.g. 200 × 40,000 for three axes):
// the same rank-revealing factorization through a blocked (BLAS-3) QR of the tall Wᵀ first,
//   Wᵀ = Q_1 R_1,  R_1ᵀ Π = Q_2 R_2 (column pivoting, n0 × n0),
//   W = Q_2 R_2 Πᵀ Q_1ᵀ:  α = Q_2[:, <r],  β = Q_1 [(R_2[<r, :] Πᵀ)ᵀ; 0],
// dropping pivots |R_2,tt| ≤ 1e-15 |R_2,00| as separable_expansion does. Orthogonal transforms
// only (backward stable, ~1e-14 ‖W‖); about 5× faster than the column-pivoting QR of W itself,
// whose Householder steps each stream the whole n0 × rest matrix.
SeparableExpansion wide_expansion(const Eigen::VectorXd& weights, Eigen::Index n0,
                                  Eigen::Index rest) {
  DWPLAN_DEMAND(rest > n0 && weights.size() == n0 * rest,
                "wide_expansion: " << weights.size() << " weights, " << n0 << " x " << rest);
  // Wᵀ(c, i) = W(i, c) = weights[i · rest + c]: the column-major rest × n0 view.
  const Eigen::HouseholderQR<Eigen::MatrixXd> qr1(
      Eigen::Map<const Eigen::MatrixXd>(weights.data(), rest, n0));
  const Eigen::MatrixXd R1t =
      Eigen::MatrixXd(qr1.matrixQR().topRows(n0).triangularView<Eigen::Upper>()).transpose();
  SeparableExpansion out = pivoted_expansion(R1t);  // α = Q_2[:, <r], β = (R_2[<r, :] Πᵀ)ᵀ
  Eigen::MatrixXd B = Eigen::MatrixXd::Zero(rest, out.beta.cols());
  B.topRows(n0) = out.beta;
  out.beta = qr1.householderQ() * B;
  return out;
}

}  // namespace

std::vector<KroneckerFactor> kronecker_basis(
    const std::vector<std::reference_wrapper<const DiffusionWaveletTree>>& trees, int j) {
  DWPLAN_REQUIRE(trees.size() == 2 || trees.size() == 3,
                 "kronecker_basis: " << trees.size() << " trees, must be 2 or 3");
  int levels = trees.front().get().levels();
  for (const DiffusionWaveletTree& t : trees) levels = std::min(levels, t.levels());
  DWPLAN_REQUIRE(j >= 0 && j <= levels,
                 "kronecker_basis: level " << j << " not in [0, " << levels << "]");
  std::vector<KroneckerFactor> out;
  for (const DiffusionWaveletTree& t : trees) out.push_back(make_factor(t.scaling_functions(j)));
  return out;
}

std::vector<KroneckerFactor> kronecker_basis(const DiffusionWaveletTree& tree_bar,
                                             const DiffusionWaveletTree& tree_tilde, int j) {
  return kronecker_basis({tree_bar, tree_tilde}, j);
}

SeparableExpansion separable_expansion(const Eigen::VectorXd& weights, Eigen::Index n_bar,
                                       Eigen::Index n_tilde) {
  DWPLAN_REQUIRE(n_bar >= 1 && n_tilde >= 1 && weights.size() == n_bar * n_tilde,
                 "separable_expansion: " << weights.size() << " weights for " << n_bar << " x "
                                         << n_tilde << " states");
  DWPLAN_REQUIRE(weights.allFinite(), "separable_expansion: the weights are not finite");
  const Eigen::MatrixXd W =
      Eigen::Map<const RowMajorMatrixD>(weights.data(), n_bar, n_tilde);  // W(i, k)
  return pivoted_expansion(W);
}

KroneckerWeightExpansion kronecker_weight_expansion(const Eigen::VectorXd& weights,
                                                    const std::vector<Eigen::Index>& sizes,
                                                    int threads) {
  DWPLAN_REQUIRE(sizes.size() == 2 || sizes.size() == 3,
                 "kronecker_weight_expansion: " << sizes.size() << " sizes, must be 2 or 3");
  DWPLAN_REQUIRE(threads >= 0,
                 "kronecker_weight_expansion: threads = " << threads << " must be >= 0");
  Eigen::Index rest = 1;
  for (std::size_t f = 0; f < sizes.size(); ++f) {
    DWPLAN_REQUIRE(sizes[f] >= 1, "kronecker_weight_expansion: size " << f << " = " << sizes[f]
                                                                      << " must be >= 1");
    if (f > 0) rest *= sizes[f];
  }
  KroneckerWeightExpansion out;
  out.sizes = sizes;
  if (sizes.size() == 3 && rest > sizes[0]) {
    DWPLAN_REQUIRE(weights.size() == sizes[0] * rest,
                   "kronecker_weight_expansion: " << weights.size() << " weights for " << sizes[0]
                                                  << " x " << rest << " states");
    DWPLAN_REQUIRE(weights.allFinite(), "kronecker_weight_expansion: the weights are not finite");
    out.outer = wide_expansion(weights, sizes[0], rest);
  } else {
    out.outer = separable_expansion(weights, sizes[0], rest);
  }
  if (sizes.size() == 3) {
    const std::int64_t r = out.outer.alpha.cols();
    out.inner.resize(static_cast<std::size_t>(r));
    for_chunks(r, threads, [&](std::int64_t b, std::int64_t e) {
      for (std::int64_t t = b; t < e; ++t)
        out.inner[static_cast<std::size_t>(t)] =
            separable_expansion(out.outer.beta.col(t), sizes[1], sizes[2]);
    });
  }
  return out;
}

Eigen::MatrixXd kronecker_compressed_matrix(const std::vector<SubspaceBasis>& subspaces,
                                            const Eigen::VectorXd& weights, int threads) {
  check_subspaces("kronecker_compressed_matrix", subspaces, &weights);
  DWPLAN_REQUIRE(threads >= 0,
                 "kronecker_compressed_matrix: threads = " << threads << " must be >= 0");
  std::vector<Eigen::Index> sizes;
  for (const SubspaceBasis& s : subspaces) sizes.push_back(s.P->rows());
  return kronecker_compressed_matrix(subspaces, kronecker_weight_expansion(weights, sizes, threads),
                                     threads);
}

Eigen::MatrixXd kronecker_compressed_matrix(const std::vector<SubspaceBasis>& subspaces,
                                            const KroneckerWeightExpansion& expansion,
                                            int threads) {
  const char* what = "kronecker_compressed_matrix";
  check_subspaces(what, subspaces, nullptr);
  DWPLAN_REQUIRE(threads >= 0, what << ": threads = " << threads << " must be >= 0");
  const std::size_t K = subspaces.size();
  std::vector<std::int64_t> n(K), k(K);
  std::int64_t dim = 1;
  for (std::size_t f = 0; f < K; ++f) {
    n[f] = subspaces[f].P->rows();
    k[f] = subspaces[f].phi->cols();
    dim *= k[f];
    DWPLAN_REQUIRE(dim <= kExplicitMax, what << ": M would be at least " << dim << " x " << dim
                                             << ", above the dense limit " << kExplicitMax);
  }
  DWPLAN_REQUIRE(expansion.sizes.size() == K, what << ": the expansion is for "
                                                   << expansion.sizes.size() << " subspaces, not "
                                                   << K);
  for (std::size_t f = 0; f < K; ++f)
    DWPLAN_REQUIRE(expansion.sizes[f] == n[f], what << ": the expansion's size " << f << " is "
                                                    << expansion.sizes[f] << ", the chain has "
                                                    << n[f] << " states");
  const std::int64_t rest = K == 2 ? n[1] : n[1] * n[2];
  check_expansion(what, expansion.outer, n[0], rest);
  const std::int64_t r = expansion.outer.alpha.cols();
  if (K == 2) {
    DWPLAN_REQUIRE(r * std::max(k[0] * k[0], k[1] * k[1]) <= kSliceMax,
                   what << ": the slices need rank * k^2 = "
                        << r * std::max(k[0] * k[0], k[1] * k[1]) << " values, above 2^27");
    return compressed_two(densify(subspaces[0]), densify(subspaces[1]), expansion.outer, threads);
  }
  DWPLAN_REQUIRE(
      static_cast<std::int64_t>(expansion.inner.size()) == r,
      what << ": the expansion has " << expansion.inner.size() << " inner terms for rank " << r);
  const std::int64_t K12 = k[1] * k[2];
  DWPLAN_REQUIRE(r * std::max(k[0] * k[0], K12 * K12) <= kSliceMax,
                 what << ": the slices need rank * k^2 = " << r * std::max(k[0] * k[0], K12 * K12)
                      << " values, above 2^27");
  for (const SeparableExpansion& e : expansion.inner) {
    check_expansion(what, e, n[1], n[2]);
    DWPLAN_REQUIRE(e.alpha.cols() * std::max(k[1] * k[1], k[2] * k[2]) <= kSliceMax,
                   what << ": the inner slices need rank * k^2 = "
                        << e.alpha.cols() * std::max(k[1] * k[1], k[2] * k[2])
                        << " values, above 2^27");
  }
  const DenseSubspace d0 = densify(subspaces[0]), d1 = densify(subspaces[1]),
                      d2 = densify(subspaces[2]);
  // X_t = Φ_0ᵀ diag(α_t) A_0 and N_t = the two-factor M of the weights β_t (one task each).
  const Eigen::MatrixXd X = slice_products(d0, expansion.outer.alpha, threads);
  Eigen::MatrixXd S(r, K12 * K12);
  for_chunks(r, threads, [&](std::int64_t b, std::int64_t e) {
    for (std::int64_t t = b; t < e; ++t) {
      const Eigen::MatrixXd Nt =
          compressed_two(d1, d2, expansion.inner[static_cast<std::size_t>(t)], 1);
      S.row(t) = Eigen::Map<const Eigen::RowVectorXd>(Nt.data(), K12 * K12);
    }
  });
  return kronecker_sum(X, k[0], S, K12, threads);
}

Eigen::MatrixXd kronecker_compressed_matrix(const TransitionMatrix& P_bar,
                                            const SparseMatrixD& phi_bar,
                                            const TransitionMatrix& P_tilde,
                                            const SparseMatrixD& phi_tilde,
                                            const Eigen::VectorXd& weights, int threads) {
  return kronecker_compressed_matrix({{P_bar, phi_bar}, {P_tilde, phi_tilde}}, weights, threads);
}

Eigen::MatrixXd kronecker_compressed_matrix(const TransitionMatrix& P_bar,
                                            const SparseMatrixD& phi_bar,
                                            const TransitionMatrix& P_tilde,
                                            const SparseMatrixD& phi_tilde,
                                            const SeparableExpansion& expansion, int threads) {
  KroneckerWeightExpansion e;
  e.sizes = {P_bar.rows(), P_tilde.rows()};
  e.outer = expansion;
  return kronecker_compressed_matrix({{P_bar, phi_bar}, {P_tilde, phi_tilde}}, e, threads);
}

KroneckerCompressedOperator::KroneckerCompressedOperator(
    const std::vector<SubspaceBasis>& subspaces, Eigen::VectorXd weights, int threads)
    : weights_(std::move(weights)), threads_(threads) {
  check_subspaces("KroneckerCompressedOperator", subspaces, &weights_);
  DWPLAN_REQUIRE(threads >= 0,
                 "KroneckerCompressedOperator: threads = " << threads << " must be >= 0");
  rows_ = 1;
  for (const SubspaceBasis& s : subspaces) {
    const SparseMatrixD P(*s.P);
    in_.push_back(make_factor(SparseMatrixD(P * *s.phi)));
    out_.push_back(make_factor(SparseMatrixD(s.phi->transpose())));
    rows_ *= s.phi->cols();
  }
}

KroneckerCompressedOperator::KroneckerCompressedOperator(const TransitionMatrix& P_bar,
                                                         const SparseMatrixD& phi_bar,
                                                         const TransitionMatrix& P_tilde,
                                                         const SparseMatrixD& phi_tilde,
                                                         Eigen::VectorXd weights, int threads)
    : KroneckerCompressedOperator({{P_bar, phi_bar}, {P_tilde, phi_tilde}}, std::move(weights),
                                  threads) {}

void KroneckerCompressedOperator::perform_op(const double* x, double* y) const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (scratch_.size() != weights_.size()) scratch_.resize(weights_.size());
  kronecker_apply(in_, x, scratch_.data(), threads_);
  scratch_.array() *= weights_.array();
  kronecker_apply(out_, scratch_.data(), y, threads_);
}

void KroneckerPlannerOptions::validate(int levels) const {
  detail::validate_sweep_options(*this, levels, "KroneckerPlannerOptions");
}

PlanResult plan_kronecker(const std::vector<KroneckerSubspace>& subspaces, const Task& task,
                          const KroneckerPlannerOptions& options) {
  const auto t_start = std::chrono::steady_clock::now();
  const std::size_t K = subspaces.size();
  DWPLAN_REQUIRE(K == 2 || K == 3, "plan_kronecker: " << K << " subspaces, must be 2 or 3");
  std::int64_t N = 1;
  int common = 0;
  std::vector<KroneckerFactor> chain;
  std::vector<std::reference_wrapper<const DiffusionWaveletTree>> trees;
  std::vector<Eigen::Index> sizes;
  for (std::size_t f = 0; f < K; ++f) {
    const KroneckerSubspace& s = subspaces[f];
    DWPLAN_REQUIRE(s.P != nullptr && s.tree != nullptr,
                   "plan_kronecker: subspace " << f << " has a null chain or tree");
    DWPLAN_REQUIRE(s.P->rows() == s.P->cols() && s.P->rows() >= 1,
                   "plan_kronecker: subspace " << f << ": P is " << s.P->rows() << " x "
                                               << s.P->cols() << ", must be square and non-empty");
    DWPLAN_REQUIRE(s.tree->states() == s.P->rows(),
                   "plan_kronecker: subspace " << f << ": the tree has " << s.tree->states()
                                               << " states, the chain " << s.P->rows());
    DWPLAN_REQUIRE(N <= (std::int64_t{1} << 40) / s.P->rows(),
                   "plan_kronecker: more than 2^40 states");
    N *= s.P->rows();
    common = f == 0 ? s.tree->levels() : std::min(common, s.tree->levels());
    chain.emplace_back(*s.P);
    trees.emplace_back(*s.tree);
    sizes.push_back(s.P->rows());
  }
  task.validate(N);
  options.validate(common);
  const int l = options.level;
  const int J = options.coarsest < 0 ? common : options.coarsest;
  const Eigen::VectorXd weights = task.weights();
  // The weights' expansion, shared by every explicit level (computed lazily).
  KroneckerWeightExpansion expansion;
  auto level_subspaces = [&](int j) {
    std::vector<SubspaceBasis> out;
    for (std::size_t f = 0; f < K; ++f)
      out.emplace_back(*subspaces[f].P, subspaces[f].tree->scaling_functions(j));
    return out;
  };

  PlanResult result;
  result.level = l;
  result.coarsest = J;
  result.levels.resize(J - l + 1);

  Eigen::VectorXd w_next;  // w_{j+1}
  for (int j = J; j >= l; --j) {
    PlannerLevel& out = result.levels[j - l];
    out.level = j;
    out.dim = 1;
    for (std::size_t f = 0; f < K; ++f) out.dim *= subspaces[f].tree->dim(j);
    // The operator M_j (timed as compress_seconds).
    const auto t_compress = std::chrono::steady_clock::now();
    const bool dense_solve =
        detail::solves_densely(options.solver, options.dense_max_size, out.dim);
    const bool explicit_level = dense_solve || (j >= 1 && out.dim <= options.explicit_max_size);
    Eigen::MatrixXd M;
    std::unique_ptr<LinearOperator> op;
    if (explicit_level) {
      if (j == 0) {
        M = weights.asDiagonal() * Eigen::MatrixXd(kronecker_matrix(chain));
      } else {
        if (expansion.sizes.empty())
          expansion = kronecker_weight_expansion(weights, sizes, options.threads);
        M = kronecker_compressed_matrix(level_subspaces(j), expansion, options.threads);
      }
      out.nnz = out.dim * out.dim;
      if (!dense_solve) op = std::make_unique<DenseOperator>(M);
    } else if (j == 0) {
      op = std::make_unique<KroneckerOperator>(chain, weights, options.threads);
    } else {
      op = std::make_unique<KroneckerCompressedOperator>(level_subspaces(j), weights,
                                                         options.threads);
    }
    out.compress_seconds = detail::seconds_since(t_compress);
    result.compress_seconds += out.compress_seconds;

    Eigen::VectorXd start;
    if (j == J) {
      start = Eigen::VectorXd::Ones(out.dim);
    } else {
      std::vector<KroneckerFactor> change;
      for (std::size_t f = 0; f < K; ++f)
        change.push_back(make_factor(subspaces[f].tree->basis_change(j)));
      start = kronecker_apply(change, w_next, options.threads);
    }
    start = detail::usable_start(std::move(start));
    EigenOptions eo = detail::level_eigen_options(options);
    if (eo.krylov_dimension > out.dim) eo.krylov_dimension = 0;
    eo.start = start;
    const auto t_solve = std::chrono::steady_clock::now();
    EigenResult solved;
    if (dense_solve) {
      out.method = "dense";
      solved = dense_eigen(M, eo);
    } else {
      out.method = to_string(options.solver);
      if (!explicit_level) out.method += "/kronecker";
      solved = detail::solve_level(options.solver, *op, eo);
    }
    result.solve_seconds += detail::seconds_since(t_solve);
    detail::record_level_solve(solved, out, result);
    // At the coarsest level Σ Φ_J w = (⊗ 1ᵀ Φ^(f)_J) w, without unpacking to N values.
    out.w = detail::oriented_level_vector(solved, start, j == J, [&](const Eigen::VectorXd& w) {
      std::vector<KroneckerFactor> sums;
      for (std::size_t f = 0; f < K; ++f) {
        const SparseMatrixD& phi = subspaces[f].tree->scaling_functions(j);
        sums.emplace_back(Eigen::MatrixXd(Eigen::RowVectorXd::Ones(phi.rows()) * phi));
      }
      return kronecker_apply(sums, w, options.threads)[0];
    });
    w_next = out.w;
  }
  detail::summarize_level_statuses(result);

  const auto t_unpack = std::chrono::steady_clock::now();
  const PlannerLevel& finest = result.levels[0];
  result.lambda = finest.lambda;
  Eigen::VectorXd z_raw = kronecker_apply(kronecker_basis(trees, l), finest.w, options.threads);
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

PlanResult plan_kronecker(const TransitionMatrix& P_bar, const DiffusionWaveletTree& tree_bar,
                          const TransitionMatrix& P_tilde, const DiffusionWaveletTree& tree_tilde,
                          const Task& task, const KroneckerPlannerOptions& options) {
  return plan_kronecker({{P_bar, tree_bar}, {P_tilde, tree_tilde}}, task, options);
}

}  // namespace dwplan
