// The localized diffusion wavelet tree (dwplan/tree/localized_tree.hpp): the level loop, the
// accessors and the per-level measurements.
#include "dwplan/tree/localized_tree.hpp"

#include <sys/resource.h>
#include <tbb/task_arena.h>

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <random>

#include "dwplan/error.hpp"
#include "dwplan/kernels/parallel.hpp"
#include "dwplan/tree/tree_io.hpp"
#include "localized_tree_skeleton.hpp"

namespace dwplan {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

double peak_rss_mib() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;  // KiB on Linux
}

/// Support threshold of the summary: states with |φ| ≥ kSupportLevel · max |φ| (issue 13).
constexpr double kSupportLevel = 1e-6;
/// The ID's view of K drops entries below kIdDrop · ε · (column max); see build().
constexpr double kIdDrop = 1e-3;
/// Lanczos steps of the cond(G) estimate above dense_condition_max.
constexpr int kLanczosSteps = 40;

/// Median and 95th percentile of the per-column support of Φ.
void support_figures(const SparseMatrixD& Phi, LocalizedLevelSummary& s) {
  std::vector<std::int64_t> sup(static_cast<std::size_t>(Phi.cols()), 0);
  for (Eigen::Index c = 0; c < Phi.cols(); ++c) {
    double mx = 0;
    for (SparseMatrixD::InnerIterator it(Phi, c); it; ++it) mx = std::max(mx, std::abs(it.value()));
    for (SparseMatrixD::InnerIterator it(Phi, c); it; ++it)
      sup[c] += std::abs(it.value()) >= kSupportLevel * mx ? 1 : 0;
  }
  if (sup.empty()) return;
  auto at = [&](double q) {
    auto k = sup.begin() + static_cast<std::ptrdiff_t>(q * static_cast<double>(sup.size() - 1));
    std::nth_element(sup.begin(), k, sup.end());
    return *k;
  };
  s.support_median = at(0.5);
  s.support_p95 = at(0.95);
}

/// cond(G): all eigenvalues when small; else the extreme Ritz values of a fully
/// re-orthogonalized Lanczos run from a seeded start (λmax under- and λmin over-estimated, so
/// the figure is a lower bound of the true condition number).
double gram_condition(const SparseMatrixD& G, std::int64_t dense_max, bool& dense) {
  const Eigen::Index n = G.rows();
  dense = n <= dense_max;
  if (dense) {
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(Eigen::MatrixXd(G),
                                                            Eigen::EigenvaluesOnly);
    const Eigen::VectorXd& ev = es.eigenvalues();
    return ev[0] > 0 ? ev[n - 1] / ev[0] : std::numeric_limits<double>::infinity();
  }
  const int m = static_cast<int>(std::min<Eigen::Index>(kLanczosSteps, n));
  std::mt19937_64 rng(12345);
  std::normal_distribution<double> gauss;
  Eigen::MatrixXd V(n, m);
  Eigen::VectorXd v(n);
  for (Eigen::Index i = 0; i < n; ++i) v[i] = gauss(rng);
  V.col(0) = v.normalized();
  Eigen::MatrixXd Tm = Eigen::MatrixXd::Zero(m, m);
  int k = 0;
  for (; k < m; ++k) {
    Eigen::VectorXd w = G * V.col(k);
    Tm(k, k) = V.col(k).dot(w);
    for (int pass = 0; pass < 2; ++pass)
      w -= V.leftCols(k + 1) * (V.leftCols(k + 1).transpose() * w);
    const double beta = w.norm();
    if (k + 1 == m || beta < 1e-14) break;
    Tm(k, k + 1) = Tm(k + 1, k) = beta;
    V.col(k + 1) = w / beta;
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(Tm.topLeftCorner(k + 1, k + 1),
                                                          Eigen::EigenvaluesOnly);
  const Eigen::VectorXd& ev = es.eigenvalues();
  return ev[0] > 0 ? ev[ev.size() - 1] / ev[0] : std::numeric_limits<double>::infinity();
}

/// max over seeded probes c of ‖K c − K_S (X c)‖ / ‖K c‖, K_S = K[:, S] (the unnormalized
/// skeleton functions) and X the raw interpolation: Φ_j (R_j − C_j X_j) c = K c − K_S X c.
double span_precision(const SparseMatrixD& K, const detail::Skeleton& sk, int probes, int level) {
  std::mt19937_64 rng(0x5eed0000ULL + static_cast<unsigned>(level));
  std::normal_distribution<double> gauss;
  SparseMatrixD KS(K.rows(), static_cast<Eigen::Index>(sk.columns.size()));
  {
    std::vector<Eigen::Triplet<double>> t;
    for (std::size_t k = 0; k < sk.columns.size(); ++k)
      for (SparseMatrixD::InnerIterator it(K, sk.columns[k]); it; ++it)
        t.emplace_back(it.index(), static_cast<Eigen::Index>(k), it.value());
    KS.setFromTriplets(t.begin(), t.end());
  }
  double worst = 0;
  for (int p = 0; p < probes; ++p) {
    Eigen::VectorXd c(K.cols());
    for (Eigen::Index i = 0; i < c.size(); ++i) c[i] = gauss(rng);
    const Eigen::VectorXd y = K * c;
    const Eigen::VectorXd e = y - KS * (sk.X * c);
    if (y.norm() > 0) worst = std::max(worst, e.norm() / y.norm());
  }
  return worst;
}

SparseMatrixD columns_of(const SparseMatrixD& A, const std::vector<std::int64_t>& cols) {
  SparseMatrixD out(A.rows(), static_cast<Eigen::Index>(cols.size()));
  Eigen::Index nnz = 0;
  for (std::int64_t c : cols) nnz += A.outerIndexPtr()[c + 1] - A.outerIndexPtr()[c];
  out.reserve(nnz);
  for (std::size_t k = 0; k < cols.size(); ++k) {
    out.startVec(static_cast<Eigen::Index>(k));
    for (SparseMatrixD::InnerIterator it(A, cols[k]); it; ++it)
      out.insertBack(it.index(), static_cast<Eigen::Index>(k)) = it.value();
  }
  out.finalize();
  return out;
}

}  // namespace

