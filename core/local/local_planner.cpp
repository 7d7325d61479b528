#include "dwplan/local/local_planner.hpp"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <numeric>
#include <sstream>
#include <utility>

#include "dwplan/error.hpp"
#include "dwplan/kernels/parallel.hpp"
#include "dwplan/planning/linear_operator.hpp"
#include "dwplan/planning/plan_assembly.hpp"

namespace dwplan {
namespace {

// Columns of Φ_l propagated together (fixed, never derived from the thread count).
constexpr std::int64_t kBlock = 8;
// Dictionary columns per parallel task in the scores.
constexpr std::int64_t kScoreGrain = 256;
constexpr int kMaxLevel = 20;  // 2^l fine steps per compressed step

using detail::seconds_since;

// The Galerkin matrix M = Bᵀ (Q P B) of an eigenproblem on the basis B (Alg. 3 line 13, and the
// region problems): sparse products in a fixed (serial) order, never |X| × |X| dense.
TransitionMatrix galerkin_matrix(const TransitionMatrix& P, const Task& task,
                                 const SparseMatrixD& B) {
  const TransitionMatrix qp = qp_matrix(P, task.weights());
  const SparseMatrixD qpb = qp * B;
  const SparseMatrixD Bt = B.transpose();
  return TransitionMatrix(Bt * qpb);
}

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

const char* to_string(WaveletSelection selection) {
  return selection == WaveletSelection::top_k ? "top_k" : "threshold";
}

WaveletSelection parse_wavelet_selection(const std::string& name) {
  if (name == "top_k") return WaveletSelection::top_k;
  if (name == "threshold") return WaveletSelection::threshold;
  std::ostringstream message;
  message << "wavelet selection '" << name << "' is not one of: top_k, threshold";
  throw InputError(message.str());
}

void LocalPlanOptions::validate() const {
  DWPLAN_REQUIRE(region_mass > 0 && region_mass <= 1,
                 "LocalPlanOptions.region_mass = " << region_mass << " must be in (0, 1]");
  DWPLAN_REQUIRE(
      max_region_share > 0 && max_region_share <= 1,
      "LocalPlanOptions.max_region_share = " << max_region_share << " must be in (0, 1]");
  DWPLAN_REQUIRE(
      stationary_share >= 0 && stationary_share < 1,
      "LocalPlanOptions.stationary_share = " << stationary_share << " must be in [0, 1) (0 = off)");
  DWPLAN_REQUIRE(k_lp >= 0,
                 "LocalPlanOptions.k_lp = " << k_lp << " must be >= 0 (0 = the default 4 * 2^l)");
  DWPLAN_REQUIRE(selection == WaveletSelection::top_k || selection == WaveletSelection::threshold,
                 "LocalPlanOptions.selection = " << static_cast<int>(selection)
                                                 << " is not top_k or threshold");
  DWPLAN_REQUIRE(top_k >= 0,
                 "LocalPlanOptions.top_k = " << top_k << " must be >= 0 (0 = the default)");
  DWPLAN_REQUIRE(std::isfinite(score_threshold) && score_threshold > 0 && score_threshold <= 1,
                 "LocalPlanOptions.score_threshold = " << score_threshold << " must be in (0, 1]");
  DWPLAN_REQUIRE(max_wavelets >= 0,
                 "LocalPlanOptions.max_wavelets = " << max_wavelets << " must be >= 0");
  DWPLAN_REQUIRE(std::isfinite(tolerance) && tolerance > 0,
                 "LocalPlanOptions.tolerance = " << tolerance << " must be > 0");
  DWPLAN_REQUIRE(max_iterations >= 1,
                 "LocalPlanOptions.max_iterations = " << max_iterations << " must be >= 1");
  DWPLAN_REQUIRE(dense_max_size >= 0 && dense_max_size <= 3000,
                 "LocalPlanOptions.dense_max_size = " << dense_max_size << " must be in [0, 3000]");
  DWPLAN_REQUIRE(z_floor > 0 && z_floor < 1,
                 "LocalPlanOptions.z_floor = " << z_floor << " must be in (0, 1)");
  DWPLAN_REQUIRE(threads >= 0, "LocalPlanOptions.threads = " << threads << " must be >= 0");
}

int LocalPlanOptions::resolved_k_lp(int level) const {
  DWPLAN_REQUIRE(level >= 0 && level <= kMaxLevel,
                 "local planning level l = " << level << " must be in [0, " << kMaxLevel << "]");
  const int steps = 1 << level;
  if (k_lp == 0) return 4 * steps;
  DWPLAN_REQUIRE(k_lp > 0 && k_lp % steps == 0,
                 "LocalPlanOptions.k_lp = " << k_lp << " must be a positive multiple of 2^l = "
                                            << steps << " (l = " << level << ")");
  return k_lp;
}

std::int64_t LocalPlanOptions::resolved_top_k(std::int64_t wavelets) const {
  if (wavelets <= 0) return 0;
  std::int64_t k = top_k > 0
                       ? top_k
                       : static_cast<std::int64_t>(std::ceil(0.05 * static_cast<double>(wavelets)));
  return std::clamp<std::int64_t>(k, 1, wavelets);
}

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

WaveletDictionary wavelet_dictionary(const DiffusionWaveletTree& tree, int level) {
  DWPLAN_REQUIRE(
      level >= 0 && level <= tree.levels(),
      "wavelet_dictionary: level l = " << level << " must be in [0, " << tree.levels() << "]");
  const std::int64_t N = tree.states();
  WaveletDictionary out;
  out.level = level;
  std::vector<SparseMatrixD> parts;
  std::int64_t cols = 0, nnz = 0;
  out.level_offset.push_back(0);
  for (int j = 0; j < level; ++j) {
    parts.push_back(tree.wavelet_functions(j));
    cols += parts.back().cols();
    nnz += parts.back().nonZeros();
    out.level_offset.push_back(cols);
  }
  DWPLAN_REQUIRE(cols == N - tree.dim(level),
                 "wavelet_dictionary: levels 0 … "
                     << level - 1 << " hold " << cols
                     << " wavelets, expected |X| − |X_l| = " << N - tree.dim(level)
                     << " (was the tree built with "
                        "TreeOptions::compute_wavelets = false?)");
  out.psi.resize(N, cols);
  out.psi.reserve(nnz);
  out.ids.reserve(static_cast<std::size_t>(cols));
  std::int64_t c = 0;
  for (int j = 0; j < level; ++j) {
    const SparseMatrixD& part = parts[static_cast<std::size_t>(j)];
    for (Eigen::Index k = 0; k < part.cols(); ++k, ++c) {
      out.psi.startVec(c);
      for (SparseMatrixD::InnerIterator it(part, k); it; ++it)
        out.psi.insertBack(it.index(), c) = it.value();
      out.ids.push_back(WaveletId{j, static_cast<std::int64_t>(k)});
    }
  }
  out.psi.finalize();
  out.psi.makeCompressed();
  return out;
}

Eigen::VectorXd wavelet_scores(const WaveletDictionary& dictionary, const Eigen::VectorXd& d,
                               int threads) {
  DWPLAN_REQUIRE(d.size() == dictionary.psi.rows(), "wavelet_scores: d has "
                                                        << d.size() << " values for "
                                                        << dictionary.psi.rows() << " states");
  DWPLAN_REQUIRE(d.allFinite(), "wavelet_scores: d holds NaN or Inf");
  DWPLAN_REQUIRE(threads >= 0, "wavelet_scores: threads = " << threads << " must be >= 0");
  const SparseMatrixD& psi = dictionary.psi;
  Eigen::VectorXd s(psi.cols());
  kernels::parallel_for_chunks(psi.cols(), kScoreGrain, threads,
                               [&](std::int64_t b, std::int64_t e) {
                                 for (std::int64_t c = b; c < e; ++c) {
                                   double sum = 0;
                                   for (SparseMatrixD::InnerIterator it(psi, c); it; ++it)
                                     sum += d[it.index()] * std::abs(it.value());
                                   s[c] = sum;
                                 }
                               });
  return s;
}

std::vector<std::int64_t> select_wavelets(const Eigen::VectorXd& scores,
                                          const LocalPlanOptions& options) {
  options.validate();
  DWPLAN_REQUIRE(scores.allFinite(), "select_wavelets: scores hold NaN or Inf");
  const std::int64_t n = scores.size();
  std::vector<std::int64_t> order(static_cast<std::size_t>(n));
  std::iota(order.begin(), order.end(), std::int64_t{0});
  const auto better = [&](std::int64_t a, std::int64_t b) {
    return scores[a] > scores[b] || (scores[a] == scores[b] && a < b);
  };
  if (n == 0) return order;
  if (options.selection == WaveletSelection::top_k) {
    const std::int64_t k = options.resolved_top_k(n);
    std::partial_sort(order.begin(), order.begin() + k, order.end(), better);
    order.resize(static_cast<std::size_t>(k));
    return order;
  }
  std::sort(order.begin(), order.end(), better);
  const double cut = options.score_threshold * scores.maxCoeff();
  std::vector<std::int64_t> kept;
  for (const std::int64_t c : order) {
    if (!(scores[c] > 0) || scores[c] < cut) break;
    if (options.max_wavelets > 0 && static_cast<std::int64_t>(kept.size()) >= options.max_wavelets)
      break;
    kept.push_back(c);
  }
  return kept;
}

AugmentedSolution solve_augmented(const DiffusionWaveletTree& tree, const TransitionMatrix& P,
                                  const Task& task, const WaveletDictionary& dictionary,
                                  const std::vector<std::int64_t>& selected,
                                  const Eigen::VectorXd& w_l, const LocalPlanOptions& options) {
  options.validate();
  const std::int64_t N = P.rows();
  DWPLAN_REQUIRE(P.rows() == P.cols(), "solve_augmented: P is " << P.rows() << " x " << P.cols());
  DWPLAN_REQUIRE(tree.states() == N,
                 "solve_augmented: the tree has " << tree.states() << " states, P has " << N);
  DWPLAN_REQUIRE(
      dictionary.psi.rows() == N && dictionary.level >= 0 && dictionary.level <= tree.levels(),
      "solve_augmented: the wavelet dictionary does not belong to this tree");
  task.validate(N);
  const int l = dictionary.level;
  const std::int64_t L = tree.dim(l);
  DWPLAN_REQUIRE(w_l.size() == L && w_l.allFinite(),
                 "solve_augmented: w_l has " << w_l.size() << " values, level " << l << " has " << L
                                             << " (and must be finite)");
  {
    std::vector<char> seen(static_cast<std::size_t>(dictionary.psi.cols()), 0);
    for (const std::int64_t c : selected) {
      DWPLAN_REQUIRE(c >= 0 && c < dictionary.psi.cols(), "solve_augmented: selected wavelet "
                                                              << c << " not in [0, "
                                                              << dictionary.psi.cols() << ")");
      DWPLAN_REQUIRE(!seen[static_cast<std::size_t>(c)],
                     "solve_augmented: wavelet " << c << " selected twice");
      seen[static_cast<std::size_t>(c)] = 1;
    }
  }
  AugmentedSolution out;
  const auto t_form = std::chrono::steady_clock::now();
  const std::int64_t K = static_cast<std::int64_t>(selected.size());
  out.dim = L + K;
  out.wavelets = K;
  // B = [Φ_l, Ψ_LP], column by column.
  const SparseMatrixD& phi = tree.scaling_functions(l);
  SparseMatrixD B(N, out.dim);
  {
    std::int64_t nnz = phi.nonZeros();
    for (const std::int64_t c : selected)
      nnz += dictionary.psi.outerIndexPtr()[c + 1] - dictionary.psi.outerIndexPtr()[c];
    B.reserve(nnz);
    std::int64_t col = 0;
    for (Eigen::Index k = 0; k < phi.cols(); ++k, ++col) {
      B.startVec(col);
      for (SparseMatrixD::InnerIterator it(phi, k); it; ++it)
        B.insertBack(it.index(), col) = it.value();
    }
    for (const std::int64_t c : selected) {
      B.startVec(col);
      for (SparseMatrixD::InnerIterator it(dictionary.psi, c); it; ++it)
        B.insertBack(it.index(), col) = it.value();
      ++col;
    }
    B.finalize();
  }
  const TransitionMatrix M = galerkin_matrix(P, task, B);
  out.nnz = M.nonZeros();
  out.form_seconds = seconds_since(t_form);

  const auto t_solve = std::chrono::steady_clock::now();
  Eigen::VectorXd start = Eigen::VectorXd::Zero(out.dim);
  start.head(L) = w_l;
  if (!(start.norm() > 0)) start.setOnes();
  EigenOptions eo;
  eo.tolerance = options.tolerance;
  eo.max_iterations = options.max_iterations;
  eo.perron = false;  // coordinates in B need not be positive
  const SparseOperator op(M, options.threads);
  const auto power_from = [&](const Eigen::VectorXd& s) {
    EigenOptions o = eo;
    o.start = s;
    return power_iteration(op, o);
  };
  EigenResult solved;
  if (out.dim <= options.dense_max_size) {
    out.method = "dense";
    solved = dense_eigen(Eigen::MatrixXd(M), eo);
    if (options.cold_start_reference) out.warm_iterations = power_from(start).iterations;
  } else {
    out.method = "power";
    solved = power_from(start);
    out.warm_iterations = solved.iterations;
  }
  if (options.cold_start_reference)
    out.cold_iterations = power_from(Eigen::VectorXd::Ones(out.dim)).iterations;
  out.status = solved.status;
  out.message = solved.message;
  out.lambda = solved.lambda;
  out.residual = solved.residual;
  Eigen::VectorXd w = solved.z.size() == out.dim && solved.z.allFinite() ? solved.z : start;
  if (w.dot(start) < 0) w = -w;
  out.w = w;
  Eigen::VectorXd z_raw = B * w;
  if (!z_raw.allFinite() || !((z_raw.sum() < 0 ? -z_raw : z_raw).maxCoeff() > 0)) {
    z_raw = B * start;  // no usable vector: the global plan's ẑ (flagged)
    out.status = EigenStatus::numerical_issue;
    out.message += out.message.empty() ? "" : "; ";
    out.message += "augmented desirability unusable, replaced by the global one";
  }
  detail::store_desirability(out, options.nonpositive_policy, P, task.weights(), out.lambda, z_raw,
                             options.z_floor);
  out.solve_seconds = seconds_since(t_solve);
  return out;
}

AugmentedSolution solve_region_galerkin(const DiffusionWaveletTree& tree, const TransitionMatrix& P,
                                        const Task& task, int level,
                                        const std::vector<Eigen::Index>& region,
                                        const LocalPlanOptions& options) {
  options.validate();
  const Eigen::Index N = P.rows();
  DWPLAN_REQUIRE(P.rows() == P.cols() && tree.states() == N,
                 "solve_region_galerkin: P is " << P.rows() << " x " << P.cols()
                                                << ", the tree has " << tree.states() << " states");
  DWPLAN_REQUIRE(
      level >= 0 && level <= tree.levels(),
      "solve_region_galerkin: level l = " << level << " must be in [0, " << tree.levels() << "]");
  task.validate(N);
  std::vector<Eigen::Index> position(static_cast<std::size_t>(N), -1);
  for (std::size_t j = 0; j < region.size(); ++j) {
    const Eigen::Index n = region[j];
    DWPLAN_REQUIRE(n >= 0 && n < N,
                   "solve_region_galerkin: region state " << n << " not in [0, " << N << ")");
    DWPLAN_REQUIRE(position[static_cast<std::size_t>(n)] < 0,
                   "solve_region_galerkin: region state " << n << " given twice");
    position[static_cast<std::size_t>(n)] = static_cast<Eigen::Index>(j);
  }
  AugmentedSolution out;
  out.method = "region_galerkin";
  const auto t_form = std::chrono::steady_clock::now();
  // Φ_l^K: Φ_l with the region's rows set to 0, then orthonormalized through the eigenvectors of
  // its Gram matrix (columns inside the region drop out).
  const SparseMatrixD& phi = tree.scaling_functions(level);
  const Eigen::Index L = phi.cols();
  SparseMatrixD phi_k = phi;
  for (Eigen::Index c = 0; c < phi_k.outerSize(); ++c)
    for (SparseMatrixD::InnerIterator it(phi_k, c); it; ++it)
      if (position[static_cast<std::size_t>(it.row())] >= 0) it.valueRef() = 0;
  phi_k.prune(0.0, 0.0);
  const Eigen::MatrixXd gram = Eigen::MatrixXd(SparseMatrixD(phi_k.transpose() * phi_k));
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(gram);
  DWPLAN_DEMAND(es.info() == Eigen::Success, "solve_region_galerkin: Gram eigensolver failed");
  const double cut = 1e-10 * std::max(1.0, es.eigenvalues().cwiseAbs().maxCoeff());
  std::vector<Eigen::Index> keep;
  for (Eigen::Index j = 0; j < L; ++j)
    if (es.eigenvalues()[j] > cut) keep.push_back(j);
  const auto Lk = static_cast<Eigen::Index>(keep.size());
  const auto R = static_cast<Eigen::Index>(region.size());
  out.dim = Lk + R;
  DWPLAN_REQUIRE(out.dim >= 1 && out.dim <= 3000,
                 "solve_region_galerkin: the augmented basis has "
                     << out.dim << " columns (" << Lk << " coarse + " << R
                     << " region states), must be in [1, 3000] (it is solved densely)");
  Eigen::MatrixXd T(L, Lk);
  for (Eigen::Index j = 0; j < Lk; ++j)
    T.col(j) = es.eigenvectors().col(keep[static_cast<std::size_t>(j)]) /
               std::sqrt(es.eigenvalues()[keep[static_cast<std::size_t>(j)]]);
  const SparseMatrixD coarse = phi_k * SparseMatrixD(T.sparseView(0.0, 0.0));
  std::vector<Eigen::Triplet<double>> entries;
  entries.reserve(static_cast<std::size_t>(coarse.nonZeros() + R));
  for (Eigen::Index c = 0; c < coarse.outerSize(); ++c)
    for (SparseMatrixD::InnerIterator it(coarse, c); it; ++it)
      if (it.value() != 0) entries.emplace_back(it.row(), c, it.value());
  for (Eigen::Index j = 0; j < R; ++j)
    entries.emplace_back(region[static_cast<std::size_t>(j)], Lk + j, 1.0);
  SparseMatrixD B(N, out.dim);
  B.setFromTriplets(entries.begin(), entries.end());
  B.makeCompressed();
  const TransitionMatrix M = galerkin_matrix(P, task, B);
  out.nnz = M.nonZeros();
  out.form_seconds = seconds_since(t_form);

  const auto t_solve = std::chrono::steady_clock::now();
  EigenOptions eo;
  eo.tolerance = options.tolerance;
  eo.max_iterations = options.max_iterations;
  eo.perron = false;  // coordinates in B need not be positive
  const EigenResult solved = dense_eigen(Eigen::MatrixXd(M), eo);
  out.status = solved.status;
  out.message = solved.message;
  out.lambda = solved.lambda;
  out.residual = solved.residual;
  Eigen::VectorXd w = solved.z.size() == out.dim && solved.z.allFinite()
                          ? solved.z
                          : Eigen::VectorXd::Ones(out.dim).eval();
  Eigen::VectorXd z_raw = B * w;
  if (z_raw.sum() < 0) {
    w = -w;
    z_raw = -z_raw;
  }
  out.w = w;
  if (!z_raw.allFinite() || !(z_raw.maxCoeff() > 0) || !(out.lambda > 0)) {
    out.status = EigenStatus::numerical_issue;
    out.message += out.message.empty() ? "" : "; ";
    out.message += "no usable Perron vector on the augmented basis";
    if (!z_raw.allFinite() || !(z_raw.maxCoeff() > 0)) z_raw = Eigen::VectorXd::Ones(N);
  }
  detail::store_desirability(out, options.nonpositive_policy, P, task.weights(), out.lambda, z_raw,
                             options.z_floor);
  out.solve_seconds = seconds_since(t_solve);
  return out;
}

Eigen::VectorXd compressed_stationary_law(const DiffusionWaveletTree& tree,
                                          const CompressedOptimalChain& chain) {
  const std::int64_t N = tree.states();
  DWPLAN_REQUIRE(chain.level >= 0 && chain.level <= tree.levels() &&
                     chain.P_bar_t.rows() == tree.dim(chain.level),
                 "compressed_stationary_law: the compressed chain (level "
                     << chain.level << ", " << chain.P_bar_t.rows()
                     << " abstract states) does not belong to this tree");
  const Eigen::VectorXd uniform = Eigen::VectorXd::Constant(N, 1.0 / static_cast<double>(N));
  Eigen::VectorXd p =
      chain.level == 0 ? uniform
                       : Eigen::VectorXd(tree.scaling_functions(chain.level).transpose() * uniform);
  const SparseOperator op(chain.P_bar_t, 1);
  Eigen::VectorXd next(p.size());
  for (int it = 0; it < 100000; ++it) {
    op.perform_op(p.data(), next.data());
    const double sum = next.sum();
    DWPLAN_DEMAND(std::isfinite(sum) && sum != 0,
                  "compressed_stationary_law: the compressed chain lost all mass");
    next /= sum;
    const double change = (next - p).lpNorm<1>();
    p.swap(next);
    if (change <= 1e-12) break;
  }
  if (chain.level == 0) return p;
  return tree.scaling_functions(chain.level) * p;
}

LocalPlanner::LocalPlanner(const DiffusionWaveletTree& tree, const TransitionMatrix& P,
                           const Task& task, const PlanResult& plan,
                           const LocalPlanOptions& options)
    : tree_(tree), P_(P), task_(task), options_(options) {
  const auto t0 = std::chrono::steady_clock::now();
  options_.validate();
  DWPLAN_REQUIRE(P.rows() == P.cols() && tree.states() == P.rows(),
                 "LocalPlanner: P is " << P.rows() << " x " << P.cols() << ", the tree has "
                                       << tree.states() << " states");
  task.validate(P.rows());
  DWPLAN_REQUIRE(plan.z.size() == P.rows(), "LocalPlanner: the plan's z has "
                                                << plan.z.size() << " values for " << P.rows()
                                                << " states");
  level_ = plan.level;
  DWPLAN_REQUIRE(level_ >= 0 && level_ <= tree.levels(),
                 "LocalPlanner: the plan's level " << level_ << " is not a level of the tree (0 … "
                                                   << tree.levels() << ")");
  k_lp_ = options_.resolved_k_lp(level_);
  w_l_ = plan.at(level_).w;
  z_global_ = plan.z;
  lambda_global_ = plan.lambda > 0 ? plan.lambda : 1.0;
  opt_ = optimal_transition(P, z_global_);
  chain_ = compress_optimal_chain(tree, opt_, level_, options_.threads);
  if (options_.stationary_share > 0) {
    // Where the optimal chain settles: largest stationary mass first (ties: lower index).
    const Eigen::VectorXd mu = compressed_stationary_law(tree, chain_);
    std::vector<Eigen::Index> order(static_cast<std::size_t>(mu.size()));
    std::iota(order.begin(), order.end(), Eigen::Index{0});
    std::stable_sort(order.begin(), order.end(),
                     [&](Eigen::Index a, Eigen::Index b) { return mu[a] > mu[b]; });
    const auto cap = std::max<std::size_t>(
        1, static_cast<std::size_t>(options_.stationary_share * static_cast<double>(mu.size())));
    for (const Eigen::Index n : order) {
      if (stationary_states_.size() >= cap || !(mu[n] > 0)) break;
      stationary_states_.push_back(n);
    }
    refinement_ = solve_region_galerkin(tree, P, task, level_, stationary_states_, options_);
    if (refinement_.status == EigenStatus::converged) {
      z_global_ = refinement_.z;
      lambda_global_ = refinement_.lambda;
      opt_ = optimal_transition(P, z_global_);
      chain_ = compress_optimal_chain(tree, opt_, level_, options_.threads);
    }
  }
  dictionary_ = wavelet_dictionary(tree, level_);
  setup_seconds_ = seconds_since(t0);
}

LocalPlanResult LocalPlanner::plan(const Eigen::SparseVector<double>& p_passive,
                                   bool full_reference) const {
  const auto t0 = std::chrono::steady_clock::now();
  LocalPlanResult r;
  r.level = level_;
  r.k_lp = k_lp_;
  r.first_step = optimal_first_step(p_passive, z_global_);
  r.occupancy = occupancy_compressed(tree_, chain_, r.first_step, k_lp_, options_.threads);
  r.occupancy_sum = r.occupancy.sum();
  r.occupancy_negative_mass = (-r.occupancy).cwiseMax(0.0).sum();
  if (full_reference) {
    r.occupancy_reference = occupancy_full(opt_, r.first_step, k_lp_, options_.threads);
    r.occupancy_l1_difference = (r.occupancy - r.occupancy_reference).lpNorm<1>();
  }
  r.occupancy_seconds = seconds_since(t0);
  r.candidate_wavelets = dictionary_.psi.cols();
  if (options_.method == LocalMethod::augmented_wavelets) {
    const auto t_score = std::chrono::steady_clock::now();
    r.scores = wavelet_scores(dictionary_, r.occupancy.cwiseMax(0.0), options_.threads);
    r.selected = select_wavelets(r.scores, options_);
    for (const std::int64_t c : r.selected)
      r.selected_ids.push_back(dictionary_.ids[static_cast<std::size_t>(c)]);
    r.score_seconds = seconds_since(t_score);
    r.solution = solve_augmented(tree_, P_, task_, dictionary_, r.selected, w_l_, options_);
  } else {
    r.solution = solve_region(r.occupancy.cwiseMax(0.0), r.region_states);
  }
  r.seconds = seconds_since(t0);
  return r;
}

AugmentedSolution LocalPlanner::solve_region(const Eigen::VectorXd& occupancy,
                                             std::int64_t& region_states) const {
  const auto t0 = std::chrono::steady_clock::now();
  const Eigen::Index N = occupancy.size();
  // The most visited states (ties: lower index) until region_mass of the occupancy is covered.
  std::vector<Eigen::Index> order(static_cast<std::size_t>(N));
  for (Eigen::Index n = 0; n < N; ++n) order[static_cast<std::size_t>(n)] = n;
  std::stable_sort(order.begin(), order.end(),
                   [&](Eigen::Index a, Eigen::Index b) { return occupancy[a] > occupancy[b]; });
  const double total = occupancy.sum();
  const auto cap =
      static_cast<std::int64_t>(std::floor(options_.max_region_share * static_cast<double>(N)));
  std::vector<char> region(static_cast<std::size_t>(N), 0);
  double covered = 0;
  region_states = 0;
  for (const Eigen::Index n : order) {
    if (region_states >= cap || occupancy[n] <= 0 || covered >= options_.region_mass * total) break;
    region[static_cast<std::size_t>(n)] = 1;
    covered += occupancy[n];
    ++region_states;
  }
  AugmentedSolution out;
  out.method = "bellman_region";
  out.dim = region_states;
  out.lambda = lambda_global_;
  const Eigen::VectorXd q_weights = task_.weights();
  FlooredDesirability fd =
      complete_desirability_on(P_, q_weights, lambda_global_, z_global_, region, options_.z_floor);
  out.status = EigenStatus::converged;
  out.z = std::move(fd.z);
  out.v = std::move(fd.v);
  out.nonpositive = fd.nonpositive;
  out.floored = fd.floored;
  out.completed = fd.completed;
  out.solve_seconds = seconds_since(t0);
  return out;
}

const char* to_string(LocalMethod method) {
  return method == LocalMethod::augmented_wavelets ? "augmented_wavelets" : "bellman_region";
}

LocalMethod parse_local_method(const std::string& name) {
  if (name == "augmented_wavelets") return LocalMethod::augmented_wavelets;
  if (name == "bellman_region") return LocalMethod::bellman_region;
  DWPLAN_REQUIRE(false,
                 "local method '" << name << "' is not one of augmented_wavelets, bellman_region");
  return LocalMethod::augmented_wavelets;
}

WeightedValueError weighted_value_error(const Eigen::VectorXd& v, const Eigen::VectorXd& v_hat,
                                        const Eigen::VectorXd& weights) {
  DWPLAN_REQUIRE(v.size() == v_hat.size() && v.size() == weights.size() && v.size() > 0,
                 "weighted_value_error: sizes " << v.size() << ", " << v_hat.size() << ", "
                                                << weights.size() << " must match and be > 0");
  DWPLAN_REQUIRE(v.allFinite() && v_hat.allFinite(), "weighted_value_error: v or v̂ not finite");
  double total = 0;
  for (Eigen::Index n = 0; n < weights.size(); ++n) {
    DWPLAN_REQUIRE(std::isfinite(weights[n]) && weights[n] >= 0, "weighted_value_error: weight["
                                                                     << n << "] = " << weights[n]
                                                                     << " must be finite and >= 0");
    total += weights[n];
  }
  DWPLAN_REQUIRE(total > 0,
                 "weighted_value_error: the weights sum to " << total << ", must be > 0");
  const Eigen::VectorXd diff = v - v_hat;
  WeightedValueError out;
  // Weighted median of diff (the first value where the cumulative weight reaches half).
  std::vector<Eigen::Index> order;
  for (Eigen::Index n = 0; n < diff.size(); ++n)
    if (weights[n] > 0) order.push_back(n);
  std::sort(order.begin(), order.end(), [&](Eigen::Index a, Eigen::Index b) {
    return diff[a] < diff[b] || (diff[a] == diff[b] && a < b);
  });
  double cumulative = 0;
  for (const Eigen::Index n : order) {
    cumulative += weights[n];
    if (cumulative >= 0.5 * total) {
      out.offset = diff[n];
      break;
    }
  }
  double raw = 0, shifted = 0;
  for (Eigen::Index n = 0; n < diff.size(); ++n) {
    raw += weights[n] * std::abs(diff[n]);
    shifted += weights[n] * std::abs(diff[n] - out.offset);
  }
  out.mean_abs = raw / total;
  out.mean_abs_offset = shifted / total;
  return out;
}

}  // namespace dwplan
