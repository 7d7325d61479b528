// Parallel sparse products and the QR checks (dwplan/kernels/sparse_products.hpp): the basis
// changes and T_{j+1} of paper Algorithm 1 multiply through parallel_product; the tree's
// invariants QᵀQ = I and A ≈ QQᵀA are measured by orthonormality_error and span_error.
#include "dwplan/kernels/sparse_products.hpp"

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <utility>
#include <vector>

#include "dense_paths.hpp"
#include "dwplan/error.hpp"
#include "dwplan/kernels/parallel.hpp"

namespace dwplan::kernels {
namespace {

using SpMat = Eigen::SparseMatrix<double>;
using Index = std::int64_t;
using detail::kDenseMaxEntries;
using detail::worth_dense;

/// Products A·B whose factors are both at least this full are multiplied as dense GEMMs per
/// column chunk (measured on 2,500 × 1,491 factors 54 % full: 0.85 s against 3.7 s for Eigen's
/// sparse product; sparse × dense alone was no faster, so a sparse A keeps the sparse product).
constexpr double kDenseProductShare = 0.25;

}  // namespace

SpMat parallel_product(const SpMat& A, const SpMat& B, int threads, double prune_below) {
  DWPLAN_REQUIRE(A.cols() == B.rows(), "parallel_product: " << A.rows() << "x" << A.cols()
                                                            << " times " << B.rows() << "x"
                                                            << B.cols());
  const Index n = B.cols();
  const Index chunk = std::max<Index>(64, n / 64 + 1);
  const Index nchunks = (n + chunk - 1) / chunk;
  std::vector<SpMat> parts(nchunks);
  const bool dense = worth_dense(A, 0, kDenseProductShare) &&
                     worth_dense(B, 0, kDenseProductShare) && A.rows() * chunk <= kDenseMaxEntries;
  const Eigen::MatrixXd Ad = dense ? Eigen::MatrixXd(A) : Eigen::MatrixXd();
  parallel_for_chunks(nchunks, 1, threads, [&](Index b, Index e) {
    for (Index c = b; c < e; ++c) {
      const Index j0 = c * chunk, j1 = std::min(n, j0 + chunk);
      if (dense) {
        const Eigen::MatrixXd Bc(B.middleCols(j0, j1 - j0));
        const Eigen::MatrixXd Pd = Ad * Bc;
        parts[c] = Pd.sparseView(1.0, 0.0);
        if (prune_below > 0)
          parts[c].prune([&](Index, Index, double v) { return std::abs(v) > prune_below; });
        continue;
      }
      SpMat Bc = B.middleCols(j0, j1 - j0);
      SpMat P = A * Bc;
      if (prune_below > 0)
        P.prune([&](Index, Index, double v) { return std::abs(v) > prune_below; });
      parts[c] = std::move(P);
    }
  });
  Index nnz = 0;
  for (const auto& P : parts) nnz += P.nonZeros();
  SpMat C(A.rows(), n);
  C.reserve(nnz);
  for (Index c = 0; c < nchunks; ++c) {
    const Index j0 = c * chunk;
    for (Index j = 0; j < parts[c].cols(); ++j) {
      C.startVec(j0 + j);
      for (SpMat::InnerIterator it(parts[c], j); it; ++it)
        C.insertBack(it.index(), j0 + j) = it.value();
    }
  }
  C.finalize();
  return C;
}

double orthonormality_error(const SpMat& Q, int threads) {
  if (worth_dense(Q)) {
    const Eigen::MatrixXd Qd(Q);
    Eigen::MatrixXd G = Eigen::MatrixXd::Zero(Q.cols(), Q.cols());
    G.selfadjointView<Eigen::Lower>().rankUpdate(Qd.transpose(), 1.0);  // QᵀQ, lower half
    G.diagonal().array() -= 1.0;
    return Eigen::MatrixXd(G.triangularView<Eigen::Lower>()).cwiseAbs().maxCoeff();
  }
  const SpMat QtQ = parallel_product(SpMat(Q.transpose()), Q, threads);
  double err = 0;
  std::vector<char> diag_seen(Q.cols(), 0);
  for (Index j = 0; j < QtQ.outerSize(); ++j) {
    for (SpMat::InnerIterator it(QtQ, j); it; ++it) {
      const double target = it.index() == j ? 1.0 : 0.0;
      if (it.index() == j) diag_seen[j] = 1;
      err = std::max(err, std::abs(it.value() - target));
    }
  }
  for (Index j = 0; j < Q.cols(); ++j)
    if (!diag_seen[j]) err = std::max(err, 1.0);
  return err;
}

double max_abs_cross(const SpMat& A, const SpMat& B, int threads) {
  const SpMat C = parallel_product(SpMat(A.transpose()), B, threads);
  double err = 0;
  for (Index k = 0; k < C.nonZeros(); ++k) err = std::max(err, std::abs(C.valuePtr()[k]));
  return err;
}

double span_error(const SpMat& A, const SpMat& Q, int threads) {
  const double normA = A.norm();
  if (normA == 0) return 0;
  if (worth_dense(Q)) {
    // R = A − Q (Qᵀ A) by column blocks of A in parallel; each block's ‖R‖² in a fixed slot and
    // the slots summed in order (deterministic for any thread count).
    const Eigen::MatrixXd Qd(Q);
    const Index n = A.cols(), block = 256, blocks = (n + block - 1) / block;
    std::vector<double> partial(blocks, 0.0);
    parallel_for_chunks(blocks, 1, threads, [&](Index b, Index e) {
      for (Index t = b; t < e; ++t) {
        const Index j0 = t * block, w = std::min(block, n - j0);
        Eigen::MatrixXd R = Eigen::MatrixXd(A.middleCols(j0, w));
        const Eigen::MatrixXd C = Qd.transpose() * R;
        R.noalias() -= Qd * C;
        partial[t] = R.squaredNorm();
      }
    });
    double sum = 0;
    for (double x : partial) sum += x;
    return std::sqrt(sum) / normA;
  }
  const SpMat QtA = parallel_product(SpMat(Q.transpose()), A, threads);
  const SpMat QQtA = parallel_product(Q, QtA, threads);
  const SpMat R = A - QQtA;
  return R.norm() / normA;
}

}  // namespace dwplan::kernels
