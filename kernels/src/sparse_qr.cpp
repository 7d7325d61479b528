// Blocked, parallel, rank-revealing sparse QR (see dwplan/kernels/sparse_qr.hpp).
#include "dwplan/kernels/sparse_qr.hpp"

#include <tbb/enumerable_thread_specific.h>
#include <SuiteSparseQR.hpp>

#include <algorithm>
#include <cmath>
#include <deque>
#include <memory>
#include <numeric>
#include <queue>
#include <utility>

#include "dwplan/error.hpp"
#include "dwplan/kernels/parallel.hpp"

namespace dwplan::kernels {
namespace {

using SpMat = Eigen::SparseMatrix<double>;
using SpRowMat = Eigen::SparseMatrix<double, Eigen::RowMajor>;
using Index = std::int64_t;

/// Round-off level below which entries of a finished unit vector are dropped.
constexpr double kRoundoffDrop = 1e-14;

/// A sparse vector with sorted row indices.
struct SVec {
  std::vector<int> idx;
  std::vector<double> val;
  Index nnz() const { return static_cast<Index>(idx.size()); }
};

/// Per-thread scratch space, always returned clean (all zeros / unmarked) after use.
struct Workspace {
  std::vector<double> r;                // dense residual, size m
  std::vector<char> in_r;               // support marker of r
  std::vector<int> support;             // rows of r
  std::vector<std::vector<int>> incid;  // row → vector ids (node-local)
  std::vector<int> incid_rows;          // rows with non-empty incid
  std::vector<double> acc;              // per-column dot accumulator, size n
  std::vector<Index> acc_stamp;         // size n
  std::vector<int> touched;             // columns touched in acc
  std::vector<Index> vec_stamp;         // per-vector stamp (grown as needed)
  Index stamp = 0;
  void ensure(Index m, Index n) {
    if (static_cast<Index>(r.size()) < m) {
      r.assign(m, 0.0);
      in_r.assign(m, 0);
      incid.assign(m, {});
    }
    if (static_cast<Index>(acc.size()) < n) {
      acc.assign(n, 0.0);
      acc_stamp.assign(n, -1);
    }
  }
};

/// Everything a node engine sees: the matrix, which columns are its own, the subtree's vectors.
struct NodeProblem {
  const SpMat* A = nullptr;        // m × n, CSC
  const SpRowMat* At = nullptr;    // same matrix, row-major (row → columns)
  std::vector<Index> cols;         // this node's columns (global ids), in a fixed order
  std::vector<const SVec*> prior;  // orthonormal vectors already built in the subtree
  double tolerance = 0;
  double drop = 0;
  Index max_accept = -1;  // stop after this many accepted vectors (−1: no limit)
};

struct NodeOutput {
  std::vector<std::unique_ptr<SVec>> vecs;
  std::vector<Index> pivots;
};

// ---------------------------------------------------------------------------------------------
// Shared pieces of the engines: residual workspace, incidence, modified Gram–Schmidt passes.

class Orthogonalizer {
 public:
  Orthogonalizer(Workspace& ws, Index m) : ws_(ws) { (void)m; }
  ~Orthogonalizer() { clear_incidence(); }

  /// Registers an orthonormal vector (node-local id = order of registration).
  int add_vector(const SVec* v) {
    const int id = static_cast<int>(vectors_.size());
    vectors_.push_back(v);
    for (int k : v->idx) {
      if (ws_.incid[k].empty()) ws_.incid_rows.push_back(k);
      ws_.incid[k].push_back(id);
    }
    if (static_cast<Index>(ws_.vec_stamp.size()) < static_cast<Index>(vectors_.size()))
      ws_.vec_stamp.resize(vectors_.size() * 2 + 16, -1);
    return id;
  }

  /// r ← x (scatter; r must be clean).
  void load_column(const SpMat& A, Index c) {
    for (SpMat::InnerIterator it(A, c); it; ++it) set_entry(it.index(), it.value());
  }
  void add_entry(int k, double x) { set_entry(k, x); }

