// Algorithm 3 lines 1–12 on the localized tree (dwplan/local/localized_local_planner.hpp): the
// options, the wavelet dictionary, P* and p₁ from v̂ in the log domain, and the full-resolution
// occupancy (every state, or on its support).
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "dwplan/error.hpp"
#include "dwplan/kernels/parallel.hpp"
#include "dwplan/local/localized_local_planner.hpp"

namespace dwplan {

void LocalizedLocalOptions::validate() const {
  DWPLAN_REQUIRE(k_lp >= 0, "k_lp = " << k_lp << " must be >= 0 (0 = 4 * 2^l)");
  DWPLAN_REQUIRE(top_k >= 0, "top_k = " << top_k << " must be >= 0 (0 = max_share * |X|)");
  DWPLAN_REQUIRE(score_threshold > 0 && score_threshold <= 1,
                 "score_threshold = " << score_threshold << " must be in (0, 1]");
  DWPLAN_REQUIRE(max_share > 0 && max_share <= 1,
                 "max_share = " << max_share << " must be in (0, 1]");
  DWPLAN_REQUIRE(tolerance > 0 && std::isfinite(tolerance),
                 "tolerance = " << tolerance << " must be finite and > 0");
  DWPLAN_REQUIRE(max_iterations >= 1, "max_iterations = " << max_iterations << " must be >= 1");
  DWPLAN_REQUIRE(max_refactorizations >= 0,
                 "max_refactorizations = " << max_refactorizations << " must be >= 0");
  DWPLAN_REQUIRE(dense_max_size >= 0 && dense_max_size <= 3000,
                 "dense_max_size = " << dense_max_size << " must be in [0, 3000]");
  DWPLAN_REQUIRE(rank_tolerance >= 0 && rank_tolerance <= 1e-3,
                 "rank_tolerance = " << rank_tolerance << " must be in [0, 1e-3]");
  DWPLAN_REQUIRE(z_floor > 0 && z_floor < 1, "z_floor = " << z_floor << " must be in (0, 1)");
  DWPLAN_REQUIRE(occupancy_drop >= 0 && occupancy_drop <= 1e-6,
                 "occupancy_drop = " << occupancy_drop << " must be in [0, 1e-6]");
  DWPLAN_REQUIRE(threads >= 0, "threads = " << threads << " must be >= 0 (0 = all cores)");
}

LocalizedWaveletDictionary localized_wavelet_dictionary(const LocalizedTree& tree, int level,
                                                        bool functions) {
  DWPLAN_REQUIRE(
      level >= 0 && level <= tree.levels(),
      "level = " << level << " is out of range: the tree has levels 0 … " << tree.levels());
  LocalizedWaveletDictionary out;
  out.level = level;
  out.level_offset.assign(static_cast<std::size_t>(level) + 1, 0);
  // Ψ_j = Φ_j[:, wavelet_indices(j)], copied straight from the stored Φ_j into the compressed
  // arrays of one matrix (tree.wavelet_functions(j) would copy every level once more: depth 3,
  // 70 ms of a 0.19 s setup).
  std::int64_t columns = 0, nnz = 0;
  for (int j = 0; j < level; ++j) {
    const SparseMatrixD& phi = tree.scaling_functions(j);
    DWPLAN_DEMAND(phi.isCompressed(), "Phi_" << j << " is not compressed");
    out.level_offset[static_cast<std::size_t>(j)] = columns;
    for (std::int64_t c : tree.wavelet_indices(j))
      nnz += functions ? phi.outerIndexPtr()[c + 1] - phi.outerIndexPtr()[c] : 0;
    columns += static_cast<std::int64_t>(tree.wavelet_indices(j).size());
  }
  out.level_offset[static_cast<std::size_t>(level)] = columns;
  out.ids.reserve(static_cast<std::size_t>(columns));
  out.anchors.reserve(static_cast<std::size_t>(columns));
  if (!functions) {
    for (int j = 0; j < level; ++j)
      for (std::int64_t c : tree.wavelet_indices(j)) {
        out.ids.push_back({j, c});
        out.anchors.push_back(tree.anchors(j)[static_cast<std::size_t>(c)]);
      }
    out.psi.resize(tree.states(), 0);
    return out;
  }
  out.psi.resize(tree.states(), columns);
  out.psi.resizeNonZeros(nnz);
  SparseMatrixD::StorageIndex* outer = out.psi.outerIndexPtr();
  SparseMatrixD::StorageIndex* inner = out.psi.innerIndexPtr();
  double* values = out.psi.valuePtr();
  std::int64_t col = 0, pos = 0;
  outer[0] = 0;
  for (int j = 0; j < level; ++j) {
    const SparseMatrixD& phi = tree.scaling_functions(j);
    const std::vector<std::int64_t>& anchors = tree.anchors(j);
    for (std::int64_t c : tree.wavelet_indices(j)) {
      out.ids.push_back({j, c});
      out.anchors.push_back(anchors[static_cast<std::size_t>(c)]);
      const auto b = phi.outerIndexPtr()[c], e = phi.outerIndexPtr()[c + 1];
      std::copy(phi.innerIndexPtr() + b, phi.innerIndexPtr() + e, inner + pos);
      std::copy(phi.valuePtr() + b, phi.valuePtr() + e, values + pos);
      pos += e - b;
      outer[++col] = static_cast<SparseMatrixD::StorageIndex>(pos);
    }
  }
  return out;
}

TransitionMatrix optimal_transition_transposed(const TransitionMatrix& P,
                                               const Eigen::VectorXd& v_hat) {
  DWPLAN_REQUIRE(P.rows() == P.cols(),
                 "P is " << P.rows() << " x " << P.cols() << ": it must be square");
  DWPLAN_REQUIRE(v_hat.size() == P.rows(),
                 "v_hat has " << v_hat.size() << " entries, P has " << P.rows() << " states");
  DWPLAN_REQUIRE(v_hat.allFinite(), "v_hat must be finite");
  // P*_nm = P_nm e^{−(v̂_m − c_n)} / Σ_m' P_nm' e^{−(v̂_m' − c_n)}, c_n = min over row n: the
  // largest factor is 1, so the normalizer is ≥ that entry of P and never underflows to 0.
  TransitionMatrix star = P;
  for (Eigen::Index n = 0; n < star.outerSize(); ++n) {
    double c = std::numeric_limits<double>::infinity();
    for (TransitionMatrix::InnerIterator it(star, n); it; ++it)
      if (it.value() > 0) c = std::min(c, v_hat[it.col()]);
    double sum = 0;
    for (TransitionMatrix::InnerIterator it(star, n); it; ++it) {
      it.valueRef() = it.value() > 0 ? it.value() * std::exp(-(v_hat[it.col()] - c)) : 0.0;
      sum += it.valueRef();
    }
    DWPLAN_REQUIRE(sum > 0, "row " << n << " of P has no positive entry");
    for (TransitionMatrix::InnerIterator it(star, n); it; ++it) it.valueRef() /= sum;
  }
  return TransitionMatrix(star.transpose());
}

Eigen::VectorXd optimal_first_step_from_values(const Eigen::SparseVector<double>& p_passive,
                                               const Eigen::VectorXd& v_hat) {
  DWPLAN_REQUIRE(p_passive.size() == v_hat.size(),
                 "p_passive has " << p_passive.size() << " entries, v_hat has " << v_hat.size());
  double c = std::numeric_limits<double>::infinity(), mass = 0;
  for (Eigen::SparseVector<double>::InnerIterator it(p_passive); it; ++it) {
    DWPLAN_REQUIRE(std::isfinite(it.value()) && it.value() >= 0,
                   "p_passive[" << it.index() << "] = " << it.value() << " must be finite, >= 0");
    if (it.value() > 0) c = std::min(c, v_hat[it.index()]);
    mass += it.value();
  }
  DWPLAN_REQUIRE(mass > 0, "p_passive must have a positive sum");
  Eigen::VectorXd p1 = Eigen::VectorXd::Zero(v_hat.size());
  for (Eigen::SparseVector<double>::InnerIterator it(p_passive); it; ++it)
    if (it.value() > 0) p1[it.index()] = it.value() * std::exp(-(v_hat[it.index()] - c));
  return p1 / p1.sum();
}

Eigen::VectorXd occupancy_from_transposed(const TransitionMatrix& P_star_t,
                                          const Eigen::VectorXd& p1, int k_lp, int threads) {
  DWPLAN_REQUIRE(k_lp >= 1, "k_lp = " << k_lp << " must be >= 1");
  DWPLAN_REQUIRE(p1.size() == P_star_t.rows(),
                 "p1 has " << p1.size() << " entries, P* has " << P_star_t.rows() << " states");
  Eigen::VectorXd p = p1, next(p1.size()), sum = p1;
  const auto step = [&](std::int64_t b, std::int64_t e) {
    // Row n of (P*)ᵀ gathers the mass arriving at n: each row by one task, in a fixed order.
    for (std::int64_t n = b; n < e; ++n) {
      double acc = 0;
      for (TransitionMatrix::InnerIterator it(P_star_t, n); it; ++it)
        acc += it.value() * p[it.col()];
      next[n] = acc;
    }
  };
  // Small chains step serially: a task arena per step costs more than the step (depth 2, 8,192
  // steps: seconds). The bits are the same either way.
  const bool parallel = P_star_t.nonZeros() >= 2000000;
  for (int k = 1; k < k_lp; ++k) {
    if (parallel)
      kernels::parallel_for_chunks(p.size(), 4096, threads, step);
    else
      step(0, p.size());
    p.swap(next);
    sum += p;
  }
  return sum / static_cast<double>(k_lp);
}

SparseOccupancy occupancy_on_support(const TransitionMatrix& P_star_t, const TransitionMatrix& P,
                                     const Eigen::VectorXd& p1, int k_lp, double drop_tolerance) {
  DWPLAN_REQUIRE(k_lp >= 1, "k_lp = " << k_lp << " must be >= 1");
  DWPLAN_REQUIRE(P_star_t.rows() == P_star_t.cols() && P.rows() == P_star_t.rows() &&
                     P.cols() == P_star_t.rows(),
                 "P* is " << P_star_t.rows() << " x " << P_star_t.cols() << ", P " << P.rows()
                          << " x " << P.cols() << ": both must be square and of one size");
  DWPLAN_REQUIRE(p1.size() == P_star_t.rows(),
                 "p1 has " << p1.size() << " entries, P* has " << P_star_t.rows() << " states");
  DWPLAN_REQUIRE(drop_tolerance >= 0 && drop_tolerance < 1,
                 "drop_tolerance = " << drop_tolerance << " must be in [0, 1)");
  const Eigen::Index n = p1.size();
  SparseOccupancy out;
  out.d = Eigen::VectorXd::Zero(n);
  // `rows`: the states whose row of (P*)ᵀ is gathered each step, the support of p_k and its
  // successors. It only grows: a state joins when it is a successor of one that carries mass
  // (`expanded`), and stays (a state whose mass was dropped costs its row, not a search).
  // Gathering rows of (P*)ᵀ reads them contiguously, without marking per entry (a push along
  // P*'s rows with that bookkeeping: 2.5x the every-state cost per entry, measured at depth 3).
  std::vector<Eigen::Index> rows;
  std::vector<char> in_rows(static_cast<std::size_t>(n), 0), expanded(in_rows);
  Eigen::VectorXd p = Eigen::VectorXd::Zero(n), next = Eigen::VectorXd::Zero(n);
  const auto expand = [&](Eigen::Index m) {
    expanded[static_cast<std::size_t>(m)] = 1;
    for (TransitionMatrix::InnerIterator it(P, m); it; ++it)
      if (!in_rows[static_cast<std::size_t>(it.col())]) {
        in_rows[static_cast<std::size_t>(it.col())] = 1;
        rows.push_back(it.col());
      }
  };
  DWPLAN_DEMAND(P_star_t.isCompressed(), "P* is not compressed");
  const auto* outer = P_star_t.outerIndexPtr();
  const auto* inner = P_star_t.innerIndexPtr();
  const double* values = P_star_t.valuePtr();
  std::int64_t support = 0;
  for (Eigen::Index m = 0; m < n; ++m)
    if (p1[m] != 0) {
      p[m] = p1[m];
      out.d[m] = p1[m];
      ++support;
    }
  for (Eigen::Index m = 0; m < n; ++m)  // p₁'s states too: their rows reset p there
    if (p1[m] != 0 && !in_rows[static_cast<std::size_t>(m)]) {
      in_rows[static_cast<std::size_t>(m)] = 1;
      rows.push_back(m);
    }
  for (Eigen::Index m = 0; m < n; ++m)
    if (p1[m] != 0) expand(m);
  out.max_support = support;
  for (int k = 1; k < k_lp; ++k) {
    // p_{k+1}[t] = Σ_m (P*)ᵀ_tm p_k[m] (eq. opt_tran2) for t in `rows`: every successor of the
    // support of p_k is there. One thread, in the order of `rows`, which the previous steps fix:
    // the bits do not depend on LocalizedLocalOptions::threads.
    double mass = 0;
    for (Eigen::Index t : rows) {
      // Four partial sums: one chain of dependent additions would bound the row at the add
      // latency (depth 3: 2 cycles per entry measured, 45 ms of 1,024 steps).
      const auto b = outer[t], e = outer[t + 1];
      double a0 = 0, a1 = 0, a2 = 0, a3 = 0;
      auto i = b;
      for (; i + 4 <= e; i += 4) {
        a0 += values[i] * p[inner[i]];
        a1 += values[i + 1] * p[inner[i + 1]];
        a2 += values[i + 2] * p[inner[i + 2]];
        a3 += values[i + 3] * p[inner[i + 3]];
      }
      for (; i < e; ++i) a0 += values[i] * p[inner[i]];
      const double acc = (a0 + a1) + (a2 + a3);
      next[t] = acc;
      mass += acc;
    }
    const double floor = drop_tolerance * mass;
    support = 0;
    const std::size_t known = rows.size();  // expand() appends; the new rows hold no mass yet
    for (std::size_t i = 0; i < known; ++i) {
      const Eigen::Index t = rows[i];
      double x = next[t];
      if (x != 0 && x <= floor) {
        out.dropped_mass += x;
        x = 0;
      }
      p[t] = x;
      if (x != 0) {
        out.d[t] += x;
        ++support;
        if (!expanded[static_cast<std::size_t>(t)]) expand(t);
      }
    }
    out.max_support = std::max(out.max_support, support);
  }
  out.d /= static_cast<double>(k_lp);
  return out;
}

}  // namespace dwplan