void LocalizedTreeOptions::validate() const {
  DWPLAN_REQUIRE(std::isfinite(precision) && precision >= 1e-6 && precision <= 0.5,
                 "LocalizedTreeOptions.precision = " << precision << " must be in [1e-6, 0.5]");
  DWPLAN_REQUIRE(max_levels >= 1 && max_levels <= 64,
                 "LocalizedTreeOptions.max_levels = " << max_levels << " must be in [1, 64]");
  DWPLAN_REQUIRE(stop_dim >= 1, "LocalizedTreeOptions.stop_dim = " << stop_dim << " must be >= 1");
  DWPLAN_REQUIRE(std::isfinite(operator_drop) && operator_drop < 1e-1,
                 "LocalizedTreeOptions.operator_drop = "
                     << operator_drop
                     << " must be < 0.1 (negative = the default 1e-2 * precision)");
  DWPLAN_REQUIRE(std::isfinite(basis_drop) && basis_drop <= 1e-3,
                 "LocalizedTreeOptions.basis_drop = "
                     << basis_drop << " must be <= 1e-3 (negative = the default 1e-6 * precision)");
  DWPLAN_REQUIRE(
      identity_ratio > 0 && identity_ratio <= 1,
      "LocalizedTreeOptions.identity_ratio = " << identity_ratio << " must be in (0, 1]");
  DWPLAN_REQUIRE(leaf_size >= 8,
                 "LocalizedTreeOptions.leaf_size = " << leaf_size << " must be >= 8");
  DWPLAN_REQUIRE(merge_candidates >= 1,
                 "LocalizedTreeOptions.merge_candidates = " << merge_candidates << " must be >= 1");
  DWPLAN_REQUIRE(max_stalled_levels >= 1, "LocalizedTreeOptions.max_stalled_levels = "
                                              << max_stalled_levels << " must be >= 1");
  DWPLAN_REQUIRE(precision_probes >= 1,
                 "LocalizedTreeOptions.precision_probes = " << precision_probes << " must be >= 1");
  DWPLAN_REQUIRE(dense_condition_max >= 0, "LocalizedTreeOptions.dense_condition_max = "
                                               << dense_condition_max << " must be >= 0");
  DWPLAN_REQUIRE(threads >= 0, "LocalizedTreeOptions.threads = " << threads << " must be >= 0");
}

