// The optimal chain P* (Alg. 3 line 1, eq. opt_pi), the first step (eq. opt_tran1), the
// occupancy d at full resolution (eq. opt_tran2) and in the compressed domain through
// P̄* = Φ_lᵀ (P*)^{2^l} Φ_l (Alg. 3 lines 3–10).
#include "dwplan/local/occupancy.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <vector>

#include "dwplan/error.hpp"
#include "dwplan/kernels/parallel.hpp"
#include "dwplan/planning/linear_operator.hpp"
#include "dwplan/planning/plan_assembly.hpp"
#include "local_internal.hpp"

namespace dwplan {
namespace {

// Columns of Φ_l propagated together (fixed, never derived from the thread count).
constexpr std::int64_t kBlock = 8;
using detail::kMaxLevel;
using detail::seconds_since;

void require_positive_z(const Eigen::VectorXd& z, const char* where) {
  for (Eigen::Index n = 0; n < z.size(); ++n)
    DWPLAN_REQUIRE(std::isfinite(z[n]) && z[n] > 0,
                   where << ": z[" << n << "] = " << z[n] << " must be finite and > 0");
}

// d = (1/K) Σ_{t=1}^{K} p_t, p_{t+1} = A p_t (A = the transposed chain, row-major), p_1 = p1.
// The one routine behind both occupancies, so l = 0 gives the same bits as the full one.
Eigen::VectorXd accumulate_occupancy(const TransitionMatrix& transposed, const Eigen::VectorXd& p1,
                                     int steps, int threads) {
  const SparseOperator op(transposed, threads);
  const double inv = 1.0 / static_cast<double>(steps);
  Eigen::VectorXd p = p1, next(p1.size());
  Eigen::VectorXd d = p * inv;
  for (int t = 2; t <= steps; ++t) {
    op.perform_op(p.data(), next.data());
    p.swap(next);
    d += p * inv;
  }
  return d;
}

TransitionMatrix transposed_row_major(const TransitionMatrix& A) {
  TransitionMatrix t = A.transpose();
  t.makeCompressed();
  return t;
}

}  // namespace

OptimalTransition optimal_transition(const TransitionMatrix& P, const Eigen::VectorXd& z) {
  DWPLAN_REQUIRE(P.rows() == P.cols() && P.rows() > 0, "optimal_transition: P is "
                                                           << P.rows() << " x " << P.cols()
                                                           << ", must be square and nonempty");
  DWPLAN_REQUIRE(z.size() == P.rows(), "optimal_transition: z has " << z.size() << " values for "
                                                                    << P.rows() << " states");
  require_positive_z(z, "optimal_transition");
  OptimalTransition out;
  out.P_star = P;
  out.P_star.makeCompressed();
  out.expected_z.resize(P.rows());
  const auto* outer = out.P_star.outerIndexPtr();
  const auto* inner = out.P_star.innerIndexPtr();
  double* values = out.P_star.valuePtr();
  for (Eigen::Index n = 0; n < P.rows(); ++n) {
    double pz = 0;
    for (auto k = outer[n]; k < outer[n + 1]; ++k) {
      DWPLAN_REQUIRE(std::isfinite(values[k]) && values[k] >= 0,
                     "optimal_transition: P(" << n << ", " << inner[k] << ") = " << values[k]
                                              << " must be finite and >= 0");
      pz += values[k] * z[inner[k]];
    }
    DWPLAN_REQUIRE(pz > 0 && std::isfinite(pz), "optimal_transition: (P z)["
                                                    << n << "] = " << pz << " must be > 0 (row "
                                                    << n << " of P is empty?)");
    out.expected_z[n] = pz;
    for (auto k = outer[n]; k < outer[n + 1]; ++k) values[k] = values[k] * z[inner[k]] / pz;
  }
  out.P_star_t = transposed_row_major(out.P_star);
  return out;
}

Eigen::VectorXd optimal_first_step(const Eigen::SparseVector<double>& p_passive,
                                   const Eigen::VectorXd& z) {
  DWPLAN_REQUIRE(p_passive.size() == z.size(), "optimal_first_step: the passive row has "
                                                   << p_passive.size() << " entries, z has "
                                                   << z.size());
  require_positive_z(z, "optimal_first_step");
  Eigen::VectorXd p = Eigen::VectorXd::Zero(z.size());
  double sum = 0;
  for (Eigen::SparseVector<double>::InnerIterator it(p_passive); it; ++it) {
    DWPLAN_REQUIRE(std::isfinite(it.value()) && it.value() >= 0,
                   "optimal_first_step: p(x_" << it.index() << " | x_cur) = " << it.value()
                                              << " must be finite and >= 0");
    p[it.index()] = it.value() * z[it.index()];
    sum += p[it.index()];
  }
  DWPLAN_REQUIRE(sum > 0 && std::isfinite(sum),
                 "optimal_first_step: Σ p(x|x_cur) z(x) = " << sum << " must be > 0");
  return p / sum;
}

Eigen::VectorXd occupancy_full(const OptimalTransition& opt, const Eigen::VectorXd& p1, int k_lp,
                               int threads) {
  DWPLAN_REQUIRE(p1.size() == opt.P_star.rows(), "occupancy_full: p1 has "
                                                     << p1.size() << " values for "
                                                     << opt.P_star.rows() << " states");
  DWPLAN_REQUIRE(p1.allFinite(), "occupancy_full: p1 holds NaN or Inf");
  DWPLAN_REQUIRE(k_lp >= 1, "occupancy_full: k_lp = " << k_lp << " must be >= 1");
  DWPLAN_REQUIRE(threads >= 0, "occupancy_full: threads = " << threads << " must be >= 0");
  return accumulate_occupancy(opt.P_star_t, p1, k_lp, threads);
}

CompressedOptimalChain compress_optimal_chain(const DiffusionWaveletTree& tree,
                                              const OptimalTransition& opt, int level,
                                              int threads) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::int64_t N = opt.P_star.rows();
  DWPLAN_REQUIRE(tree.states() == N, "compress_optimal_chain: the tree has "
                                         << tree.states() << " states, P* has " << N);
  DWPLAN_REQUIRE(level >= 0 && level <= tree.levels() && level <= kMaxLevel,
                 "compress_optimal_chain: level l = " << level << " must be in [0, "
                                                      << std::min(tree.levels(), kMaxLevel) << "]");
  DWPLAN_REQUIRE(threads >= 0, "compress_optimal_chain: threads = " << threads << " must be >= 0");
  CompressedOptimalChain out;
  out.level = level;
  out.steps = 1 << level;
  if (level == 0) {  // Φ_0 = I: P̄* = P* itself (bit for bit)
    out.P_bar = opt.P_star;
    out.P_bar_t = opt.P_star_t;
    out.propagated_nnz = opt.P_star.nonZeros();
    out.seconds = seconds_since(t0);
    return out;
  }
  const SparseMatrixD& phi = tree.scaling_functions(level);  // |X| × |X_l|, column-major
  const TransitionMatrix phi_rows = phi;                     // row access for Φ_lᵀ y
  const std::int64_t L = phi.cols();
  // Column c of P̄* = Φ_lᵀ (P*)^{2^l} φ_c. (P*) x is a scatter over the columns of P*, i.e. the
  // rows of P_star_t. Columns are propagated kBlock at a time (one task per block, a fixed
  // partition): the block's values live in a dense |X| × kBlock row-major array restricted to the
  // union of the columns' supports. An entry outside a column's own support holds +0 and adds
  // exactly nothing, so every column gets the bits it would get alone, for any thread count.
  Eigen::MatrixXd columns(L, L);
  std::vector<std::int64_t> support_size(static_cast<std::size_t>(L), 0);
  const auto* t_outer = opt.P_star_t.outerIndexPtr();
  const auto* t_inner = opt.P_star_t.innerIndexPtr();
  const double* t_values = opt.P_star_t.valuePtr();
  const std::int64_t blocks = (L + kBlock - 1) / kBlock;
  kernels::parallel_for_chunks(blocks, 1, threads, [&](std::int64_t b, std::int64_t e) {
    std::vector<double> a(static_cast<std::size_t>(N * kBlock), 0.0), next(a.size(), 0.0);
    std::vector<char> mark(static_cast<std::size_t>(N), 0);
    std::vector<std::int64_t> supp, next_supp;
    for (std::int64_t blk = b; blk < e; ++blk) {
      const std::int64_t c0 = blk * kBlock, width = std::min<std::int64_t>(kBlock, L - c0);
      supp.clear();
      for (std::int64_t j = 0; j < width; ++j)
        for (SparseMatrixD::InnerIterator it(phi, c0 + j); it; ++it) {
          const std::int64_t n = it.index();
          if (!mark[n]) {
            mark[n] = 1;
            supp.push_back(n);
          }
          a[n * kBlock + j] = it.value();
        }
      for (const std::int64_t n : supp) mark[n] = 0;
      std::sort(supp.begin(), supp.end());
      for (int step = 0; step < out.steps; ++step) {
        next_supp.clear();
        for (const std::int64_t m : supp) {
          double* xm = &a[m * kBlock];
          for (auto k = t_outer[m]; k < t_outer[m + 1]; ++k) {
            const std::int64_t n = t_inner[k];
            if (!mark[n]) {
              mark[n] = 1;
              next_supp.push_back(n);
            }
            const double v = t_values[k];
            double* yn = &next[n * kBlock];
            for (std::int64_t j = 0; j < kBlock; ++j) yn[j] += v * xm[j];
          }
          for (std::int64_t j = 0; j < kBlock; ++j) xm[j] = 0;
        }
        for (const std::int64_t n : next_supp) mark[n] = 0;
        a.swap(next);
        supp.swap(next_supp);
      }
      // P̄*(:, c) = Φ_lᵀ y_c over the support of the block, in index order (fixed order).
      std::sort(supp.begin(), supp.end());
      Eigen::MatrixXd block = Eigen::MatrixXd::Zero(L, kBlock);
      for (const std::int64_t n : supp) {
        double* yn = &a[n * kBlock];
        for (TransitionMatrix::InnerIterator it(phi_rows, n); it; ++it)
          for (std::int64_t j = 0; j < kBlock; ++j) block(it.index(), j) += it.value() * yn[j];
        for (std::int64_t j = 0; j < width; ++j)
          if (yn[j] != 0) ++support_size[static_cast<std::size_t>(c0 + j)];
        for (std::int64_t j = 0; j < kBlock; ++j) yn[j] = 0;
      }
      columns.middleCols(c0, width) = block.leftCols(width);
    }
  });
  out.propagated_nnz = std::accumulate(support_size.begin(), support_size.end(), std::int64_t{0});
  DWPLAN_DEMAND(columns.allFinite(), "P̄* at level " << level << " holds NaN or Inf");
  out.P_bar = columns.sparseView(0.0, 0.0);  // keeps every nonzero
  out.P_bar.makeCompressed();
  out.P_bar_t = transposed_row_major(out.P_bar);
  out.seconds = seconds_since(t0);
  return out;
}