  /// One modified Gram–Schmidt pass of r against every registered vector sharing a row with r,
  /// in increasing id order.
  void mgs_pass() {
    const Index token = ++ws_.stamp;
    ids_.clear();
    for (int k : ws_.support) {
      for (int id : ws_.incid[k]) {
        if (ws_.vec_stamp[id] != token) {
          ws_.vec_stamp[id] = token;
          ids_.push_back(id);
        }
      }
    }
    std::sort(ids_.begin(), ids_.end());
    for (int id : ids_) {
      const SVec& q = *vectors_[id];
      double alpha = 0;
      for (Index t = 0; t < q.nnz(); ++t) alpha += ws_.r[q.idx[t]] * q.val[t];
      if (alpha == 0) continue;
      for (Index t = 0; t < q.nnz(); ++t) {
        const int k = q.idx[t];
        if (!ws_.in_r[k]) {
          ws_.in_r[k] = 1;
          ws_.support.push_back(k);
        }
        ws_.r[k] -= alpha * q.val[t];
      }
    }
  }

  double norm() const {
    // Sum in increasing row order for a value independent of how the support was discovered.
    std::vector<int>& s = ws_.support;
    std::sort(s.begin(), s.end());
    double sum = 0;
    for (int k : s) sum += ws_.r[k] * ws_.r[k];
    return std::sqrt(sum);
  }

  /// Zeroes entries with |r_k| < threshold (they leave the support).
  void drop_below(double threshold) {
    if (threshold <= 0) return;
    std::vector<int> kept;
    kept.reserve(ws_.support.size());
    for (int k : ws_.support) {
      if (std::abs(ws_.r[k]) < threshold) {
        ws_.r[k] = 0;
        ws_.in_r[k] = 0;
      } else {
        kept.push_back(k);
      }
    }
    ws_.support.swap(kept);
  }

  /// Extracts r / scale (entries below kRoundoffDrop after scaling dropped) and clears r.
  std::unique_ptr<SVec> extract(double scale) {
    std::sort(ws_.support.begin(), ws_.support.end());
    auto v = std::make_unique<SVec>();
    v->idx.reserve(ws_.support.size());
    v->val.reserve(ws_.support.size());
    for (int k : ws_.support) {
      const double x = ws_.r[k] / scale;
      if (std::abs(x) >= kRoundoffDrop) {
        v->idx.push_back(k);
        v->val.push_back(x);
      }
    }
    clear_residual();
    return v;
  }

  void clear_residual() {
    for (int k : ws_.support) {
      ws_.r[k] = 0;
      ws_.in_r[k] = 0;
    }
    ws_.support.clear();
  }

 private:
  void set_entry(int k, double x) {
    if (!ws_.in_r[k]) {
      ws_.in_r[k] = 1;
      ws_.support.push_back(k);
    }
    ws_.r[k] += x;
  }
  void clear_incidence() {
    for (int k : ws_.incid_rows) ws_.incid[k].clear();
    ws_.incid_rows.clear();
  }

