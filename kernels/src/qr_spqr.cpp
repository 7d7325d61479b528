// Engine 2 of the blocked sparse QR (paper Algorithm 1 line 2; the rule in
// dwplan/kernels/sparse_qr.hpp): SuiteSparseQR with Heath's rank detection on the node's columns
// projected against the subtree, then one re-orthogonalization.
#include <SuiteSparseQR.hpp>

#include "dwplan/error.hpp"
#include "qr_node.hpp"

namespace dwplan::kernels::detail {
namespace {

struct CholmodCommon {
  cholmod_common cc;
  CholmodCommon() {
    cholmod_l_start(&cc);
    cc.SPQR_nthreads = 1;
  }
  ~CholmodCommon() { cholmod_l_finish(&cc); }
};

}  // namespace

void spqr_node(const NodeProblem& p, Workspace& ws, NodeOutput& out) {
  const Index m = p.A->rows();
  const Index L = static_cast<Index>(p.cols.size());
  if (L == 0) return;
  Orthogonalizer orth(ws, m);
  for (const SVec* v : p.prior) orth.add_vector(v);
  // Project the node's columns against the subtree's vectors (MGS twice), compress rows.
  std::vector<std::unique_ptr<SVec>> proj(L);
  for (Index l = 0; l < L; ++l) {
    orth.load_column(*p.A, p.cols[l]);
    if (!p.prior.empty()) {
      orth.mgs_pass();
      orth.mgs_pass();
    }
    proj[l] = orth.extract(1.0);
  }
  std::vector<int> rows;
  for (const auto& v : proj) rows.insert(rows.end(), v->idx.begin(), v->idx.end());
  std::sort(rows.begin(), rows.end());
  rows.erase(std::unique(rows.begin(), rows.end()), rows.end());
  if (rows.empty()) return;
  auto local_row = [&](int k) {
    return static_cast<SuiteSparse_long>(std::lower_bound(rows.begin(), rows.end(), k) -
                                         rows.begin());
  };
  Index nnz = 0;
  for (const auto& v : proj) nnz += v->nnz();
  CholmodCommon cm;
  cholmod_sparse* B = cholmod_l_allocate_sparse(rows.size(), L, nnz, 1, 1, 0, CHOLMOD_REAL, &cm.cc);
  DWPLAN_DEMAND(B != nullptr, "cholmod_l_allocate_sparse failed for " << rows.size() << "x" << L);
  auto* Bp = static_cast<SuiteSparse_long*>(B->p);
  auto* Bi = static_cast<SuiteSparse_long*>(B->i);
  auto* Bx = static_cast<double*>(B->x);
  Index pos = 0;
  for (Index l = 0; l < L; ++l) {
    Bp[l] = pos;
    for (Index t = 0; t < proj[l]->nnz(); ++t) {
      Bi[pos] = local_row(proj[l]->idx[t]);
      Bx[pos] = proj[l]->val[t];
      ++pos;
    }
  }
  Bp[L] = pos;
  cholmod_sparse* Q = nullptr;
  cholmod_sparse* R = nullptr;
  SuiteSparse_long* E = nullptr;
  const SuiteSparse_long rank =
      SuiteSparseQR<double>(SPQR_ORDERING_DEFAULT, p.tolerance, 0, B, &Q, &R, &E, &cm.cc);
  DWPLAN_DEMAND(rank >= 0 && Q != nullptr, "SuiteSparseQR failed, status " << cm.cc.status);
  const auto* Qp = static_cast<SuiteSparse_long*>(Q->p);
  const auto* Qi = static_cast<SuiteSparse_long*>(Q->i);
  const auto* Qx = static_cast<double*>(Q->x);
  for (SuiteSparse_long i = 0; i < rank && i < static_cast<SuiteSparse_long>(Q->ncol); ++i) {
    orth.clear_residual();
    for (SuiteSparse_long t = Qp[i]; t < Qp[i + 1]; ++t) orth.add_entry(rows[Qi[t]], Qx[t]);
    orth.mgs_pass();
    const double rho = orth.norm();
    if (rho < 0.5) {  // lost to the re-orthogonalization: not a new direction
      orth.clear_residual();
      continue;
    }
    std::unique_ptr<SVec> q = orth.extract(rho);
    orth.add_vector(q.get());
    out.pivots.push_back(E != nullptr ? p.cols[E[i]] : p.cols[i]);
    out.vecs.push_back(std::move(q));
  }
  cholmod_l_free_sparse(&Q, &cm.cc);
  cholmod_l_free_sparse(&R, &cm.cc);
  cholmod_l_free_sparse(&B, &cm.cc);
  if (E != nullptr) cholmod_l_free(L, sizeof(SuiteSparse_long), E, &cm.cc);
}

}  // namespace dwplan::kernels::detail