Eigen::VectorXd occupancy_compressed(const DiffusionWaveletTree& tree,
                                     const CompressedOptimalChain& chain, const Eigen::VectorXd& p1,
                                     int k_lp, int threads) {
  const std::int64_t N = tree.states();
  DWPLAN_REQUIRE(p1.size() == N,
                 "occupancy_compressed: p1 has " << p1.size() << " values for " << N << " states");
  DWPLAN_REQUIRE(p1.allFinite(), "occupancy_compressed: p1 holds NaN or Inf");
  DWPLAN_REQUIRE(chain.level >= 0 && chain.level <= tree.levels() &&
                     chain.P_bar_t.rows() == tree.dim(chain.level),
                 "occupancy_compressed: the compressed chain (level "
                     << chain.level << ", " << chain.P_bar_t.rows()
                     << " abstract states) does not belong to this tree");
  DWPLAN_REQUIRE(k_lp > 0 && k_lp % chain.steps == 0,
                 "occupancy_compressed: k_lp = " << k_lp << " must be a positive multiple of 2^l = "
                                                 << chain.steps << " (l = " << chain.level << ")");
  DWPLAN_REQUIRE(threads >= 0, "occupancy_compressed: threads = " << threads << " must be >= 0");
  const int K = k_lp / chain.steps;
  if (chain.level == 0) return accumulate_occupancy(chain.P_bar_t, p1, K, threads);
  const SparseMatrixD& phi = tree.scaling_functions(chain.level);
  const Eigen::VectorXd p_bar = phi.transpose() * p1;  // Alg. 3 line 3 (p̄ = p Φ_l)
  const Eigen::VectorXd d_bar = accumulate_occupancy(chain.P_bar_t, p_bar, K, threads);
  return phi * d_bar;  // Alg. 3 line 10 (d = d̄ Φ_lᵀ)
}

Eigen::VectorXd occupancy_compressed(const DiffusionWaveletTree& tree, const OptimalTransition& opt,
                                     const Eigen::VectorXd& p1, int level, int k_lp, int threads) {
  DWPLAN_REQUIRE(
      level >= 0 && level <= kMaxLevel && k_lp > 0 && k_lp % (1 << level) == 0,
      "occupancy_compressed: k_lp = " << k_lp << " must be a positive multiple of 2^l = "
                                      << (level >= 0 && level <= kMaxLevel ? 1 << level : -1)
                                      << " (l = " << level << ")");
  return occupancy_compressed(tree, compress_optimal_chain(tree, opt, level, threads), p1, k_lp,
                              threads);
}

}  // namespace dwplan
