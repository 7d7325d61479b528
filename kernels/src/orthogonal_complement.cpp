// QR(I − QQᵀ) of paper Algorithm 1 line 4: an orthonormal basis of the orthogonal complement of
// span(Q), by the Gram–Schmidt engine over the identity's columns (sparse) or the same rule with
// dense kernels when Q is full enough.
#include <Eigen/Core>

#include <cmath>
#include <memory>
#include <numeric>
#include <utility>

#include "dense_paths.hpp"
#include "dwplan/error.hpp"
#include "dwplan/kernels/sparse_qr.hpp"
#include "qr_node.hpp"

namespace dwplan::kernels {
namespace {

using namespace detail;  // the node problem and its types (qr_node.hpp), worth_dense

/// Pivoted Gram–Schmidt over the columns e_k of the identity against a dense orthonormal Q, the
/// same rule as the sparse path (largest remaining norm first, ties: lowest k; two passes;
/// accept while ‖r‖ ≥ 1e-8; entries below kRoundoffDrop dropped), with dense kernels.
SpMat dense_orthogonal_complement(const SpMat& Q) {
  const Index m = Q.rows(), r = Q.cols(), want = m - r;
  const Eigen::MatrixXd Qd(Q);
  Eigen::MatrixXd W(m, want);
  Eigen::VectorXd remaining = Eigen::VectorXd::Ones(m) - Qd.rowwise().squaredNorm();
  std::vector<char> used(m, 0);
  Eigen::VectorXd v(m), c(r);
  Index found = 0;
  while (found < want) {
    Index k = -1;
    for (Index i = 0; i < m; ++i)
      if (!used[i] && (k < 0 || remaining[i] > remaining[k])) k = i;
    if (k < 0 || remaining[k] < 1e-16) break;
    used[k] = 1;
    // r = e_k − Q Qᵀ e_k − W Wᵀ e_k (Qᵀ e_k is row k), then once more against both.
    v.noalias() = -Qd * Qd.row(k).transpose();
    v[k] += 1;
    if (found > 0) v.noalias() -= W.leftCols(found) * W.leftCols(found).row(k).transpose();
    c.noalias() = Qd.transpose() * v;
    v.noalias() -= Qd * c;
    if (found > 0) {
      const Eigen::VectorXd d = W.leftCols(found).transpose() * v;
      v.noalias() -= W.leftCols(found) * d;
    }
    const double rho = v.norm();
    if (rho < 1e-8) continue;
    v /= rho;
    for (Index i = 0; i < m; ++i)
      if (std::abs(v[i]) < kRoundoffDrop) v[i] = 0;
    W.col(found) = v;
    remaining -= v.cwiseAbs2();
    ++found;
  }
  DWPLAN_DEMAND(found == want, "orthogonal_complement found " << found << " vectors, expected "
                                                              << want << " (Q not orthonormal?)");
  return W.sparseView(1.0, 0.0);
}

}  // namespace

SpMat orthogonal_complement(const SpMat& Q_in) {
  SpMat Q = Q_in;
  Q.makeCompressed();
  const Index m = Q.rows(), r = Q.cols();
  DWPLAN_REQUIRE(r <= m,
                 "orthogonal_complement: Q is " << m << " x " << r << " (more columns than rows)");
  if (r == m) return SpMat(m, 0);
  if (worth_dense(Q, m - r)) return dense_orthogonal_complement(Q);
  SpMat I(m, m);
  I.setIdentity();
  I.makeCompressed();
  const SpRowMat It = I;
  std::vector<std::unique_ptr<SVec>> prior_store(r);
  NodeProblem p;
  p.A = &I;
  p.At = &It;
  p.cols.resize(m);
  std::iota(p.cols.begin(), p.cols.end(), Index{0});
  for (Index j = 0; j < r; ++j) {
    auto v = std::make_unique<SVec>();
    for (SpMat::InnerIterator it(Q, j); it; ++it) {
      v->idx.push_back(static_cast<int>(it.index()));
      v->val.push_back(it.value());
    }
    p.prior.push_back(v.get());
    prior_store[j] = std::move(v);
  }
  p.tolerance = 1e-8;
  p.drop = 0;
  p.max_accept = m - r;
  std::vector<Index> local_of(m);
  std::iota(local_of.begin(), local_of.end(), Index{0});
  std::vector<int> owner(m, 0);
  Workspace ws;
  ws.ensure(m, m);
  NodeOutput out;
  gram_schmidt_node(p, local_of, owner, 0, ws, out);
  DWPLAN_DEMAND(static_cast<Index>(out.vecs.size()) == m - r,
                "orthogonal_complement found " << out.vecs.size() << " vectors, expected " << m - r
                                               << " (Q not orthonormal?)");
  std::vector<const SVec*> vecs;
  for (const auto& v : out.vecs) vecs.push_back(v.get());
  return assemble(vecs, m);
}

}  // namespace dwplan::kernels
