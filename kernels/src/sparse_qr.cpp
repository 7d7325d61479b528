// The blocked driver of the rank-revealing sparse QR (paper Algorithm 1, line 2; see
// dwplan/kernels/sparse_qr.hpp): spatial column blocks (a k-d bisection), separator columns, and
// the bottom-up, depth-parallel run of a node engine (qr_gram_schmidt.cpp, qr_spqr.cpp).
#include "dwplan/kernels/sparse_qr.hpp"

#include <tbb/enumerable_thread_specific.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <utility>

#include "dwplan/error.hpp"
#include "dwplan/kernels/parallel.hpp"
#include "qr_node.hpp"

namespace dwplan::kernels {
namespace {

using namespace detail;  // the node problem and its types (qr_node.hpp)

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

}  // namespace dwplan::kernels