  Workspace& ws_;
  std::vector<const SVec*> vectors_;
  std::vector<int> ids_;
};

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

// ---------------------------------------------------------------------------------------------
// Engine 1: pivoted Gram–Schmidt, largest remaining norm first, MGS twice.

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

// ---------------------------------------------------------------------------------------------
// Engine 2: SuiteSparseQR with a tolerance on the node's columns (projected against the subtree).

struct CholmodCommon {
  cholmod_common cc;
  CholmodCommon() {
    cholmod_l_start(&cc);
    cc.SPQR_nthreads = 1;
  }
  ~CholmodCommon() { cholmod_l_finish(&cc); }
};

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

// ---------------------------------------------------------------------------------------------
// The k-d tree of column blocks and separator assignment.

struct KdNode {
  Index begin = 0, end = 0;  // range in the column permutation
  int left = -1, right = -1, depth = 0;
  std::vector<Index> cols;  // own columns after separator assignment
  NodeOutput out;
};

int build_kd(std::vector<KdNode>& nodes, std::vector<Index>& perm, const Eigen::MatrixXd& X,
             Index begin, Index end, int depth, Index block) {
  const int id = static_cast<int>(nodes.size());
  nodes.emplace_back();
  nodes[id].begin = begin;
  nodes[id].end = end;
  nodes[id].depth = depth;
  if (end - begin <= block) return id;
  int axis = 0;
  double best = -1;
  for (int d = 0; d < X.cols(); ++d) {
    double lo = X(perm[begin], d), hi = lo;
    for (Index t = begin; t < end; ++t) {
      lo = std::min(lo, X(perm[t], d));
      hi = std::max(hi, X(perm[t], d));
    }
    if (hi - lo > best) {
      best = hi - lo;
      axis = d;
    }
  }
  std::sort(perm.begin() + begin, perm.begin() + end, [&](Index a, Index b) {
    const double xa = X(a, axis), xb = X(b, axis);
    return xa < xb || (xa == xb && a < b);
  });
  const Index mid = begin + (end - begin) / 2;
  const int l = build_kd(nodes, perm, X, begin, mid, depth + 1, block);
  const int r = build_kd(nodes, perm, X, mid, end, depth + 1, block);
  nodes[id].left = l;
  nodes[id].right = r;
  return id;
}

void collect_subtree_vectors(const std::vector<KdNode>& nodes, int id,
                             std::vector<const SVec*>& out) {
  const KdNode& n = nodes[id];
  if (n.left >= 0) collect_subtree_vectors(nodes, n.left, out);
  if (n.right >= 0) collect_subtree_vectors(nodes, n.right, out);
  for (const auto& v : n.out.vecs) out.push_back(v.get());
}

void collect_postorder(std::vector<KdNode>& nodes, int id, std::vector<int>& order) {
  if (nodes[id].left >= 0) collect_postorder(nodes, nodes[id].left, order);
  if (nodes[id].right >= 0) collect_postorder(nodes, nodes[id].right, order);
  order.push_back(id);
}

SpMat assemble(const std::vector<const SVec*>& vecs, Index m) {
  SpMat Q(m, static_cast<Index>(vecs.size()));
  Index nnz = 0;
  for (const SVec* v : vecs) nnz += v->nnz();
  Q.reserve(nnz);
  for (Index j = 0; j < static_cast<Index>(vecs.size()); ++j) {
    Q.startVec(j);
    for (Index t = 0; t < vecs[j]->nnz(); ++t) Q.insertBack(vecs[j]->idx[t], j) = vecs[j]->val[t];
  }
  Q.finalize();
  return Q;
}

// ---------------------------------------------------------------------------------------------
// Dense paths for the fine levels, where [Φ_{j+1}]_{Φ_j} fills in (often > 50 % at the fractal's
// levels 2–3): there, sparse–sparse products with dense results cost 5–10× more than dense
// BLAS-3/2 kernels on the same numbers. Used only when Q is at least kDenseShare full and the
// dense copies stay below kDenseMaxEntries doubles; Eigen runs them single-threaded (no OpenMP
// on our targets), so the results do not depend on the thread count either.
constexpr double kDenseShare = 0.1;
constexpr Index kDenseMaxEntries = Index{1} << 26;  // 512 MiB per dense copy

bool worth_dense(const SpMat& Q, Index extra_cols = 0, double min_share = kDenseShare) {
  const Index m = Q.rows(), r = Q.cols();
  if (m == 0 || r == 0) return false;
  const double share = static_cast<double>(Q.nonZeros()) / (static_cast<double>(m) * r);
  return share >= min_share && m * std::max(r, extra_cols) <= kDenseMaxEntries;
}

/// Products A·B whose factors are both at least this full are multiplied as dense GEMMs per
/// column chunk (measured on 2,500 × 1,491 factors 54 % full: 0.85 s against 3.7 s for Eigen's
/// sparse product; sparse × dense alone was no faster, so a sparse A keeps the sparse product).
constexpr double kDenseProductShare = 0.25;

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

std::string to_string(QrEngineKind kind) {
  return kind == QrEngineKind::kSpqr ? "spqr" : "gram-schmidt";
}

QrEngineKind qr_engine_from_string(const std::string& name) {
  if (name == "gram-schmidt" || name == "gs") return QrEngineKind::kGramSchmidt;
  if (name == "spqr") return QrEngineKind::kSpqr;
  DWPLAN_REQUIRE(false, "QR engine: unknown name '" << name << "' (expected gram-schmidt or spqr)");
}

SparseQrResult blocked_sparse_qr(const SpMat& A_in, const Eigen::MatrixXd& coordinates,
                                 const SparseQrOptions& options) {
  DWPLAN_REQUIRE(options.tolerance > 0 && std::isfinite(options.tolerance),
                 "SparseQrOptions.tolerance = " << options.tolerance << " must be > 0");
  DWPLAN_REQUIRE(
      options.drop_threshold >= 0 && options.drop_threshold < 1e-2,
      "SparseQrOptions.drop_threshold = " << options.drop_threshold << " must be in [0, 1e-2)");
  DWPLAN_REQUIRE(options.block_size >= 16,
                 "SparseQrOptions.block_size = " << options.block_size << " must be >= 16");
  DWPLAN_REQUIRE(coordinates.rows() == A_in.cols() && coordinates.cols() >= 1,
                 "blocked_sparse_qr: coordinates are " << coordinates.rows() << " x "
                                                       << coordinates.cols() << ", expected "
                                                       << A_in.cols() << " x d (d >= 1)");
  SpMat A = A_in;
  A.makeCompressed();
  const Index m = A.rows(), n = A.cols();
  SparseQrResult result;
  if (n == 0 || m == 0) {
    result.Q.resize(m, 0);
    return result;
  }
  const SpRowMat At = A;

  // 1. Spatial blocks.
  std::vector<KdNode> nodes;
  std::vector<Index> perm(n);
  std::iota(perm.begin(), perm.end(), Index{0});
  build_kd(nodes, perm, coordinates, 0, n, 0, options.block_size);
  int max_depth = 0;
  for (const auto& nd : nodes) max_depth = std::max(max_depth, nd.depth);

  // 2. Separator assignment, top-down (nodes are stored in pre-order, so parents come first).
  std::vector<int> owner(n, -1);  // node id owning each column; −1 = not yet promoted
  std::vector<Index> row_mark(m, -1);
  auto overlapping = [&](const KdNode& side, const KdNode& other, Index token) {
    for (Index t = other.begin; t < other.end; ++t) {
      const Index c = perm[t];
      if (owner[c] >= 0) continue;
      for (SpMat::InnerIterator it(A, c); it; ++it) row_mark[it.index()] = token;
    }
    std::vector<Index> hit;
    for (Index t = side.begin; t < side.end; ++t) {
      const Index c = perm[t];
      if (owner[c] >= 0) continue;
      for (SpMat::InnerIterator it(A, c); it; ++it) {
        if (row_mark[it.index()] == token) {
          hit.push_back(c);
          break;
        }
      }
    }
    return hit;
  };
  Index token = 0;
  for (int id = 0; id < static_cast<int>(nodes.size()); ++id) {
    KdNode& nd = nodes[id];
    if (nd.left < 0) continue;
    const std::vector<Index> from_left = overlapping(nodes[nd.left], nodes[nd.right], token++);
    const std::vector<Index> from_right = overlapping(nodes[nd.right], nodes[nd.left], token++);
    const std::vector<Index>& promote =
        from_left.size() <= from_right.size() ? from_left : from_right;
    for (Index c : promote) owner[c] = id;
  }
  std::vector<Index> local_of(n, -1);
  for (int id = 0; id < static_cast<int>(nodes.size()); ++id) {
    KdNode& nd = nodes[id];
    for (Index t = nd.begin; t < nd.end; ++t) {
      const Index c = perm[t];
      if (owner[c] == id || (nd.left < 0 && owner[c] < 0)) {
        owner[c] = id;
        local_of[c] = static_cast<Index>(nd.cols.size());
        nd.cols.push_back(c);
      }
    }
    if (nd.left < 0)
      ++result.blocks;
    else
      result.separator_columns += static_cast<Index>(nd.cols.size());
  }
  result.depth = max_depth;

  // 3. Bottom-up, nodes of one depth in parallel.
  tbb::enumerable_thread_specific<Workspace> workspaces;
  Index accepted = 0;  // by the finished depths
  for (int depth = max_depth; depth >= 0; --depth) {
    std::vector<int> level;
    for (int id = 0; id < static_cast<int>(nodes.size()); ++id)
      if (nodes[id].depth == depth) level.push_back(id);
    // A lone node (the root) may stop as soon as the total reaches stop_rank; nodes running
    // side by side may not (the total would depend on their scheduling).
    const Index node_cap =
        options.stop_rank >= 1 && level.size() == 1 ? options.stop_rank - accepted : -1;
    parallel_for_chunks(static_cast<Index>(level.size()), 1, options.threads,
                        [&](Index b, Index e) {
                          Workspace& ws = workspaces.local();
                          ws.ensure(m, n);
                          for (Index t = b; t < e; ++t) {
                            KdNode& nd = nodes[level[t]];
                            NodeProblem prob;
                            prob.A = &A;
                            prob.At = &At;
                            prob.cols = nd.cols;
                            if (nd.left >= 0) {
                              collect_subtree_vectors(nodes, nd.left, prob.prior);
                              collect_subtree_vectors(nodes, nd.right, prob.prior);
                            }
                            prob.tolerance = options.tolerance;
                            prob.drop = options.drop_threshold;
                            prob.max_accept = node_cap;
                            if (options.engine == QrEngineKind::kSpqr)
                              spqr_node(prob, ws, nd.out);
                            else
                              gram_schmidt_node(prob, local_of, owner, level[t], ws, nd.out);
                          }
                        });
    for (int id : level) accepted += static_cast<Index>(nodes[id].out.vecs.size());
    if (options.stop_rank >= 1) {
      if (accepted >= options.stop_rank) {
        result.stopped = true;
        result.Q.resize(m, 0);
        return result;
      }
    }
  }

  // 4. Assemble in post-order (leaves left to right, each separator after its children).
  std::vector<int> order;
  collect_postorder(nodes, 0, order);
  std::vector<const SVec*> all;
  for (int id : order) {
    for (std::size_t i = 0; i < nodes[id].out.vecs.size(); ++i) {
      all.push_back(nodes[id].out.vecs[i].get());
      result.pivots.push_back(nodes[id].out.pivots[i]);
    }
  }
  result.Q = assemble(all, m);
  return result;
}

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

std::vector<Index> reverse_cuthill_mckee_positions(const SpMat& A) {
  const Index n = A.cols();
  DWPLAN_REQUIRE(A.rows() == n, "reverse_cuthill_mckee: matrix is " << A.rows() << "x" << n);
  SpMat S = A;
  SpMat St = A.transpose();
  S = S + St;
  std::vector<std::vector<Index>> adj(n);
  for (Index j = 0; j < n; ++j)
    for (SpMat::InnerIterator it(S, j); it; ++it)
      if (it.index() != j) adj[j].push_back(it.index());
  std::vector<Index> deg(n);
  for (Index j = 0; j < n; ++j) deg[j] = static_cast<Index>(adj[j].size());
  for (auto& a : adj)
    std::sort(a.begin(), a.end(),
              [&](Index x, Index y) { return deg[x] < deg[y] || (deg[x] == deg[y] && x < y); });
  std::vector<Index> order;
  order.reserve(n);
  std::vector<char> seen(n, 0);
  auto bfs = [&](Index start, std::vector<Index>& out) {
    std::deque<Index> queue{start};
    seen[start] = 1;
    while (!queue.empty()) {
      const Index v = queue.front();
      queue.pop_front();
      out.push_back(v);
      for (Index w : adj[v])
        if (!seen[w]) {
          seen[w] = 1;
          queue.push_back(w);
        }
    }
  };
  for (Index s = 0; s < n; ++s) {
    if (seen[s]) continue;
    // Pseudo-peripheral start: the last node of a BFS from s, lowest degree among the last level.
    std::vector<Index> comp;
    bfs(s, comp);
    for (Index v : comp) seen[v] = 0;
    Index start = comp.back();
    std::vector<Index> comp2;
    bfs(start, comp2);
    order.insert(order.end(), comp2.begin(), comp2.end());
  }
  std::vector<Index> pos(n);
  for (Index t = 0; t < n; ++t) pos[order[n - 1 - t]] = t;
  return pos;
}

}  // namespace dwplan::kernels
