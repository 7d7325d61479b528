// The diffusion wavelet tree (paper Algorithm 1); see dwplan/tree/diffusion_wavelet_tree.hpp.
#include "dwplan/tree/diffusion_wavelet_tree.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "dwplan/error.hpp"
#include "dwplan/kernels/parallel.hpp"
#include "dwplan/kernels/singular_value_count.hpp"
#include "dwplan/tree/tree_io.hpp"

namespace dwplan {
namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

/// Entries of unpacked bases below this (relative to unit-norm columns) are round-off.
constexpr double kUnpackedDrop = 1e-15;

double max_abs(const SparseMatrixD& A) {
  double m = 0;
  for (Eigen::Index k = 0; k < A.nonZeros(); ++k) m = std::max(m, std::abs(A.valuePtr()[k]));
  return m;
}

}  // namespace

void TreeOptions::validate() const {
  DWPLAN_REQUIRE(std::isfinite(precision) && precision >= 1e-12 && precision <= 0.5,
                 "TreeOptions.precision = " << precision << " must be in [1e-12, 0.5]");
  DWPLAN_REQUIRE(max_levels >= 1 && max_levels <= 64,
                 "TreeOptions.max_levels = " << max_levels << " must be in [1, 64]");
  DWPLAN_REQUIRE(stop_dim >= 1, "TreeOptions.stop_dim = " << stop_dim << " must be >= 1");
  DWPLAN_REQUIRE(threads >= 0, "TreeOptions.threads = " << threads << " must be >= 0");
  DWPLAN_REQUIRE(
      std::isfinite(drop_threshold) && drop_threshold < 1e-2,
      "TreeOptions.drop_threshold = " << drop_threshold << " must be < 1e-2 (negative = default)");
  DWPLAN_REQUIRE(block_size >= 16, "TreeOptions.block_size = " << block_size << " must be >= 16");
  DWPLAN_REQUIRE(
      identity_rank_ratio > 0 && identity_rank_ratio <= 1,
      "TreeOptions.identity_rank_ratio = " << identity_rank_ratio << " must be in (0, 1]");
}

std::int64_t DiffusionWaveletTree::dim(int j) const {
  DWPLAN_REQUIRE(j >= 0 && j < static_cast<int>(dims_.size()),
                 "tree level j = " << j << " out of range [0, " << levels() << "]");
  return dims_[j];
}

const SparseMatrixD& DiffusionWaveletTree::basis_change(int j) const {
  DWPLAN_REQUIRE(j >= 0 && j < levels(),
                 "basis_change(j): j = " << j << " out of range [0, " << levels() << ")");
  return basis_change_[j];
}

const SparseMatrixD& DiffusionWaveletTree::wavelets(int j) const {
  DWPLAN_REQUIRE(j >= 0 && j < levels(),
                 "wavelets(j): j = " << j << " out of range [0, " << levels() << ")");
  return wavelets_[j];
}

const SparseMatrixD& DiffusionWaveletTree::operator_at(int j) const {
  DWPLAN_REQUIRE(j >= 0 && j <= levels(),
                 "operator_at(j): j = " << j << " out of range [0, " << levels() << "]");
  return operators_[j];
}

const SparseMatrixD& DiffusionWaveletTree::scaling_functions(int j) const {
  DWPLAN_REQUIRE(j >= 0 && j <= levels(),
                 "scaling_functions(j): j = " << j << " out of range [0, " << levels() << "]");
  return scaling_[j];
}

SparseMatrixD DiffusionWaveletTree::wavelet_functions(int j) const {
  DWPLAN_REQUIRE(j >= 0 && j < levels(),
                 "wavelet_functions(j): j = " << j << " out of range [0, " << levels() << ")");
  return kernels::parallel_product(scaling_[j], wavelets_[j], options_.threads, kUnpackedDrop);
}

const std::vector<std::int64_t>& DiffusionWaveletTree::pivots(int j) const {
  DWPLAN_REQUIRE(j >= 0 && j < levels(),
                 "pivots(j): j = " << j << " out of range [0, " << levels() << ")");
  return pivots_[j];
}