LocalizedTree LocalizedTree::build(const TransitionMatrix& P, const LocalizedTreeOptions& options,
                                   const Eigen::MatrixXd* coordinates) {
  options.validate();
  validate_transition_matrix(P);
  const Eigen::Index N = P.rows();
  Eigen::MatrixXd coords;
  if (coordinates) {
    DWPLAN_REQUIRE(coordinates->rows() == N && coordinates->cols() >= 1,
                   "tree coordinates are " << coordinates->rows() << " x " << coordinates->cols()
                                           << ", expected " << N << " x d (d >= 1)");
    DWPLAN_REQUIRE(coordinates->allFinite(), "tree coordinates contain NaN or Inf");
    coords = *coordinates;
  } else {
    coords = Eigen::VectorXd::LinSpaced(N, 0.0, static_cast<double>(N - 1));
  }
  const auto t_build = Clock::now();
  LocalizedTree tree;
  tree.options_ = options;
  tree.fingerprint_ = ::dwplan::chain_fingerprint(P);
  const double drop = options.operator_drop < 0 ? 1e-2 * options.precision : options.operator_drop;
  tree.summary_.threads = kernels::resolve_threads(options.threads);
  tree.summary_.precision = options.precision;
  tree.summary_.operator_drop = drop;
  const double basis_drop = options.basis_drop < 0 ? 1e-6 * options.precision : options.basis_drop;
  tree.summary_.basis_drop = basis_drop;

  tbb::task_arena arena(tree.summary_.threads);
  arena.execute([&] {
    std::vector<std::int64_t> anchors(static_cast<std::size_t>(N));
    for (Eigen::Index i = 0; i < N; ++i) anchors[i] = i;
    SparseMatrixD I(N, N);
    I.setIdentity();
    tree.anchors_.push_back(anchors);
    tree.operators_.push_back(SparseMatrixD(P.transpose()));  // R_0 = T = Pᵀ
    tree.gram_.push_back(I);
    tree.scaling_.push_back(I);
    bool compressed = false;
    int stalled = 0;
    tree.summary_.stop_reason = "max_levels";
    for (int j = 0;; ++j) {
      const auto t_level = Clock::now();
      LocalizedLevelSummary s;
      s.level = j;
      const SparseMatrixD& Phi = tree.scaling_[j];
      const SparseMatrixD& R = tree.operators_[j];
      s.dim = R.rows();
      s.nnz_operator = R.nonZeros();
      s.nnz_gram = tree.gram_[j].nonZeros();
      s.nnz_scaling = Phi.nonZeros();
      support_figures(Phi, s);
      s.gram_condition =
          gram_condition(tree.gram_[j], options.dense_condition_max, s.gram_condition_dense);
      if (s.dim <= options.stop_dim || j == options.max_levels) {
        if (s.dim <= options.stop_dim) tree.summary_.stop_reason = "stop_dim";
        s.seconds = since(t_level);
        s.peak_rss_mib = peak_rss_mib();
        tree.summary_.levels.push_back(s);
        break;
      }
      // Step 1: K_j = Φ_j R_j (unpacked T^{2^j}φ) and its blocked ID.
      auto t0 = Clock::now();
      const SparseMatrixD K = j == 0 ? R : detail::parallel_product(Phi, R);
      const Eigen::VectorXd knorm = detail::column_norms(K);
      detail::SkeletonOptions so;
      so.tolerance = options.precision * knorm.norm() / std::sqrt(static_cast<double>(s.dim));
      so.leaf_size = options.leaf_size;
      so.merge_candidates = options.merge_candidates;
      so.identity_ratio = options.identity_ratio;
      Eigen::MatrixXd ac(s.dim, coords.cols());
      for (Eigen::Index k = 0; k < s.dim; ++k) ac.row(k) = coords.row(anchors[k]);
      // The ID sees K without its tails below kIdDrop·ε (relative to each column's max): they
      // change no column norm by more than ~1e-3 τ but widen the dense blocks.
      detail::Skeleton sk = detail::blocked_interpolative_decomposition(
          detail::drop_relative(K, kIdDrop * options.precision), ac, so);
      s.id_seconds = since(t0);
      s.tolerance = so.tolerance;
      s.leaf_blocks = sk.leaf_blocks;
      s.final_blocks = sk.final_blocks;
      DWPLAN_DEMAND(!sk.columns.empty(), "level " << j << " kept no function");
      // The composed interpolation coefficients decay away from each column's anchor: drop them
      // like the operator's (before the span-precision check, so it measures the dropped X).
      sk.X = detail::drop_relative(sk.X, drop);
      // A level that keeps ≥ identity_ratio of its functions is not compressed: V_{j+1} = V_j
      // exactly (C_j = X_j = I, no wavelets, R_{j+1} = R_j²), as the orthonormal tree does.
      if (static_cast<double>(sk.columns.size()) >=
          options.identity_ratio * static_cast<double>(s.dim)) {
        sk.columns.resize(static_cast<std::size_t>(s.dim));
        for (std::int64_t k = 0; k < s.dim; ++k) sk.columns[k] = k;
        sk.X = SparseMatrixD(s.dim, s.dim);
        sk.X.setIdentity();
        s.identity_basis = true;
      }
      const std::int64_t next = static_cast<std::int64_t>(sk.columns.size());
      if (next < s.dim) {
        compressed = true;
        stalled = 0;
      } else if (compressed && ++stalled >= options.max_stalled_levels) {
        tree.summary_.stop_reason = "stalled";
        s.seconds = since(t_level);
        s.peak_rss_mib = peak_rss_mib();
        tree.summary_.levels.push_back(s);
        break;
      }
      t0 = Clock::now();
      s.span_precision =
          s.identity_basis ? 0.0 : span_precision(K, sk, options.precision_probes, j);
      s.check_seconds = since(t0);

      // Step 2: C_j = R_j[:, S] D (unit-norm new functions), X_j = D⁻¹ X.
      t0 = Clock::now();
      Eigen::VectorXd d(next);
      for (std::int64_t k = 0; k < next; ++k) d[k] = 1.0 / knorm[sk.columns[k]];
      SparseMatrixD C =
          s.identity_basis ? sk.X : SparseMatrixD(columns_of(R, sk.columns) * d.asDiagonal());
      SparseMatrixD X =
          s.identity_basis ? sk.X : SparseMatrixD(d.cwiseInverse().asDiagonal() * sk.X);
      // With C = X = I: R_{j+1} = R_j² (C_j carries no factor of R_j), G_{j+1} = G_j, Φ_{j+1} =
      // Φ_j. Step 3: R_{j+1} = X_j R_j C_j (dropped), G_{j+1} = C_jᵀ G_j C_j, Φ_{j+1} = Φ_j C_j.
      SparseMatrixD RC = detail::parallel_product(R, C);
      SparseMatrixD Rn = detail::drop_relative(
          s.identity_basis ? detail::parallel_product(R, R) : detail::parallel_product(X, RC),
          drop);
      SparseMatrixD GC = detail::parallel_product(tree.gram_[j], C);
      SparseMatrixD Ct = C.transpose();
      SparseMatrixD Gn = detail::parallel_product(Ct, GC);
      SparseMatrixD Phin = detail::drop_relative(detail::parallel_product(Phi, C), basis_drop);
      s.product_seconds = since(t0);
      // Step 4: the wavelets are the functions whose anchors are dropped.
      std::vector<std::int64_t> wav, nanchors;
      std::size_t p = 0;
      for (std::int64_t k = 0; k < s.dim; ++k) {
        if (p < sk.columns.size() && sk.columns[p] == k) {
          nanchors.push_back(anchors[k]);
          ++p;
        } else {
          wav.push_back(k);
        }
      }
      s.next_dim = next;
      s.wavelet_dim = static_cast<std::int64_t>(wav.size());
      s.nnz_basis_change = C.nonZeros();
      s.nnz_interpolation = X.nonZeros();
      s.seconds = since(t_level);
      s.peak_rss_mib = peak_rss_mib();
      tree.summary_.levels.push_back(s);
      tree.basis_change_.push_back(std::move(C));
      tree.interpolation_.push_back(std::move(X));
      tree.wavelet_indices_.push_back(std::move(wav));
      tree.operators_.push_back(std::move(Rn));
      tree.gram_.push_back(std::move(Gn));
      tree.scaling_.push_back(std::move(Phin));
      anchors = std::move(nanchors);
      tree.anchors_.push_back(anchors);
    }
  });
  for (const LocalizedLevelSummary& l : tree.summary_.levels) {
    tree.summary_.max_span_precision = std::max(tree.summary_.max_span_precision, l.span_precision);
    tree.summary_.max_gram_condition = std::max(tree.summary_.max_gram_condition, l.gram_condition);
  }
  tree.summary_.seconds = since(t_build);
  return tree;
}

