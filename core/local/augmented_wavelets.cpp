// Algorithm 3, lines 11–14: the wavelet dictionary Ψ_{0:l−1}, the scores s = d |Ψ| (line 11),
// the choice of Ψ_LP (line 12) and the augmented eigenproblem on [Φ_l, Ψ_LP] (lines 13–14).
#include "dwplan/local/augmented_wavelets.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>

#include "dwplan/error.hpp"
#include "dwplan/kernels/parallel.hpp"
#include "dwplan/planning/linear_operator.hpp"
#include "dwplan/planning/plan_assembly.hpp"
#include "local_internal.hpp"

namespace dwplan {
namespace {

// Dictionary columns per parallel task in the scores.
constexpr std::int64_t kScoreGrain = 256;

using detail::galerkin_matrix;
using detail::seconds_since;

}  // namespace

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

}  // namespace dwplan