DiffusionWaveletTree DiffusionWaveletTree::build(const TransitionMatrix& P,
                                                 const TreeOptions& options,
                                                 const Eigen::MatrixXd* coordinates) {
  options.validate();
  validate_transition_matrix(P);
  const auto t_build = Clock::now();
  const std::int64_t N = P.rows();
  const int threads = kernels::resolve_threads(options.threads);
  const double drop =
      options.drop_threshold < 0 ? 1e-3 * options.precision : options.drop_threshold;

  DiffusionWaveletTree tree;
  tree.options_ = options;
  tree.fingerprint_ = ::dwplan::chain_fingerprint(P);
  tree.summary_.engine = kernels::to_string(options.engine);
  tree.summary_.threads = threads;
  tree.summary_.precision = options.precision;
  tree.summary_.drop_threshold = drop;

  SparseMatrixD T0 = P.transpose();
  T0.makeCompressed();
  Eigen::MatrixXd X;
  if (coordinates != nullptr) {
    DWPLAN_REQUIRE(coordinates->rows() == N && coordinates->cols() >= 1,
                   "tree coordinates are " << coordinates->rows() << " x " << coordinates->cols()
                                           << ", expected " << N << " x d (one row per state)");
    DWPLAN_REQUIRE(coordinates->allFinite(), "tree coordinates contain NaN or Inf");
    X = *coordinates;
  } else {
    const std::vector<std::int64_t> pos = kernels::reverse_cuthill_mckee_positions(T0);
    X.resize(N, 1);
    for (std::int64_t i = 0; i < N; ++i) X(i, 0) = static_cast<double>(pos[i]);
  }
  SparseMatrixD I(N, N);
  I.setIdentity();
  tree.dims_.push_back(N);
  tree.operators_.push_back(std::move(T0));
  tree.scaling_.push_back(std::move(I));

  tree.summary_.stop_reason = "max_levels";
  std::vector<TreeLevelSummary>& levels = tree.summary_.levels;
  for (int j = 0; j < options.max_levels; ++j) {
    const std::int64_t nj = tree.dims_[j];
    if (nj <= options.stop_dim) {
      tree.summary_.stop_reason = "stop_dim";
      break;
    }
    const auto t_level = Clock::now();
    const SparseMatrixD& Tj = tree.operators_[j];
    TreeLevelSummary s;
    s.level = j;
    s.dim = nj;
    s.nnz_operator = Tj.nonZeros();
    s.nnz_scaling = tree.scaling_[j].nonZeros();
    s.tolerance = options.precision * Tj.norm() / std::sqrt(static_cast<double>(nj));

    // Algorithm 1, line 2: [Φ_{j+1}]_{Φ_j} ← SparseQR(T_j, ε), unless a count of T_j's singular
    // values ≥ τ_j shows that the level would not compress (then the QR's result would be
    // replaced by the identity below anyway).
    auto t0 = Clock::now();
    const auto identity_rank =
        static_cast<std::int64_t>(std::ceil(options.identity_rank_ratio * static_cast<double>(nj)));
    if (options.count_rank_first)
      s.rank_count = kernels::count_singular_values_at_least(Tj, s.tolerance);
    const bool counted_uncompressed = s.rank_count >= identity_rank;
    kernels::SparseQrOptions qo;
    qo.engine = options.engine;
    qo.tolerance = s.tolerance;
    qo.drop_threshold = drop;
    qo.block_size = options.block_size;
    qo.threads = options.threads;
    // The identity replaces any result of rank ≥ ratio·|X_j|, so the QR may stop once it has
    // found that many directions (saves most of the work at the near-full-rank fine levels).
    qo.stop_rank = identity_rank;
    kernels::SparseQrResult qr;
    if (counted_uncompressed)
      qr.stopped = true;
    else
      qr = kernels::blocked_sparse_qr(Tj, X, qo);
    if (qr.stopped ||
        static_cast<double>(qr.Q.cols()) >= options.identity_rank_ratio * static_cast<double>(nj)) {
      // (Almost) no compression at this level: keep V_{j+1} = V_j with the identity, the most
      // local orthonormal basis (exact; avoids the Gram–Schmidt fill of a near-full-rank T_j).
      qr.Q.resize(nj, nj);
      qr.Q.setIdentity();
      qr.pivots.resize(nj);
      for (std::int64_t i = 0; i < nj; ++i) qr.pivots[i] = i;
      s.identity_basis = true;
    }
    s.qr_seconds = seconds_since(t0);
    SparseMatrixD& B = qr.Q;
    s.next_dim = B.cols();
    s.wavelet_dim = nj - s.next_dim;
    s.nnz_basis_change = B.nonZeros();
    s.blocks = qr.blocks;
    s.separator_columns = qr.separator_columns;
    DWPLAN_DEMAND(s.next_dim >= 1 && s.next_dim <= nj,
                  "level " << j << ": QR returned " << s.next_dim << " columns for " << nj);

    // Line 3: T_{j+1} = [Φ_{j+1}]ᵀ T_j² [Φ_{j+1}], entries below drop·max|T_{j+1}| dropped.
    t0 = Clock::now();
    const SparseMatrixD TB = kernels::parallel_product(Tj, B, options.threads);
    const SparseMatrixD TTB = kernels::parallel_product(Tj, TB, options.threads);
    const SparseMatrixD Bt = B.transpose();
    SparseMatrixD Tn = kernels::parallel_product(Bt, TTB, options.threads);
    const double cut = drop * max_abs(Tn);
    if (cut > 0) Tn.prune([&](Eigen::Index, Eigen::Index, double v) { return std::abs(v) >= cut; });
    Tn.makeCompressed();
    // Two stopping rules beyond Algorithm 1's (J, StopFcns), checked before level j+1 is kept
    // (see TreeSummary::stop_reason):
    //  - "operator_growth": exact compressed powers obey ‖Φᵀ T^k Φ‖_F ≤ sqrt(rank) ‖T^k‖_2 ≤
    //    sqrt(|X_{j+1}| |X|) (T = Pᵀ: ‖T^k‖_1 = 1, ‖T^k‖_∞ ≤ |X|). Beyond it the per-level
    //    compression error has been amplified by the squarings (a compressed eigenvalue a little
    //    above 1 grows like (1 + δ)^{2^j}), and every deeper level would be meaningless.
    //  - "stationary": no compression at this level and T_j² = T_j to precision: T_j is (to ε) a
    //    projection on its invariant space (e.g. one function per closed class of the chain), so
    //    every deeper level would repeat this one while its rounding errors grow.
    const double next_norm = Tn.norm();
    const double growth_bound =
        std::sqrt(static_cast<double>(s.next_dim) * static_cast<double>(N)) * (1 + 1e-6);
    if (!std::isfinite(next_norm) || next_norm > growth_bound) {
      tree.summary_.stop_reason = "operator_growth";
      break;
    }
    if (s.identity_basis && j >= 1 &&
        SparseMatrixD(Tn - Tj).norm() <= options.precision * Tj.norm()) {
      tree.summary_.stop_reason = "stationary";
      break;
    }
    SparseMatrixD Phi =
        kernels::parallel_product(tree.scaling_[j], B, options.threads, kUnpackedDrop);
    s.operator_seconds = seconds_since(t0);

    // Guarantees, measured.
    t0 = Clock::now();
    s.precision = kernels::span_error(Tj, B, options.threads);
    s.orthonormality_error = kernels::orthonormality_error(B, options.threads);
    s.check_seconds = seconds_since(t0);

    // Coordinates of the new basis functions: centroids Σ_k q_k² x_k (columns have unit norm).
    Eigen::MatrixXd Xn = Eigen::MatrixXd::Zero(B.cols(), X.cols());
    for (Eigen::Index c = 0; c < B.cols(); ++c) {
      double w = 0;
      for (SparseMatrixD::InnerIterator it(B, c); it; ++it) {
        Xn.row(c) += it.value() * it.value() * X.row(it.index());
        w += it.value() * it.value();
      }
      if (w > 0) Xn.row(c) /= w;
    }
    X = std::move(Xn);

    s.seconds = seconds_since(t_level);
    levels.push_back(s);
    tree.dims_.push_back(B.cols());
    tree.pivots_.push_back(std::move(qr.pivots));
    tree.basis_change_.push_back(std::move(B));
    tree.operators_.push_back(std::move(Tn));
    tree.scaling_.push_back(std::move(Phi));
  }
  const int J = tree.levels();
  if (tree.summary_.stop_reason == "max_levels" && tree.dims_.back() <= options.stop_dim)
    tree.summary_.stop_reason = "stop_dim";

  // Line 4: wavelets, all levels in parallel (each level is independent given [Φ_{j+1}]_{Φ_j}).
  tree.wavelets_.resize(J);
  kernels::parallel_for_chunks(J, 1, options.threads, [&](std::int64_t b, std::int64_t e) {
    for (std::int64_t j = b; j < e; ++j) {
      const auto t0 = Clock::now();
      if (options.compute_wavelets)
        tree.wavelets_[j] = kernels::orthogonal_complement(tree.basis_change_[j]);
      else
        tree.wavelets_[j] = SparseMatrixD(tree.dims_[j], 0);
      levels[j].wavelet_seconds = seconds_since(t0);
    }
  });
  for (int j = 0; j < J; ++j) {
    TreeLevelSummary& s = levels[j];
    const auto t0 = Clock::now();
    s.nnz_wavelets = tree.wavelets_[j].nonZeros();
    if (options.compute_wavelets) {
      s.wavelet_orthonormality_error = kernels::orthonormality_error(tree.wavelets_[j], threads);
      s.wavelet_scaling_error =
          kernels::max_abs_cross(tree.wavelets_[j], tree.basis_change_[j], threads);
    }
    s.scaling_orthonormality_error =
        j == 0 ? 0.0 : kernels::orthonormality_error(tree.scaling_[j], threads);
    s.check_seconds += seconds_since(t0);
    s.seconds += s.wavelet_seconds;
  }
  // Level J entry (no basis change below it).
  TreeLevelSummary last;
  last.level = J;
  last.dim = tree.dims_[J];
  last.nnz_operator = tree.operators_[J].nonZeros();
  last.nnz_scaling = tree.scaling_[J].nonZeros();
  last.scaling_orthonormality_error =
      J == 0 ? 0.0 : kernels::orthonormality_error(tree.scaling_[J], threads);
  levels.push_back(last);

  TreeSummary& sum = tree.summary_;
  for (const TreeLevelSummary& s : levels) {
    sum.max_precision_error = std::max(sum.max_precision_error, s.precision);
    sum.max_orthonormality_error = std::max(
        {sum.max_orthonormality_error, s.orthonormality_error, s.scaling_orthonormality_error,
         s.wavelet_orthonormality_error, s.wavelet_scaling_error});
    sum.total_nnz += s.nnz_basis_change + s.nnz_wavelets + s.nnz_operator;
  }
  sum.seconds = seconds_since(t_build);
  return tree;
}

}  // namespace dwplan