void LocalizedTree::check_level(int j, bool allow_last, const char* what) const {
  const int top = allow_last ? levels() : levels() - 1;
  DWPLAN_REQUIRE(j >= 0 && j <= top,
                 "LocalizedTree::" << what << "(" << j << "): level must be in [0, " << top << "]");
}

std::int64_t LocalizedTree::dim(int j) const {
  check_level(j, true, "dim");
  return operators_[j].rows();
}
const std::vector<std::int64_t>& LocalizedTree::anchors(int j) const {
  check_level(j, true, "anchors");
  return anchors_[j];
}
const SparseMatrixD& LocalizedTree::basis_change(int j) const {
  check_level(j, false, "basis_change");
  return basis_change_[j];
}
const SparseMatrixD& LocalizedTree::interpolation(int j) const {
  check_level(j, false, "interpolation");
  return interpolation_[j];
}
const SparseMatrixD& LocalizedTree::operator_at(int j) const {
  check_level(j, true, "operator_at");
  return operators_[j];
}
const SparseMatrixD& LocalizedTree::gram(int j) const {
  check_level(j, true, "gram");
  return gram_[j];
}
const SparseMatrixD& LocalizedTree::scaling_functions(int j) const {
  check_level(j, true, "scaling_functions");
  return scaling_[j];
}
const std::vector<std::int64_t>& LocalizedTree::wavelet_indices(int j) const {
  check_level(j, false, "wavelet_indices");
  return wavelet_indices_[j];
}
SparseMatrixD LocalizedTree::wavelet_functions(int j) const {
  check_level(j, false, "wavelet_functions");
  return columns_of(scaling_[j], wavelet_indices_[j]);
}

}  // namespace dwplan
