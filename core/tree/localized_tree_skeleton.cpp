// The blocked interpolative decomposition of the localized tree (step 1 of
// dwplan/tree/localized_tree.hpp; Cheng, Gimbutas, Martinsson & Rokhlin, SISC 2005, with the
// blocks formed by recursive coordinate bisection) and the parallel sparse products.
#include "localized_tree_skeleton.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <memory>
#include <numeric>

#include "dwplan/error.hpp"

namespace dwplan::detail {
namespace {

/// Columns per task of the parallel products (fixed: the chunking never depends on threads).
constexpr Eigen::Index kProductChunk = 256;

struct LocalId {
  std::vector<std::int64_t> kept;  ///< positions in the candidate list, ascending by K column
  Eigen::MatrixXd X;               ///< kept.size() × candidates
};

/// The ID of K[:, cand] by column-pivoted QR, computed through the Gram matrix H = K_cᵀK_c
/// (candidates × candidates, one sparse product): a pivoted Cholesky of H picks the same pivots
/// and the same R factor as a column-pivoted QR of K_c in exact arithmetic (the remaining
/// diagonal of the Schur complement is the squared remaining column norm), at a cost independent
/// of the functions' support. It stops when the largest remaining column norm is < tau;
/// X = R11⁻¹R12 on the non-pivot columns and the identity on the pivots. Working with squared
/// norms costs half the digits, hence LocalizedTreeOptions::precision ≥ 1e-6 (τ² ≥ 1e-12 · mean
/// squared norm, four digits above round-off).
LocalId interpolate(const SparseMatrixD& K, const std::vector<std::int64_t>& cand, double tau) {
  const Eigen::Index b = static_cast<Eigen::Index>(cand.size());
  SparseMatrixD Kc(K.rows(), b);
  {
    Eigen::Index nnz = 0;
    for (std::int64_t c : cand) nnz += K.outerIndexPtr()[c + 1] - K.outerIndexPtr()[c];
    Kc.reserve(nnz);
    for (Eigen::Index l = 0; l < b; ++l) {
      Kc.startVec(l);
      for (SparseMatrixD::InnerIterator it(K, cand[l]); it; ++it)
        Kc.insertBack(it.index(), l) = it.value();
    }
    Kc.finalize();
  }
  const SparseMatrixD Kt = Kc.transpose();
  Eigen::MatrixXd H = Eigen::MatrixXd(SparseMatrixD(Kt * Kc));

  Eigen::MatrixXd R = Eigen::MatrixXd::Zero(b, b);
  Eigen::VectorXd d = H.diagonal();  // squared remaining column norms
  std::vector<char> used(b, 0);
  std::vector<Eigen::Index> piv;
  const double tau2 = tau * tau;
  for (Eigen::Index s = 0; s < b; ++s) {
    Eigen::Index c = -1;
    for (Eigen::Index l = 0; l < b; ++l)
      if (!used[l] && (c < 0 || d[l] > d[c])) c = l;
    if (c < 0 || d[c] < tau2) break;
    // Row s of R: (H(c, :) − Σ_{i<s} R(i, c) R(i, :)) / sqrt(d_c).
    Eigen::RowVectorXd row = H.row(c);
    if (s > 0) row.noalias() -= R.col(c).head(s).transpose() * R.topRows(s);
    const double rcc = std::sqrt(d[c]);
    R.row(s) = row / rcc;
    used[c] = 1;
    piv.push_back(c);
    for (Eigen::Index l = 0; l < b; ++l)
      if (!used[l]) d[l] -= R(s, l) * R(s, l);
  }
  const Eigen::Index k = static_cast<Eigen::Index>(piv.size());
  Eigen::MatrixXd R11(k, k);
  for (Eigen::Index l = 0; l < k; ++l) R11.col(l) = R.col(piv[l]).head(k);
  Eigen::MatrixXd Xp = R11.triangularView<Eigen::Upper>().solve(R.topRows(k));  // pivot order
  for (Eigen::Index l = 0; l < k; ++l) {  // exact identity on the skeleton
    Xp.col(piv[l]).setZero();
    Xp(l, piv[l]) = 1.0;
  }
  std::vector<Eigen::Index> order(k);
  std::iota(order.begin(), order.end(), Eigen::Index{0});
  std::sort(order.begin(), order.end(),
            [&](Eigen::Index x, Eigen::Index y) { return cand[piv[x]] < cand[piv[y]]; });
  LocalId out;
  out.X.resize(k, b);
  for (Eigen::Index l = 0; l < k; ++l) {
    out.kept.push_back(piv[order[l]]);
    out.X.row(l) = Xp.row(order[l]);
  }
  return out;
}

/// A block of columns interpolated from one skeleton: K[:, cols] ≈ K[:, skel] X.
struct Unit {
  std::vector<std::int64_t> cols, skel;  // skel ascending by K column
  SparseMatrixD X;                       // |skel| × |cols|
};

struct Node {
  std::vector<std::int64_t> cols;  // leaves only
  int left = -1, right = -1;
  std::unique_ptr<Unit> unit;  // set when the node's columns were ID'd as one block
};

/// Recursive coordinate bisection: split along the widest coordinate at the median, ties by
/// index, so the blocks depend on the anchors only.
int bisect(std::vector<std::int64_t> idx, const Eigen::MatrixXd& coords, std::int64_t leaf,
           std::vector<Node>& nodes) {
  const int id = static_cast<int>(nodes.size());
  nodes.emplace_back();
  if (static_cast<std::int64_t>(idx.size()) <= leaf) {
    std::sort(idx.begin(), idx.end());
    nodes[id].cols = std::move(idx);
    return id;
  }
  Eigen::Index axis = 0;
  double widest = -1;
  for (Eigen::Index d = 0; d < coords.cols(); ++d) {
    double lo = coords(idx[0], d), hi = lo;
    for (std::int64_t i : idx) {
      lo = std::min(lo, coords(i, d));
      hi = std::max(hi, coords(i, d));
    }
    if (hi - lo > widest) {
      widest = hi - lo;
      axis = d;
    }
  }
  const auto mid = idx.begin() + static_cast<std::ptrdiff_t>(idx.size() / 2);
  std::nth_element(idx.begin(), mid, idx.end(), [&](std::int64_t x, std::int64_t y) {
    const double cx = coords(x, axis), cy = coords(y, axis);
    return cx < cy || (cx == cy && x < y);
  });
  std::vector<std::int64_t> right(mid, idx.end());
  idx.erase(mid, idx.end());
  const int l = bisect(std::move(idx), coords, leaf, nodes);
  const int r = bisect(std::move(right), coords, leaf, nodes);
  nodes[id].left = l;
  nodes[id].right = r;
  return id;
}

std::unique_ptr<Unit> make_unit(const SparseMatrixD& K, const std::vector<std::int64_t>& cand,
                                double tau) {
  LocalId id = interpolate(K, cand, tau);
  auto u = std::make_unique<Unit>();
  for (std::int64_t p : id.kept) u->skel.push_back(cand[p]);
  u->X = id.X.sparseView(0.0, 0.0);  // the exact zeros of the identity columns only
  return u;
}

void process(int id, std::vector<Node>& nodes, const SparseMatrixD& K, const SkeletonOptions& o) {
  Node& n = nodes[id];
  if (n.left < 0) {
    n.unit = make_unit(K, n.cols, o.tolerance);
    n.unit->cols = n.cols;
    return;
  }
  tbb::parallel_invoke([&] { process(n.left, nodes, K, o); },
                       [&] { process(n.right, nodes, K, o); });
  Unit* L = nodes[n.left].unit.get();
  Unit* R = nodes[n.right].unit.get();
  if (!L || !R) return;
  const std::int64_t kl = static_cast<std::int64_t>(L->skel.size());
  const std::int64_t kr = static_cast<std::int64_t>(R->skel.size());
  if (kl + kr > o.merge_candidates) return;
  std::vector<std::int64_t> cand = L->skel;
  cand.insert(cand.end(), R->skel.begin(), R->skel.end());
  std::unique_ptr<Unit> u = make_unit(K, cand, o.tolerance);
  // Compose: K[:, cols] ≈ K[:, cand] blockdiag(X_L, X_R) ≈ K[:, skel] X_p blockdiag(X_L, X_R).
  const Eigen::Index cl = L->X.cols(), cr = R->X.cols();
  SparseMatrixD stack(kl + kr, cl + cr);
  stack.reserve(L->X.nonZeros() + R->X.nonZeros());
  for (Eigen::Index c = 0; c < cl; ++c) {
    stack.startVec(c);
    for (SparseMatrixD::InnerIterator it(L->X, c); it; ++it)
      stack.insertBack(it.index(), c) = it.value();
  }
  for (Eigen::Index c = 0; c < cr; ++c) {
    stack.startVec(cl + c);
    for (SparseMatrixD::InnerIterator it(R->X, c); it; ++it)
      stack.insertBack(kl + it.index(), cl + c) = it.value();
  }
  stack.finalize();
  u->X = SparseMatrixD(u->X * stack);
  u->cols = L->cols;
  u->cols.insert(u->cols.end(), R->cols.begin(), R->cols.end());
  n.unit = std::move(u);
  nodes[n.left].unit.reset();
  nodes[n.right].unit.reset();
}

void collect(int id, std::vector<Node>& nodes, std::vector<Unit*>& units) {
  Node& n = nodes[id];
  if (n.unit) {
    units.push_back(n.unit.get());
    return;
  }
  collect(n.left, nodes, units);
  collect(n.right, nodes, units);
}

}  // namespace

namespace {
Skeleton one_pass(const SparseMatrixD& K, const Eigen::MatrixXd& coords, const SkeletonOptions& o) {
  const std::int64_t n = K.cols();
  DWPLAN_DEMAND(coords.rows() == n && n > 0, "coords " << coords.rows() << " vs " << n);
  std::vector<Node> nodes;
  std::vector<std::int64_t> all(n);
  std::iota(all.begin(), all.end(), std::int64_t{0});
  nodes.reserve(static_cast<std::size_t>(4 * (n / o.leaf_size + 1)));
  bisect(std::move(all), coords, o.leaf_size, nodes);
  process(0, nodes, K, o);
  std::vector<Unit*> units;
  collect(0, nodes, units);

  Skeleton out;
  for (const Node& nd : nodes) out.leaf_blocks += nd.left < 0 ? 1 : 0;
  out.final_blocks = static_cast<std::int64_t>(units.size());
  for (const Unit* u : units) out.columns.insert(out.columns.end(), u->skel.begin(), u->skel.end());
  std::sort(out.columns.begin(), out.columns.end());
  std::vector<std::int64_t> position(n, -1);
  for (std::size_t k = 0; k < out.columns.size(); ++k)
    position[out.columns[k]] = static_cast<std::int64_t>(k);
  std::vector<Eigen::Triplet<double>> t;
  for (const Unit* u : units)
    for (Eigen::Index c = 0; c < u->X.cols(); ++c)
      for (SparseMatrixD::InnerIterator it(u->X, c); it; ++it)
        t.emplace_back(position[u->skel[it.index()]], u->cols[c], it.value());
  out.X.resize(static_cast<Eigen::Index>(out.columns.size()), n);
  out.X.setFromTriplets(t.begin(), t.end());
  return out;
}

/// The coordinates of pass p: the first two axes turned by kPassAngles[p] (so later passes'
/// bisection planes cross the earlier ones' instead of repeating them); 1-D coordinates are
/// shifted cyclically by the same fraction of a half-turn of their range.
constexpr double kPassAngles[] = {0.0, 0.25, 0.125};  // in half-turns: 0°, 45°, 22.5°
Eigen::MatrixXd turned(const Eigen::MatrixXd& c, double half_turns) {
  Eigen::MatrixXd t = c;
  if (half_turns == 0) return t;
  if (c.cols() >= 2) {
    const double a = half_turns * 3.14159265358979323846;
    t.col(0) = std::cos(a) * c.col(0) + std::sin(a) * c.col(1);
    t.col(1) = std::cos(a) * c.col(1) - std::sin(a) * c.col(0);
  } else {
    const double lo = c.col(0).minCoeff(), hi = c.col(0).maxCoeff();
    for (Eigen::Index i = 0; i < c.rows(); ++i) {
      double x = c(i, 0) + half_turns * (hi - lo);
      if (x > hi) x -= hi - lo;
      t(i, 0) = x;
    }
  }
  return t;
}

}  // namespace

Skeleton blocked_interpolative_decomposition(const SparseMatrixD& K, const Eigen::MatrixXd& coords,
                                             const SkeletonOptions& o) {
  Skeleton out = one_pass(K, coords, o);
  // Later passes (see the header): the skeleton's columns again, blocked across the earlier
  // passes' block boundaries, where nothing compared the columns kept on either side.
  for (int pass = 1;
       pass < 3 && out.final_blocks > 1 &&
       static_cast<double>(out.columns.size()) < o.identity_ratio * static_cast<double>(K.cols());
       ++pass) {
    const std::vector<std::int64_t> s1 = out.columns;
    SparseMatrixD K1(K.rows(), static_cast<Eigen::Index>(s1.size()));
    Eigen::MatrixXd c1(static_cast<Eigen::Index>(s1.size()), coords.cols());
    Eigen::Index nnz = 0;
    for (std::int64_t c : s1) nnz += K.outerIndexPtr()[c + 1] - K.outerIndexPtr()[c];
    K1.reserve(nnz);
    for (std::size_t k = 0; k < s1.size(); ++k) {
      K1.startVec(static_cast<Eigen::Index>(k));
      for (SparseMatrixD::InnerIterator it(K, s1[k]); it; ++it)
        K1.insertBack(it.index(), static_cast<Eigen::Index>(k)) = it.value();
      c1.row(static_cast<Eigen::Index>(k)) = coords.row(s1[k]);
    }
    K1.finalize();
    const Skeleton next = one_pass(K1, turned(c1, kPassAngles[pass]), o);
    out.leaf_blocks += next.leaf_blocks;
    out.final_blocks = next.final_blocks;
    out.columns.clear();
    for (std::int64_t k : next.columns) out.columns.push_back(s1[k]);
    out.X = SparseMatrixD(next.X * out.X);  // K ≈ K_{S1} X1 ≈ K_{S2} X2 X1
  }
  return out;
}

SparseMatrixD parallel_product(const SparseMatrixD& A, const SparseMatrixD& B) {
  const Eigen::Index n = B.cols();
  const Eigen::Index chunks = (n + kProductChunk - 1) / kProductChunk;
  std::vector<SparseMatrixD> parts(static_cast<std::size_t>(chunks));
  tbb::parallel_for(
      tbb::blocked_range<Eigen::Index>(0, chunks, 1),
      [&](const tbb::blocked_range<Eigen::Index>& r) {
        for (Eigen::Index c = r.begin(); c < r.end(); ++c) {
          const Eigen::Index c0 = c * kProductChunk, len = std::min(kProductChunk, n - c0);
          parts[c] = SparseMatrixD(A * B.middleCols(c0, len));
        }
      },
      tbb::simple_partitioner());
  Eigen::Index nnz = 0;
  for (const SparseMatrixD& p : parts) nnz += p.nonZeros();
  SparseMatrixD out(A.rows(), n);
  out.resizeNonZeros(nnz);
  Eigen::Index at = 0, col = 0;
  for (const SparseMatrixD& p : parts) {
    for (Eigen::Index c = 0; c < p.cols(); ++c)
      out.outerIndexPtr()[col++] = at + p.outerIndexPtr()[c];
    std::copy(p.innerIndexPtr(), p.innerIndexPtr() + p.nonZeros(), out.innerIndexPtr() + at);
    std::copy(p.valuePtr(), p.valuePtr() + p.nonZeros(), out.valuePtr() + at);
    at += p.nonZeros();
  }
  out.outerIndexPtr()[n] = at;
  return out;
}

SparseMatrixD drop_relative(const SparseMatrixD& A, double drop) {
  if (drop <= 0) return A;
  SparseMatrixD out = A;
  Eigen::VectorXd colmax = Eigen::VectorXd::Zero(A.cols());
  for (Eigen::Index c = 0; c < A.cols(); ++c)
    for (SparseMatrixD::InnerIterator it(A, c); it; ++it)
      colmax[c] = std::max(colmax[c], std::abs(it.value()));
  out.prune(
      [&](Eigen::Index, Eigen::Index c, double v) { return std::abs(v) >= drop * colmax[c]; });
  return out;
}

Eigen::VectorXd column_norms(const SparseMatrixD& A) {
  Eigen::VectorXd out(A.cols());
  for (Eigen::Index c = 0; c < A.cols(); ++c) {
    double s = 0;
    for (SparseMatrixD::InnerIterator it(A, c); it; ++it) s += it.value() * it.value();
    out[c] = std::sqrt(s);
  }
  return out;
}

}  // namespace dwplan::detail
