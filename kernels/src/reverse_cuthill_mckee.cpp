// Reverse Cuthill–McKee order of a symmetrized sparsity pattern
// (dwplan/kernels/reverse_cuthill_mckee.hpp): BFS from a pseudo-peripheral node per component.
#include "dwplan/kernels/reverse_cuthill_mckee.hpp"

#include <algorithm>
#include <deque>
#include <vector>

#include "dwplan/error.hpp"

namespace dwplan::kernels {
namespace {

using SpMat = Eigen::SparseMatrix<double>;
using Index = std::int64_t;

}  // namespace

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
