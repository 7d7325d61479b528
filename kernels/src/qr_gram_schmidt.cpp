// Engine 1 of the blocked sparse QR (paper Algorithm 1 line 2; the rule in
// dwplan/kernels/sparse_qr.hpp): pivoted Gram–Schmidt, largest remaining norm first, modified
// Gram–Schmidt twice, with downdated norm estimates.
#include <queue>
#include <utility>

#include "qr_node.hpp"

namespace dwplan::kernels::detail {
namespace {

/// Downdates remaining-norm estimates of the node's columns by q: norm2[l] −= (qᵀ a_l)².
class NormTracker {
 public:
  NormTracker(const NodeProblem& p, Workspace& ws, const std::vector<Index>& local_of,
              const std::vector<int>& owner, int node_id)
      : p_(p), ws_(ws), local_of_(local_of), owner_(owner), node_(node_id) {
    const Index L = static_cast<Index>(p.cols.size());
    norm2_.resize(L);
    state_.assign(L, 0);
    for (Index l = 0; l < L; ++l) {
      const double n = p.A->col(p.cols[l]).squaredNorm();
      norm2_[l] = n;
    }
  }

  void downdate(const SVec& q) {
    const Index token = ++ws_.stamp;
    ws_.touched.clear();
    for (Index t = 0; t < q.nnz(); ++t) {
      const int k = q.idx[t];
      const double qk = q.val[t];
      for (SpRowMat::InnerIterator it(*p_.At, k); it; ++it) {
        const Index c = it.index();
        if (owner_[c] != node_) continue;
        if (state_[local_of_[c]] != 0) continue;
        if (ws_.acc_stamp[c] != token) {
          ws_.acc_stamp[c] = token;
          ws_.acc[c] = 0;
          ws_.touched.push_back(static_cast<int>(c));
        }
        ws_.acc[c] += qk * it.value();
      }
    }
    for (int c : ws_.touched) {
      const Index l = local_of_[c];
      norm2_[l] -= ws_.acc[c] * ws_.acc[c];
      changed_.push_back(l);
    }
  }

  std::vector<double>& norm2() { return norm2_; }
  std::vector<char>& state() { return state_; }
  std::vector<Index>& changed() { return changed_; }

 private:
  const NodeProblem& p_;
  Workspace& ws_;
  const std::vector<Index>& local_of_;
  const std::vector<int>& owner_;
  int node_;
  std::vector<double> norm2_;
  std::vector<char> state_;  // 0 remaining, 1 accepted, 2 rejected
  std::vector<Index> changed_;
};

}  // namespace

void gram_schmidt_node(const NodeProblem& p, const std::vector<Index>& local_of,
                       const std::vector<int>& owner, int node_id, Workspace& ws, NodeOutput& out) {
  const Index m = p.A->rows();
  Orthogonalizer orth(ws, m);
  NormTracker tracker(p, ws, local_of, owner, node_id);
  for (const SVec* v : p.prior) {
    orth.add_vector(v);
    tracker.downdate(*v);
  }
  tracker.changed().clear();
  auto& norm2 = tracker.norm2();
  auto& state = tracker.state();
  using Entry = std::pair<double, Index>;  // (norm², −local index): ties → lowest index
  std::priority_queue<Entry> heap;
  for (Index l = 0; l < static_cast<Index>(p.cols.size()); ++l) heap.emplace(norm2[l], -l);
  const double tol2 = p.tolerance * p.tolerance;
  Index accepted = 0;
  while (!heap.empty()) {
    if (p.max_accept >= 0 && accepted >= p.max_accept) break;
    const auto [value, neg_l] = heap.top();
    heap.pop();
    const Index l = -neg_l;
    if (state[l] != 0 || value != norm2[l]) continue;  // stale entry
    if (value < tol2) break;                           // every remaining estimate is smaller
    const Index c = p.cols[l];
    orth.load_column(*p.A, c);
    orth.mgs_pass();
    double rho = orth.norm();
    if (rho < p.tolerance) {
      state[l] = 2;
      orth.clear_residual();
      continue;
    }
    orth.drop_below(p.drop * rho);
    orth.mgs_pass();  // re-orthogonalization ("twice is enough")
    rho = orth.norm();
    if (rho < p.tolerance) {
      state[l] = 2;
      orth.clear_residual();
      continue;
    }
    state[l] = 1;
    std::unique_ptr<SVec> q = orth.extract(rho);
    orth.add_vector(q.get());
    tracker.changed().clear();
    tracker.downdate(*q);
    for (Index lc : tracker.changed()) heap.emplace(norm2[lc], -lc);
    out.pivots.push_back(c);
    out.vecs.push_back(std::move(q));
    ++accepted;
  }
}

}  // namespace dwplan::kernels::detail
