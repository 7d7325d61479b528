// Algorithm 3 lines 1–12 on the localized tree (dwplan/local/localized_local_planner.hpp): the
// options, the wavelet dictionary, P* and p₁ from v̂ in the log domain, and the full-resolution
// occupancy.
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
  DWPLAN_REQUIRE(threads >= 0, "threads = " << threads << " must be >= 0 (0 = all cores)");
}

LocalizedWaveletDictionary localized_wavelet_dictionary(const LocalizedTree& tree, int level) {
  DWPLAN_REQUIRE(
      level >= 0 && level <= tree.levels(),
      "level = " << level << " is out of range: the tree has levels 0 … " << tree.levels());
  LocalizedWaveletDictionary out;
  out.level = level;
  out.level_offset.assign(static_cast<std::size_t>(level) + 1, 0);
  std::vector<SparseMatrixD> blocks;
  std::int64_t columns = 0, nnz = 0;
  for (int j = 0; j < level; ++j) {
    out.level_offset[static_cast<std::size_t>(j)] = columns;
    const std::vector<std::int64_t>& idx = tree.wavelet_indices(j);
    const std::vector<std::int64_t>& anchors = tree.anchors(j);
    for (std::int64_t c : idx) {
      out.ids.push_back({j, c});
      out.anchors.push_back(anchors[static_cast<std::size_t>(c)]);
    }
    blocks.push_back(tree.wavelet_functions(j));
    columns += blocks.back().cols();
    nnz += blocks.back().nonZeros();
  }
  out.level_offset[static_cast<std::size_t>(level)] = columns;
  out.psi.resize(tree.states(), columns);
  out.psi.reserve(nnz);
  Eigen::Index col = 0;
  for (const SparseMatrixD& b : blocks)
    for (Eigen::Index c = 0; c < b.cols(); ++c, ++col) {
      out.psi.startVec(col);
      for (SparseMatrixD::InnerIterator it(b, c); it; ++it)
        out.psi.insertBack(it.row(), col) = it.value();
    }
  out.psi.finalize();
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

}  // namespace dwplan
