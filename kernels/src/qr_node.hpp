#pragma once
// The node problem of the blocked sparse QR (dwplan/kernels/sparse_qr.hpp, paper Algorithm 1
// line 2) and the pieces both engines share: sparse vectors, the per-thread workspace, and the
// modified Gram–Schmidt residual against a node's subtree. Private to kernels/src.
#include <Eigen/SparseCore>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <vector>

namespace dwplan::kernels::detail {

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

/// Q with the vectors `vecs` as columns (m rows), in the given order.
inline SpMat assemble(const std::vector<const SVec*>& vecs, Index m) {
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
// The engines (the exact rule of each: dwplan/kernels/sparse_qr.hpp). Each appends the node's
// accepted vectors and their pivots to `out`.

/// Engine 1: pivoted Gram–Schmidt (qr_gram_schmidt.cpp). local_of / owner: each column's index
/// in p.cols and the node that owns it (only node_id's columns are downdated).
void gram_schmidt_node(const NodeProblem& p, const std::vector<Index>& local_of,
                       const std::vector<int>& owner, int node_id, Workspace& ws, NodeOutput& out);

/// Engine 2: SuiteSparseQR on the projected columns (qr_spqr.cpp).
void spqr_node(const NodeProblem& p, Workspace& ws, NodeOutput& out);

}  // namespace dwplan::kernels::detail
