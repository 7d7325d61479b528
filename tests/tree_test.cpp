// Tests of the diffusion wavelet tree (Algorithm 1), its blocked sparse QR engines, save/load.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <Eigen/SparseCore>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <iterator>
#include <limits>
#include <random>
#include <string>

#include "dwplan/error.hpp"
#include "dwplan/kernels/singular_value_count.hpp"
#include "dwplan/kernels/sparse_qr.hpp"
#include "dwplan/tree/diffusion_wavelet_tree.hpp"
#include "dwplan/tree/tree_io.hpp"

namespace dwplan {
namespace {

using kernels::QrEngineKind;

constexpr double kOrthoTol = 1e-10;  // issue 3: ‖ΦᵀΦ − I‖_max ≤ 1e-10

/// Gaussian random walk on the given states: P_nm ∝ exp(−|x_n − x_m|²/(2σ²)) for |x_n − x_m| ≤ 3σ.
TransitionMatrix gaussian_chain(const Eigen::MatrixXd& X, double sigma) {
  const Eigen::Index N = X.rows();
  std::vector<Eigen::Triplet<double>> trip;
  for (Eigen::Index n = 0; n < N; ++n) {
    double sum = 0;
    std::vector<std::pair<Eigen::Index, double>> row;
    for (Eigen::Index m = 0; m < N; ++m) {
      const double d2 = (X.row(n) - X.row(m)).squaredNorm();
      if (d2 > 9 * sigma * sigma) continue;
      const double w = std::exp(-d2 / (2 * sigma * sigma));
      row.emplace_back(m, w);
      sum += w;
    }
    for (auto& [m, w] : row) trip.emplace_back(n, m, w / sum);
  }
  TransitionMatrix P(N, N);
  P.setFromTriplets(trip.begin(), trip.end());
  P.makeCompressed();
  return P;
}

Eigen::MatrixXd grid_1d(int n, double length) {
  Eigen::MatrixXd X(n, 1);
  for (int i = 0; i < n; ++i) X(i, 0) = length * i / (n - 1);
  return X;
}

Eigen::MatrixXd grid_2d(int n, double length) {
  Eigen::MatrixXd X(n * n, 2);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) X.row(i * n + j) << length * i / (n - 1), length * j / (n - 1);
  return X;
}

/// Checks every per-level guarantee of the tree, with the span bound `span_factor`·ε.
void expect_tree_guarantees(const DiffusionWaveletTree& tree, double span_factor) {
  const double eps = tree.options().precision;
  ASSERT_GE(tree.levels(), 1);
  for (int j = 0; j < tree.levels(); ++j) {
    SCOPED_TRACE("level " + std::to_string(j));
    const SparseMatrixD& B = tree.basis_change(j);
    const SparseMatrixD& W = tree.wavelets(j);
    EXPECT_EQ(B.rows(), tree.dim(j));
    EXPECT_EQ(B.cols(), tree.dim(j + 1));
    EXPECT_LE(tree.dim(j + 1), tree.dim(j));             // dimensions non-increasing
    EXPECT_EQ(tree.dim(j), tree.dim(j + 1) + W.cols());  // dim V_j = dim V_{j+1} + dim W_j
    EXPECT_LE(kernels::orthonormality_error(B), kOrthoTol);
    if (W.cols() > 0) {
      EXPECT_LE(kernels::orthonormality_error(W), kOrthoTol);
      EXPECT_LE(kernels::max_abs_cross(W, B), kOrthoTol);
    }
    EXPECT_LE(kernels::orthonormality_error(tree.scaling_functions(j + 1)), kOrthoTol);
    const double prec = kernels::span_error(tree.operator_at(j), B);
    EXPECT_LE(prec, span_factor * eps);
    EXPECT_DOUBLE_EQ(prec, tree.summary().levels[j].precision);
    EXPECT_EQ(tree.operator_at(j + 1).rows(), tree.dim(j + 1));
    EXPECT_EQ(tree.scaling_functions(j + 1).rows(), tree.dim(0));
  }
  EXPECT_EQ(static_cast<int>(tree.summary().levels.size()), tree.levels() + 1);
}

bool same(const SparseMatrixD& A, const SparseMatrixD& B) {
  if (A.rows() != B.rows() || A.cols() != B.cols() || A.nonZeros() != B.nonZeros()) return false;
  SparseMatrixD a = A, b = B;
  a.makeCompressed();
  b.makeCompressed();
  for (Eigen::Index k = 0; k <= a.cols(); ++k)
    if (a.outerIndexPtr()[k] != b.outerIndexPtr()[k]) return false;
  for (Eigen::Index k = 0; k < a.nonZeros(); ++k)
    if (a.innerIndexPtr()[k] != b.innerIndexPtr()[k] || a.valuePtr()[k] != b.valuePtr()[k])
      return false;
  return true;
}

void expect_identical_trees(const DiffusionWaveletTree& a, const DiffusionWaveletTree& b) {
  ASSERT_EQ(a.levels(), b.levels());
  for (int j = 0; j <= a.levels(); ++j) {
    SCOPED_TRACE("level " + std::to_string(j));
    EXPECT_EQ(a.dim(j), b.dim(j));
    EXPECT_TRUE(same(a.operator_at(j), b.operator_at(j)));
    EXPECT_TRUE(same(a.scaling_functions(j), b.scaling_functions(j)));
    if (j < a.levels()) {
      EXPECT_TRUE(same(a.basis_change(j), b.basis_change(j)));
      EXPECT_TRUE(same(a.wavelets(j), b.wavelets(j)));
      EXPECT_EQ(a.pivots(j), b.pivots(j));
    }
  }
}

TEST(DiffusionWaveletTree, GuaranteesOnGaussianWalk1D) {
  const Eigen::MatrixXd X = grid_1d(300, 6.0);
  const TransitionMatrix P = gaussian_chain(X, 0.1);
  TreeOptions opt;
  opt.block_size = 32;           // many blocks and separators even on a small chain
  opt.count_rank_first = false;  // level 0 (full rank) runs the blocked QR too
  const DiffusionWaveletTree tree = DiffusionWaveletTree::build(P, opt, &X);
  expect_tree_guarantees(tree, 1.1);
  EXPECT_EQ(tree.summary().stop_reason, "stop_dim");
  EXPECT_EQ(tree.dim(tree.levels()), 1);
  EXPECT_GT(tree.summary().levels[0].separator_columns, 0);
  EXPECT_GT(tree.summary().levels[0].blocks, 4);
}

TEST(DiffusionWaveletTree, GuaranteesOnGaussianWalk2DBothEngines) {
  const Eigen::MatrixXd X = grid_2d(16, 1.6);
  const TransitionMatrix P = gaussian_chain(X, 0.1);
  for (QrEngineKind engine : {QrEngineKind::kGramSchmidt, QrEngineKind::kSpqr}) {
    SCOPED_TRACE(kernels::to_string(engine));
    TreeOptions opt;
    opt.engine = engine;
    opt.block_size = 64;
    opt.precision = 1e-5;
    const DiffusionWaveletTree tree = DiffusionWaveletTree::build(P, opt, &X);
    // SPQR's rank detection (Heath) drops a column whose norm is ≤ τ at its elimination step;
    // the dropped parts add up, so its documented bound is looser.
    expect_tree_guarantees(tree, engine == QrEngineKind::kGramSchmidt ? 1.1 : 10.0);
    EXPECT_EQ(tree.summary().engine, kernels::to_string(engine));
  }
}

TEST(DiffusionWaveletTree, WithoutCoordinatesUsesGraphOrder) {
  const Eigen::MatrixXd X = grid_2d(16, 1.5);
  const TransitionMatrix P = gaussian_chain(X, 0.1);
  TreeOptions opt;
  opt.block_size = 32;
  const DiffusionWaveletTree tree = DiffusionWaveletTree::build(P, opt, nullptr);
  expect_tree_guarantees(tree, 1.1);
}

TEST(DiffusionWaveletTree, OneAndTwoThreadsIdentical) {
  const Eigen::MatrixXd X = grid_2d(14, 1.4);
  const TransitionMatrix P = gaussian_chain(X, 0.1);
  for (QrEngineKind engine : {QrEngineKind::kGramSchmidt, QrEngineKind::kSpqr}) {
    SCOPED_TRACE(kernels::to_string(engine));
    TreeOptions opt;
    opt.engine = engine;
    opt.block_size = 32;
    opt.threads = 1;
    const DiffusionWaveletTree t1 = DiffusionWaveletTree::build(P, opt, &X);
    opt.threads = 2;
    const DiffusionWaveletTree t2 = DiffusionWaveletTree::build(P, opt, &X);
    expect_identical_trees(t1, t2);
  }
}

TEST(DiffusionWaveletTree, StopsAtMaxLevelsAndStopDim) {
  const Eigen::MatrixXd X = grid_1d(120, 3.0);
  const TransitionMatrix P = gaussian_chain(X, 0.1);
  TreeOptions opt;
  opt.max_levels = 2;
  const DiffusionWaveletTree a = DiffusionWaveletTree::build(P, opt, &X);
  EXPECT_EQ(a.levels(), 2);
  EXPECT_EQ(a.summary().stop_reason, "max_levels");
  opt.max_levels = 40;
  opt.stop_dim = 10;
  const DiffusionWaveletTree b = DiffusionWaveletTree::build(P, opt, &X);
  EXPECT_LE(b.dim(b.levels()), 10);
  EXPECT_GT(b.dim(b.levels() - 1), 10);
  EXPECT_EQ(b.summary().stop_reason, "stop_dim");
}

// Chains with several closed classes: T^{2^j} tends to a rank-(number of classes) operator, and
// the compressed powers must neither collapse below that rank nor grow without bound.
TransitionMatrix rewire(const TransitionMatrix& P,
                        const std::function<bool(Eigen::Index, Eigen::Index)>& keep,
                        const std::vector<Eigen::Index>& absorbing) {
  std::vector<Eigen::Triplet<double>> trip;
  for (Eigen::Index n = 0; n < P.rows(); ++n) {
    if (std::find(absorbing.begin(), absorbing.end(), n) != absorbing.end()) {
      trip.emplace_back(n, n, 1.0);
      continue;
    }
    double sum = 0;
    for (TransitionMatrix::InnerIterator it(P, n); it; ++it)
      if (keep(n, it.col())) sum += it.value();
    for (TransitionMatrix::InnerIterator it(P, n); it; ++it)
      if (keep(n, it.col())) trip.emplace_back(n, it.col(), it.value() / sum);
  }
  TransitionMatrix Q(P.rows(), P.cols());
  Q.setFromTriplets(trip.begin(), trip.end());
  Q.makeCompressed();
  return Q;
}

// T^{2^40} = (Pᵀ)^{2^40} by dense squarings (the limit for these small chains).
Eigen::MatrixXd dense_power_limit(const TransitionMatrix& P) {
  Eigen::MatrixXd T = Eigen::MatrixXd(P).transpose();
  for (int k = 0; k < 40; ++k) T = (T * T).eval();
  return T;
}

TEST(DiffusionWaveletTree, ClosedClassesStopStationaryAtOneFunctionPerClass) {
  // Three disconnected walks of 20 states: T^∞ is the projection on the three stationary laws.
  const Eigen::MatrixXd X = grid_1d(60, 59.0);
  const TransitionMatrix P = rewire(
      gaussian_chain(X, 1.5), [](Eigen::Index n, Eigen::Index m) { return n / 20 == m / 20; }, {});
  TreeOptions opt;
  opt.max_levels = 64;
  for (const double eps : {1e-3, 1e-6}) {
    opt.precision = eps;
    const DiffusionWaveletTree tree = DiffusionWaveletTree::build(P, opt, &X);
    EXPECT_EQ(tree.summary().stop_reason, "stationary") << eps;
    const int J = tree.levels();
    EXPECT_EQ(tree.dim(J), 3) << eps;
    // Φ_J spans the range of T^∞ (the three stationary laws), computed by dense squarings.
    const Eigen::MatrixXd phi = Eigen::MatrixXd(tree.scaling_functions(J));
    const Eigen::MatrixXd limit = dense_power_limit(P);
    const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(limit);
    ASSERT_EQ(qr.rank(), 3);
    const Eigen::MatrixXd U = Eigen::MatrixXd(qr.householderQ()).leftCols(3);
    const double outside = (phi - U * (U.transpose() * phi)).norm();
    EXPECT_LT(outside, 10 * eps) << eps;
  }
}

TEST(DiffusionWaveletTree, AbsorbingEndsNeverCollapseOrBlowUp) {
  // A walk whose two end states absorb: T^∞ has rank 2 and ‖T^k‖_2 ≤ sqrt(|X|). The compressed
  // eigenvalues drift above 1 and the squarings amplify it; the tree stops ("operator_growth")
  // instead of keeping levels whose operator norm explodes and whose rank collapses to 1.
  const Eigen::MatrixXd X = grid_1d(60, 59.0);
  const TransitionMatrix P =
      rewire(gaussian_chain(X, 1.5), [](Eigen::Index, Eigen::Index) { return true; }, {0, 59});
  TreeOptions opt;
  opt.max_levels = 64;
  for (const double eps : {1e-2, 1e-3, 1e-4}) {
    opt.precision = eps;
    const DiffusionWaveletTree tree = DiffusionWaveletTree::build(P, opt, &X);
    EXPECT_EQ(tree.summary().stop_reason, "operator_growth") << eps;
    EXPECT_GE(tree.dim(tree.levels()), 2) << eps;
    // The coarsest functions still contain the range of T^∞ (the two absorption laws' span).
    const Eigen::MatrixXd phi = Eigen::MatrixXd(tree.scaling_functions(tree.levels()));
    const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(dense_power_limit(P));
    ASSERT_EQ(qr.rank(), 2);
    const Eigen::MatrixXd U = Eigen::MatrixXd(qr.householderQ()).leftCols(2);
    const Eigen::MatrixXd missed = U - phi * (phi.transpose() * U);
    EXPECT_LT(missed.norm(), 10 * eps) << eps;
    for (int j = 0; j <= tree.levels(); ++j) {
      const double norm = tree.operator_at(j).norm();
      EXPECT_TRUE(std::isfinite(norm)) << eps << " level " << j;
      EXPECT_LE(norm, std::sqrt(static_cast<double>(tree.dim(j)) * 60.0) * (1 + 1e-6))
          << eps << " level " << j;
    }
  }
}

TEST(DiffusionWaveletTree, UnpackedBasesAreProducts) {
  const Eigen::MatrixXd X = grid_1d(150, 4.0);
  const TransitionMatrix P = gaussian_chain(X, 0.1);
  const DiffusionWaveletTree tree = DiffusionWaveletTree::build(P, TreeOptions{}, &X);
  Eigen::MatrixXd Phi = Eigen::MatrixXd::Identity(150, 150);
  for (int j = 0; j < tree.levels(); ++j) {
    Phi = Phi * Eigen::MatrixXd(tree.basis_change(j));
    EXPECT_LE((Phi - Eigen::MatrixXd(tree.scaling_functions(j + 1))).cwiseAbs().maxCoeff(), 1e-13);
    if (tree.wavelets(j).cols() == 0) continue;  // identity level: no wavelets
    const Eigen::MatrixXd Psi =
        Eigen::MatrixXd(tree.scaling_functions(j)) * Eigen::MatrixXd(tree.wavelets(j));
    EXPECT_LE((Psi - Eigen::MatrixXd(tree.wavelet_functions(j))).cwiseAbs().maxCoeff(), 1e-13);
  }
  // T_1 = Qᵀ T² Q (Algorithm 1, line 3), up to the dropped entries.
  const Eigen::MatrixXd T = Eigen::MatrixXd(tree.operator_at(0));
  const Eigen::MatrixXd Q = Eigen::MatrixXd(tree.basis_change(0));
  const Eigen::MatrixXd T1 = Q.transpose() * T * T * Q;
  EXPECT_LE((T1 - Eigen::MatrixXd(tree.operator_at(1))).cwiseAbs().maxCoeff(),
            1e-3 * tree.options().precision * T1.cwiseAbs().maxCoeff() + 1e-15);
}

TEST(DiffusionWaveletTree, RejectsBadInput) {
  const Eigen::MatrixXd X = grid_1d(20, 1.0);
  TransitionMatrix P = gaussian_chain(X, 0.1);
  TreeOptions bad;
  bad.precision = 0;
  EXPECT_THROW(DiffusionWaveletTree::build(P, bad, &X), InputError);
  bad = TreeOptions{};
  bad.block_size = 4;
  EXPECT_THROW(DiffusionWaveletTree::build(P, bad, &X), InputError);
  bad = TreeOptions{};
  bad.max_levels = 0;
  EXPECT_THROW(DiffusionWaveletTree::build(P, bad, &X), InputError);
  const Eigen::MatrixXd wrong = grid_1d(19, 1.0);
  EXPECT_THROW(DiffusionWaveletTree::build(P, TreeOptions{}, &wrong), InputError);
  TransitionMatrix Q = P;
  Q.coeffRef(3, 3) += 0.5;  // row 3 no longer sums to 1
  EXPECT_THROW(DiffusionWaveletTree::build(Q, TreeOptions{}, &X), InputError);
  const DiffusionWaveletTree tree = DiffusionWaveletTree::build(P, TreeOptions{}, &X);
  EXPECT_THROW(tree.basis_change(tree.levels()), InputError);
  EXPECT_THROW(tree.dim(-1), InputError);
  EXPECT_THROW(kernels::qr_engine_from_string("householder"), InputError);
}

// ---- The QR engines against a dense ColPivHouseholderQR reference ---------------------------

/// A sparse m × n matrix of exact rank r: product of sparse random factors (local supports).
SparseMatrixD low_rank_sparse(int m, int n, int r, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  Eigen::MatrixXd B = Eigen::MatrixXd::Zero(m, r), C = Eigen::MatrixXd::Zero(r, n);
  for (int k = 0; k < r; ++k) {
    const int c = k * m / r;
    for (int i = std::max(0, c - 4); i < std::min(m, c + 5); ++i) B(i, k) = u(rng);
  }
  for (int j = 0; j < n; ++j) {
    const int c = j * r / n;
    for (int k = std::max(0, c - 1); k < std::min(r, c + 2); ++k) C(k, j) = u(rng);
  }
  return Eigen::MatrixXd(B * C).sparseView();
}

struct DenseReference {
  Eigen::Index rank;
  Eigen::MatrixXd Q;  // m × rank
};

DenseReference dense_reference(const SparseMatrixD& A, double tol) {
  const Eigen::MatrixXd dense = A;
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(dense);
  // |R_kk| is the remaining norm of the k-th pivot column: the same rule as pivoted GS.
  const Eigen::MatrixXd R = qr.matrixR().triangularView<Eigen::Upper>();
  Eigen::Index rank = 0;
  while (rank < R.cols() && rank < R.rows() && std::abs(R(rank, rank)) >= tol) ++rank;
  Eigen::MatrixXd Q = qr.householderQ() * Eigen::MatrixXd::Identity(A.rows(), rank);
  return {rank, Q};
}

double projector_distance(const Eigen::MatrixXd& Q1, const Eigen::MatrixXd& Q2) {
  return (Q1 * Q1.transpose() - Q2 * Q2.transpose()).cwiseAbs().maxCoeff();
}

TEST(SparseQr, EnginesMatchDenseReferenceOnExactRank) {
  for (unsigned seed : {1u, 2u, 3u}) {
    const SparseMatrixD A = low_rank_sparse(120, 90, 37, seed);
    const double tol = 1e-8 * A.norm() / std::sqrt(90.0);
    const DenseReference ref = dense_reference(A, tol);
    ASSERT_EQ(ref.rank, 37);
    Eigen::MatrixXd coords(90, 1);
    for (int j = 0; j < 90; ++j) coords(j, 0) = j;
    for (QrEngineKind engine : {QrEngineKind::kGramSchmidt, QrEngineKind::kSpqr}) {
      SCOPED_TRACE(kernels::to_string(engine) + " seed " + std::to_string(seed));
      for (std::int64_t block : {16, 1000}) {
        kernels::SparseQrOptions o;
        o.engine = engine;
        o.tolerance = tol;
        o.block_size = block;
        const kernels::SparseQrResult qr = kernels::blocked_sparse_qr(A, coords, o);
        EXPECT_LE(kernels::orthonormality_error(qr.Q), kOrthoTol);
        if (engine == QrEngineKind::kGramSchmidt) {
          // Same rule as the dense pivoted QR: same rank, same subspace.
          EXPECT_EQ(qr.Q.cols(), ref.rank);
          EXPECT_LE(projector_distance(Eigen::MatrixXd(qr.Q), ref.Q), 1e-8);
        } else {
          // Heath's rank detection may keep a spurious round-off column or two (documented);
          // the reference subspace must still be contained in SPQR's.
          EXPECT_GE(qr.Q.cols(), ref.rank);
          EXPECT_LE(qr.Q.cols(), ref.rank + 2);
          EXPECT_LE(kernels::span_error(Eigen::MatrixXd(ref.Q).sparseView(), qr.Q), 1e-8);
        }
        EXPECT_LE(kernels::span_error(A, qr.Q), 1e-10);
      }
    }
  }
}

TEST(SparseQr, EnginesMatchDenseReferenceOnChainOperator) {
  // No clear rank gap: ranks agree up to a few columns near the threshold, spans to precision.
  const Eigen::MatrixXd X = grid_2d(12, 1.2);
  const TransitionMatrix P = gaussian_chain(X, 0.1);
  const SparseMatrixD T = P.transpose();
  for (double eps : {1e-3, 1e-6}) {
    const double tol = eps * T.norm() / std::sqrt(static_cast<double>(T.cols()));
    const DenseReference ref = dense_reference(T, tol);
    for (QrEngineKind engine : {QrEngineKind::kGramSchmidt, QrEngineKind::kSpqr}) {
      SCOPED_TRACE(kernels::to_string(engine) + " eps " + std::to_string(eps));
      kernels::SparseQrOptions o;
      o.engine = engine;
      o.tolerance = tol;
      o.block_size = 32;
      const kernels::SparseQrResult qr = kernels::blocked_sparse_qr(T, X, o);
      const double rel = std::abs(static_cast<double>(qr.Q.cols() - ref.rank)) / ref.rank;
      EXPECT_LE(rel, engine == QrEngineKind::kGramSchmidt ? 0.05 : 0.25)
          << "rank " << qr.Q.cols() << " vs dense " << ref.rank;
      EXPECT_LE(kernels::orthonormality_error(qr.Q), kOrthoTol);
      const double dense_prec = kernels::span_error(T, Eigen::MatrixXd(ref.Q).sparseView());
      const double prec = kernels::span_error(T, qr.Q);
      EXPECT_LE(dense_prec, eps);
      EXPECT_LE(prec, engine == QrEngineKind::kGramSchmidt ? eps : 10 * eps);
      // Each basis spans the other's range to the same precision.
      EXPECT_LE(
          kernels::span_error(
              Eigen::MatrixXd(ref.Q * ref.Q.transpose() * Eigen::MatrixXd(T)).sparseView(), qr.Q),
          10 * eps);
    }
  }
}

TEST(SparseQr, OrthogonalComplementCompletesTheBasis) {
  const SparseMatrixD A = low_rank_sparse(60, 40, 25, 7);
  kernels::SparseQrOptions o;
  o.tolerance = 1e-10;
  Eigen::MatrixXd coords(40, 1);
  for (int j = 0; j < 40; ++j) coords(j, 0) = j;
  const SparseMatrixD Q = kernels::blocked_sparse_qr(A, coords, o).Q;
  const SparseMatrixD W = kernels::orthogonal_complement(Q);
  EXPECT_EQ(W.cols(), 60 - Q.cols());
  EXPECT_LE(kernels::orthonormality_error(W), kOrthoTol);
  EXPECT_LE(kernels::max_abs_cross(W, Q), kOrthoTol);
}

TEST(SparseQr, ParallelProductMatchesSerial) {
  const SparseMatrixD A = low_rank_sparse(200, 300, 50, 11);
  const SparseMatrixD B = low_rank_sparse(300, 500, 60, 12);
  const SparseMatrixD serial = A * B;
  const SparseMatrixD par = kernels::parallel_product(A, B, 2);
  EXPECT_LE((Eigen::MatrixXd(serial) - Eigen::MatrixXd(par)).cwiseAbs().maxCoeff(), 0.0);
}

TEST(SparseQr, StopRankStopsExactlyWhenTheRankIsReached) {
  const SparseMatrixD A = low_rank_sparse(200, 300, 50, 31);
  Eigen::MatrixXd X(300, 1);
  for (int i = 0; i < 300; ++i) X(i, 0) = i;
  for (const std::int64_t block : {16, 1024}) {
    kernels::SparseQrOptions o;
    o.tolerance = 1e-9;
    o.block_size = block;
    const kernels::SparseQrResult full = kernels::blocked_sparse_qr(A, X, o);
    ASSERT_EQ(full.Q.cols(), 50) << block;
    EXPECT_FALSE(full.stopped);
    o.stop_rank = 50;
    const kernels::SparseQrResult reached = kernels::blocked_sparse_qr(A, X, o);
    EXPECT_TRUE(reached.stopped) << block;
    EXPECT_EQ(reached.Q.cols(), 0) << block;
    o.stop_rank = 51;
    const kernels::SparseQrResult short_of = kernels::blocked_sparse_qr(A, X, o);
    EXPECT_FALSE(short_of.stopped) << block;
    EXPECT_EQ((Eigen::MatrixXd(short_of.Q) - Eigen::MatrixXd(full.Q)).cwiseAbs().maxCoeff(), 0.0)
        << block;
  }
}

TEST(SparseQr, DenseKernelsMatchTheSparseDefinitions) {
  // A full right-hand side / Q takes the dense paths: same results to rounding, and the same
  // bits for 1 and 2 threads.
  const SparseMatrixD A = Eigen::MatrixXd(Eigen::MatrixXd::Random(200, 300)).sparseView();
  const Eigen::MatrixXd Bd = Eigen::MatrixXd::Random(300, 120);
  const SparseMatrixD B = Bd.sparseView();
  const SparseMatrixD one = kernels::parallel_product(A, B, 1);
  const SparseMatrixD two = kernels::parallel_product(A, B, 2);
  const Eigen::MatrixXd exact = Eigen::MatrixXd(A) * Bd;
  EXPECT_LE((Eigen::MatrixXd(one) - exact).cwiseAbs().maxCoeff(),
            1e-12 * exact.cwiseAbs().maxCoeff());
  EXPECT_EQ((Eigen::MatrixXd(one) - Eigen::MatrixXd(two)).cwiseAbs().maxCoeff(), 0.0);

  // A dense orthonormal Q (Householder of a random matrix) with a known defect added.
  const Eigen::MatrixXd H =
      Eigen::HouseholderQR<Eigen::MatrixXd>(Eigen::MatrixXd::Random(80, 30)).householderQ() *
      Eigen::MatrixXd::Identity(80, 30);
  Eigen::MatrixXd Hbad = H;
  Hbad(3, 4) += 1e-7;
  const SparseMatrixD Q = H.sparseView(), Qbad = Hbad.sparseView();
  EXPECT_LT(kernels::orthonormality_error(Q, 2), 1e-14);
  const double expected =
      std::abs((Hbad.transpose() * Hbad - Eigen::MatrixXd::Identity(30, 30)).cwiseAbs().maxCoeff());
  EXPECT_NEAR(kernels::orthonormality_error(Qbad, 2), expected, 1e-15);
  const SparseMatrixD Ap = Eigen::MatrixXd::Random(80, 50).sparseView();
  const Eigen::MatrixXd Apd(Ap);
  const double span_expected = (Apd - H * (H.transpose() * Apd)).norm() / Apd.norm();
  EXPECT_NEAR(kernels::span_error(Ap, Q, 1), span_expected, 1e-13);
  EXPECT_EQ(kernels::span_error(Ap, Q, 1), kernels::span_error(Ap, Q, 2));
  const SparseMatrixD W = kernels::orthogonal_complement(Q);
  ASSERT_EQ(W.cols(), 50);
  EXPECT_LT(kernels::orthonormality_error(W, 1), 1e-12);
  EXPECT_LT(kernels::max_abs_cross(W, Q, 1), 1e-12);
}

// ---- Singular value count (the tree's rank_count) ----------------------------------------

/// Number of singular values ≥ tau by a dense SVD (the reference).
std::int64_t svd_count(const Eigen::MatrixXd& A, double tau) {
  const Eigen::VectorXd s = Eigen::JacobiSVD<Eigen::MatrixXd>(A).singularValues();
  return static_cast<std::int64_t>((s.array() >= tau).count());
}

TEST(SingularValueCount, MatchesTheSvdOnAKnownSpectrum) {
  // A = U diag(s) Vᵀ (60 × 40), s geometric from 1 down to 1e-6: every threshold between two
  // singular values must give the exact count, including 0 and all 40.
  std::mt19937 rng(3);
  std::normal_distribution<double> g;
  const Eigen::MatrixXd U = Eigen::HouseholderQR<Eigen::MatrixXd>(
                                Eigen::MatrixXd::NullaryExpr(60, 40, [&] { return g(rng); }))
                                .householderQ() *
                            Eigen::MatrixXd::Identity(60, 40);
  const Eigen::MatrixXd V =
      Eigen::HouseholderQR<Eigen::MatrixXd>(Eigen::MatrixXd::NullaryExpr(40, 40, [&] {
        return g(rng);
      })).householderQ();
  Eigen::VectorXd s(40);
  for (int k = 0; k < 40; ++k) s[k] = std::pow(10.0, -6.0 * k / 39);
  const Eigen::MatrixXd A = U * s.asDiagonal() * V.transpose();
  const SparseMatrixD As = A.sparseView();
  for (int k = 0; k <= 40; ++k) {
    // Halfway (geometrically) between s[k-1] and s[k]; above s[0] and below s[39] at the ends.
    const double tau = k == 0 ? 2.0 : k == 40 ? 0.5e-6 : std::sqrt(s[k - 1] * s[k]);
    SCOPED_TRACE("tau = " + std::to_string(tau));
    EXPECT_EQ(kernels::count_singular_values_at_least(As, tau), k);
  }
}

TEST(SingularValueCount, MatchesTheSvdOnChainOperators) {
  // T = Pᵀ of a 2-D Gaussian walk and its square (the tree's levels 0 and 1), thresholds at
  // the tree's τ for several ε; thresholds within 1 % of a singular value are skipped.
  const Eigen::MatrixXd X = grid_2d(12, 1.2);
  SparseMatrixD T = gaussian_chain(X, 0.12).transpose();
  for (int level = 0; level < 2; ++level) {
    const Eigen::MatrixXd Td(T);
    const Eigen::VectorXd sv = Eigen::JacobiSVD<Eigen::MatrixXd>(Td).singularValues();
    int checked = 0;
    for (double eps : {1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6}) {
      const double tau = eps * T.norm() / std::sqrt(static_cast<double>(T.cols()));
      if (((sv.array() / tau - 1).abs() < 0.01).any()) continue;
      SCOPED_TRACE("level " + std::to_string(level) + ", eps " + std::to_string(eps));
      EXPECT_EQ(kernels::count_singular_values_at_least(T, tau), svd_count(Td, tau));
      ++checked;
    }
    EXPECT_GE(checked, 4);
    T = SparseMatrixD(T * T);
  }
}

TEST(SingularValueCount, RefusesThresholdsBelowItsAccuracyAndRejectsBadInput) {
  const SparseMatrixD T = gaussian_chain(grid_1d(50, 2.0), 0.1).transpose();
  EXPECT_EQ(kernels::count_singular_values_at_least(T, 1e-12), -1);  // below ~1e-7 ‖T‖₂
  EXPECT_EQ(kernels::count_singular_values_at_least(SparseMatrixD(30, 0), 1e-3), 0);
  EXPECT_THROW(kernels::count_singular_values_at_least(T, 0.0), InputError);
  EXPECT_THROW(kernels::count_singular_values_at_least(T, std::nan("")), InputError);
  SparseMatrixD bad = T;
  bad.coeffRef(3, 3) = std::numeric_limits<double>::infinity();
  EXPECT_THROW(kernels::count_singular_values_at_least(bad, 1e-3), InputError);
}

TEST(DiffusionWaveletTree, CountingTheRankFirstSkipsOnlyQrsThatWouldGiveTheIdentity) {
  // The count may skip a level's QR only where the QR would have kept the identity: the trees
  // built with and without it are identical, and the skip really happened at the fine levels.
  const Eigen::MatrixXd X = grid_2d(16, 1.6);
  const TransitionMatrix P = gaussian_chain(X, 0.1);
  TreeOptions opt;
  opt.block_size = 64;
  opt.count_rank_first = false;
  const DiffusionWaveletTree plain = DiffusionWaveletTree::build(P, opt, &X);
  opt.count_rank_first = true;
  const DiffusionWaveletTree counted = DiffusionWaveletTree::build(P, opt, &X);
  expect_identical_trees(plain, counted);
  int skipped = 0;
  for (const TreeLevelSummary& s : counted.summary().levels) {
    if (s.level == counted.levels()) break;
    SCOPED_TRACE("level " + std::to_string(s.level));
    const bool skip = static_cast<double>(s.rank_count) >= opt.identity_rank_ratio * s.dim;
    if (skip) {
      EXPECT_TRUE(s.identity_basis);
      ++skipped;
    }
    EXPECT_EQ(plain.summary().levels[s.level].rank_count, -1);
  }
  EXPECT_GE(skipped, 1);
  EXPECT_TRUE(counted.summary().levels[0].identity_basis);
}

// ---- Save / load ----------------------------------------------------------------------------

class TreeIoTest : public ::testing::Test {
 protected:
  void SetUp() override {
    X_ = grid_1d(200, 5.0);
    P_ = gaussian_chain(X_, 0.1);
    tree_ = DiffusionWaveletTree::build(P_, TreeOptions{}, &X_);
    path_ = std::string(DWPLAN_BINARY_DIR) + "/tree_io_test_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name() + ".dwt";
    save_tree(tree_, path_);
  }
  void TearDown() override { std::remove(path_.c_str()); }
  std::string read_all() const {
    std::ifstream in(path_, std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  }
  void write_all(const std::string& bytes) const {
    std::ofstream out(path_, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  }
  static void expect_error_containing(const std::function<void()>& f, const std::string& what) {
    try {
      f();
      ADD_FAILURE() << "expected InputError containing '" << what << "'";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  }
  Eigen::MatrixXd X_;
  TransitionMatrix P_;
  DiffusionWaveletTree tree_;
  std::string path_;
};

TEST_F(TreeIoTest, RoundTripIsExact) {
  const DiffusionWaveletTree loaded = load_tree_for(path_, P_);
  expect_identical_trees(tree_, loaded);
  EXPECT_EQ(loaded.chain_fingerprint(), chain_fingerprint(P_));
  EXPECT_EQ(loaded.summary().levels.size(), tree_.summary().levels.size());
  EXPECT_EQ(loaded.summary().levels[0].precision, tree_.summary().levels[0].precision);
  EXPECT_EQ(loaded.options().precision, tree_.options().precision);
  EXPECT_EQ(loaded.options().count_rank_first, tree_.options().count_rank_first);
  for (std::size_t j = 0; j < tree_.summary().levels.size(); ++j)
    EXPECT_EQ(loaded.summary().levels[j].rank_count, tree_.summary().levels[j].rank_count);
}

TEST_F(TreeIoTest, DifferentChainIsAnError) {
  TransitionMatrix other = gaussian_chain(grid_1d(200, 5.1), 0.1);
  expect_error_containing([&] { load_tree_for(path_, other); }, "different chain");
}

TEST_F(TreeIoTest, TruncatedFileIsAnError) {
  const std::string bytes = read_all();
  write_all(bytes.substr(0, bytes.size() / 2));
  expect_error_containing([&] { load_tree(path_); }, "truncated");
  write_all(bytes.substr(0, 10));
  expect_error_containing([&] { load_tree(path_); }, "truncated");
}

TEST_F(TreeIoTest, CorruptedFileIsAnError) {
  std::string bytes = read_all();
  bytes[bytes.size() / 2] ^= 0x5a;
  write_all(bytes);
  expect_error_containing([&] { load_tree(path_); }, "corrupted");
}

TEST_F(TreeIoTest, WrongMagicVersionAndMissingFile) {
  std::string bytes = read_all();
  std::string bad = bytes;
  bad[0] = 'X';
  write_all(bad);
  expect_error_containing([&] { load_tree(path_); }, "bad magic");
  bad = bytes;
  bad[8] = 99;  // version
  write_all(bad);
  expect_error_containing([&] { load_tree(path_); }, "version");
  expect_error_containing([&] { load_tree(path_ + ".missing"); }, "cannot open");
}

}  // namespace
}  // namespace dwplan
