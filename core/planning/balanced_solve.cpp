#include "dwplan/planning/balanced_solve.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <limits>
#include <queue>
#include <sstream>
#include <utility>

#include "dwplan/error.hpp"
#include "dwplan/kernels/parallel.hpp"
#include "dwplan/planning/linear_operator.hpp"

namespace dwplan {
namespace {

constexpr std::int64_t kRowGrain = 2048;
constexpr double kInf = std::numeric_limits<double>::infinity();

double since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// The undirected hop graph of P's pattern (n — m when P_nm or P_mn is stored, n ≠ m), CSR.
struct HopGraph {
  std::vector<std::int64_t> offset;
  std::vector<std::int64_t> neighbor;
};

HopGraph hop_graph(const TransitionMatrix& P) {
  const std::int64_t n = P.rows();
  std::vector<std::int64_t> degree(n + 1, 0);
  for (std::int64_t i = 0; i < n; ++i)
    for (TransitionMatrix::InnerIterator it(P, i); it; ++it)
      if (it.col() != i) {
        ++degree[i];
        ++degree[it.col()];
      }
  HopGraph g;
  g.offset.assign(n + 1, 0);
  for (std::int64_t i = 0; i < n; ++i) g.offset[i + 1] = g.offset[i] + degree[i];
  g.neighbor.resize(g.offset[n]);
  std::vector<std::int64_t> fill(g.offset.begin(), g.offset.end() - 1);
  for (std::int64_t i = 0; i < n; ++i)
    for (TransitionMatrix::InnerIterator it(P, i); it; ++it)
      if (it.col() != i) {
        g.neighbor[fill[i]++] = it.col();
        g.neighbor[fill[it.col()]++] = i;
      }
  return g;  // duplicates (symmetric patterns list each edge twice) are harmless below
}

// Hop distances from the sources (breadth-first over the whole graph); `unreached` for states
// no source reaches.
std::vector<std::int64_t> hops_from(const HopGraph& g, const std::vector<char>& source,
                                    std::int64_t unreached) {
  const std::int64_t n = static_cast<std::int64_t>(source.size());
  std::vector<std::int64_t> hops(n, unreached), queue;
  queue.reserve(n);
  for (std::int64_t i = 0; i < n; ++i)
    if (source[i]) {
      hops[i] = 0;
      queue.push_back(i);
    }
  for (std::size_t head = 0; head < queue.size(); ++head) {
    const std::int64_t i = queue[head];
    for (std::int64_t k = g.offset[i]; k < g.offset[i + 1]; ++k) {
      const std::int64_t j = g.neighbor[k];
      if (hops[j] == unreached) {
        hops[j] = hops[i] + 1;
        queue.push_back(j);
      }
    }
  }
  return hops;
}

// Hop distances from every resolved state with v_n == min v (−1 where unreached).
std::vector<std::int64_t> hops_from_minimum(const HopGraph& g, const Eigen::VectorXd& v,
                                            const std::vector<char>& resolved) {
  const std::int64_t n = v.size();
  double v_min = kInf;
  for (std::int64_t i = 0; i < n; ++i)
    if (resolved[i]) v_min = std::min(v_min, v[i]);
  std::vector<char> source(n, 0);
  for (std::int64_t i = 0; i < n; ++i) source[i] = resolved[i] && v[i] == v_min;
  return hops_from(g, source, -1);
}

// The rate α of the guess: least-squares slope of v against the hop distance over the resolved
// states in the outer half (in v) of the resolved range. Falls back to (max v − min v) / max hops
// over the resolved states, then to `level` per hop, so α > 0 always.
double fit_slope(const HopGraph& g, const Eigen::VectorXd& v, const std::vector<char>& resolved,
                 double level) {
  const std::vector<std::int64_t> hops = hops_from_minimum(g, v, resolved);
  const std::int64_t n = v.size();
  double v_min = kInf, v_max = -kInf;
  std::int64_t hops_max = 0;
  for (std::int64_t i = 0; i < n; ++i)
    if (resolved[i]) {
      v_min = std::min(v_min, v[i]);
      v_max = std::max(v_max, v[i]);
      if (hops[i] > 0) hops_max = std::max(hops_max, hops[i]);
    }
  const double band = v_min + 0.5 * (v_max - v_min);
  double count = 0, sd = 0, sv = 0, sdd = 0, sdv = 0;
  for (std::int64_t i = 0; i < n; ++i)
    if (resolved[i] && hops[i] >= 0 && v[i] >= band) {
      const double d = static_cast<double>(hops[i]);
      count += 1;
      sd += d;
      sv += v[i];
      sdd += d * d;
      sdv += d * v[i];
    }
  if (count >= 2) {
    const double var = sdd - sd * sd / count;
    if (var > 0) {
      const double slope = (sdv - sd * sv / count) / var;
      if (slope > 0 && std::isfinite(slope)) return slope;
    }
  }
  if (hops_max > 0 && v_max > v_min) return (v_max - v_min) / static_cast<double>(hops_max);
  return level;
}

// Hop distances from the states of least cost q (breadth-first; unreachable states get the
// largest int64). They orient the guess: the hop path extrapolates v outward, away from there.
std::vector<std::int64_t> hops_from_least_cost(const HopGraph& g, const Eigen::VectorXd& q) {
  const std::int64_t n = q.size();
  const double q_min = q.minCoeff();
  std::vector<char> source(n, 0);
  for (std::int64_t i = 0; i < n; ++i) source[i] = q[i] == q_min;
  return hops_from(g, source, std::numeric_limits<std::int64_t>::max());
}

// The multi-source shortest path of the guess (see the header): path_n = min over sources m of
// v_m + slope · hops(m → n), through the states that are not sources (Dijkstra; every edge costs
// slope; ties go to the smaller index, so the result does not depend on the thread count), and
// the source m of each path. Unreached states keep path = +inf, origin = −1.
struct HopPath {
  std::vector<double> path;
  std::vector<std::int64_t> origin;
};

HopPath hop_path(const HopGraph& g, const Eigen::VectorXd& v, const std::vector<char>& is_source,
                 double slope) {
  const std::int64_t n = v.size();
  HopPath p;
  p.path.assign(n, kInf);
  p.origin.assign(n, -1);
  using Entry = std::pair<double, std::int64_t>;
  std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> heap;
  for (std::int64_t i = 0; i < n; ++i) {
    if (is_source[i]) continue;
    for (std::int64_t k = g.offset[i]; k < g.offset[i + 1]; ++k) {
      const std::int64_t j = g.neighbor[k];
      if (is_source[j] && v[j] + slope < p.path[i]) {
        p.path[i] = v[j] + slope;
        p.origin[i] = j;
      }
    }
    if (p.path[i] < kInf) heap.emplace(p.path[i], i);
  }
  while (!heap.empty()) {
    const auto [d, i] = heap.top();
    heap.pop();
    if (d > p.path[i]) continue;
    for (std::int64_t k = g.offset[i]; k < g.offset[i + 1]; ++k) {
      const std::int64_t j = g.neighbor[k];
      if (!is_source[j] && d + slope < p.path[j]) {
        p.path[j] = d + slope;
        p.origin[j] = p.origin[i];
        heap.emplace(p.path[j], j);
      }
    }
  }
  return p;
}

// Known (measured in an earlier round) but unmeasured states keep their shape: v = v₀ + c per
// connected group of them (breadth-first over the hop graph restricted to the group). The
// offset c ties the group to this round's measured states by the hop path in its outward
// direction: a group reaching nearer the least-cost states than any measured state ("inner")
// gets c = max over measured n reached from it of v_n − path_n, with the path run from the
// group's own v₀ (the path overshoots with distance, so this is at most the true offset); any
// other group gets c = min over it of `path` − v₀ (the path from the measured states; at least
// the true offset). Either way c ≥ guess_level (rule (a)). Returns how many states were kept.
std::int64_t keep_known(const HopGraph& g, const Eigen::VectorXd& v0,
                        const std::vector<char>& measured, const std::vector<char>& known,
                        const std::vector<std::int64_t>& goal_hops, const HopPath& outer,
                        double slope, double guess_level, Eigen::VectorXd& v) {
  const std::int64_t n = v0.size();
  std::int64_t measured_reach = std::numeric_limits<std::int64_t>::max();
  for (std::int64_t i = 0; i < n; ++i)
    if (measured[i]) measured_reach = std::min(measured_reach, goal_hops[i]);
  std::vector<std::int64_t> group_of(n, -1), queue;
  std::vector<double> offset;
  std::vector<char> inner;
  for (std::int64_t seed = 0; seed < n; ++seed) {
    if (group_of[seed] >= 0 || measured[seed] || !known[seed]) continue;
    const std::int64_t id = static_cast<std::int64_t>(offset.size());
    double c = kInf;
    std::int64_t reach = std::numeric_limits<std::int64_t>::max();
    queue.assign(1, seed);
    group_of[seed] = id;
    for (std::size_t head = 0; head < queue.size(); ++head) {
      const std::int64_t i = queue[head];
      c = std::min(c, outer.path[i] - v0[i]);
      reach = std::min(reach, goal_hops[i]);
      for (std::int64_t k = g.offset[i]; k < g.offset[i + 1]; ++k) {
        const std::int64_t j = g.neighbor[k];
        if (group_of[j] < 0 && !measured[j] && known[j]) {
          group_of[j] = id;
          queue.push_back(j);
        }
      }
    }
    offset.push_back(c);
    inner.push_back(reach < measured_reach ? 1 : 0);
  }
  if (offset.empty()) return 0;
  // Inner groups: one path from all of them at once (each state's path has one origin group).
  std::vector<char> from_inner(n, 0);
  bool any_inner = false;
  for (std::int64_t i = 0; i < n; ++i)
    if (group_of[i] >= 0 && inner[group_of[i]]) from_inner[i] = any_inner = 1;
  if (any_inner) {
    for (std::size_t id = 0; id < offset.size(); ++id)
      if (inner[id]) offset[id] = -kInf;
    const HopPath p = hop_path(g, v0, from_inner, slope);
    for (std::int64_t i = 0; i < n; ++i)
      if (measured[i] && p.origin[i] >= 0) {
        double& c = offset[group_of[p.origin[i]]];
        c = std::max(c, v[i] - p.path[i]);
      }
  }
  std::int64_t kept = 0;
  for (std::int64_t i = 0; i < n; ++i) {
    if (group_of[i] < 0) continue;
    const double c = offset[group_of[i]];
    v[i] = v0[i] + (std::isfinite(c) ? std::max(c, guess_level) : guess_level);
    ++kept;
  }
  return kept;
}

// A start vector for the eigensolve on B: power steps x ← B x / max(B x) from all ones until the
// Collatz–Wielandt enclosure min (Bx)_n / x_n ≤ λ ≤ max (Bx)_n / x_n is within 1 % (at most 100
// steps, one mat-vec each). With v₀ ≈ v most rows of B sum to about λ, but rows where the guess
// is off sum to more (1.27 λ was seen at fractal depth 3), and shift_invert starts its shift at
// that upper bound: from all ones it would iterate with a shift far above λ.
Eigen::VectorXd warm_start(const LinearOperator& A) {
  const Eigen::Index n = A.rows();
  Eigen::VectorXd x = Eigen::VectorXd::Ones(n), y(n);
  for (int step = 0; step < 100; ++step) {
    A.perform_op(x.data(), y.data());
    const Eigen::ArrayXd ratio = y.array() / x.array();
    const double hi = ratio.maxCoeff(), lo = ratio.minCoeff();
    if (!(hi - lo > 1e-2 * hi)) break;  // also stops on NaN
    const double top = y.maxCoeff();
    if (!(top > 0) || !std::isfinite(top) || !(y.minCoeff() > 0)) break;
    x = y / top;
  }
  return x;
}

}  // namespace

void BalancedOptions::validate(std::int64_t n) const {
  eigen.validate(n);
  DWPLAN_REQUIRE(certificate_tolerance > 0 && std::isfinite(certificate_tolerance),
                 "BalancedOptions::certificate_tolerance = " << certificate_tolerance
                                                             << " must be positive and finite");
  DWPLAN_REQUIRE(
      range_tolerance >= 0 && std::isfinite(range_tolerance),
      "BalancedOptions::range_tolerance = " << range_tolerance << " must be >= 0 and finite");
  DWPLAN_REQUIRE(max_rounds >= 0,
                 "BalancedOptions::max_rounds = " << max_rounds << " must be >= 0");
  DWPLAN_REQUIRE(
      resolve_threshold > 0 && resolve_threshold < 1,
      "BalancedOptions::resolve_threshold = " << resolve_threshold << " must be in (0, 1)");
  DWPLAN_REQUIRE(guess_factor > 0 && guess_factor <= 1,
                 "BalancedOptions::guess_factor = " << guess_factor << " must be in (0, 1]");
  DWPLAN_REQUIRE(threads >= 0, "BalancedOptions::threads = " << threads << " must be >= 0");
  if (initial_value.size() == 0) return;
  DWPLAN_REQUIRE(initial_value.size() == n, "BalancedOptions::initial_value has "
                                                << initial_value.size() << " entries, expected "
                                                << n);
  for (std::int64_t i = 0; i < n; ++i)
    DWPLAN_REQUIRE(std::isfinite(initial_value[i]), "BalancedOptions::initial_value["
                                                        << i << "] = " << initial_value[i]
                                                        << " is not finite");
}

TransitionMatrix balanced_matrix(const TransitionMatrix& P, const Task& task,
                                 const Eigen::VectorXd& v0, int threads) {
  DWPLAN_REQUIRE(P.rows() == P.cols(),
                 "balanced_matrix: P must be square, got " << P.rows() << " x " << P.cols());
  const std::int64_t n = P.rows();
  task.validate(n);
  DWPLAN_REQUIRE(v0.size() == n,
                 "balanced_matrix: v0 has " << v0.size() << " entries, P has " << n << " states");
  for (std::int64_t i = 0; i < n; ++i)
    DWPLAN_REQUIRE(std::isfinite(v0[i]),
                   "balanced_matrix: v0[" << i << "] = " << v0[i] << " is not finite");
  TransitionMatrix B = P;
  B.makeCompressed();
  const int* outer = B.outerIndexPtr();
  const int* inner = B.innerIndexPtr();
  double* value = B.valuePtr();
  kernels::parallel_for_chunks(n, kRowGrain, threads, [&](std::int64_t begin, std::int64_t end) {
    for (std::int64_t i = begin; i < end; ++i) {
      const double row = -task.h * task.q[i] + v0[i];
      for (int k = outer[i]; k < outer[i + 1]; ++k)
        if (value[k] > 0) value[k] = std::exp(row + std::log(value[k]) - v0[inner[k]]);
    }
  });
  for (std::int64_t k = 0; k < B.nonZeros(); ++k)
    DWPLAN_REQUIRE(std::isfinite(value[k]), "balanced_matrix: v0 is too steep: entry "
                                                << k << " of B = D^-1 Q P D overflows");
  return B;
}

bool needs_balancing(const Eigen::VectorXd& z, double resolve_threshold) {
  DWPLAN_REQUIRE(
      resolve_threshold > 0 && resolve_threshold < 1,
      "needs_balancing: resolve_threshold = " << resolve_threshold << " must be in (0, 1)");
  if (z.size() == 0) return false;
  return !(z.minCoeff() >= resolve_threshold * z.maxCoeff());
}

BalancedResult balanced_solve(PerronSolver solver, const TransitionMatrix& P, const Task& task,
                              const BalancedOptions& options) {
  const auto t_start = std::chrono::steady_clock::now();
  DWPLAN_REQUIRE(P.rows() == P.cols(),
                 "balanced_solve: P must be square, got " << P.rows() << " x " << P.cols());
  const std::int64_t n = P.rows();
  task.validate(n);
  options.validate(n);
  DWPLAN_REQUIRE(solver != PerronSolver::lanczos,
                 "balanced_solve: the lanczos solver cannot run on B = D^-1 Q P D (its "
                 "reversibility measure r e^{-2 v0} / Q underflows); use shift_invert, power, "
                 "arnoldi_spectra, arnoldi_arpack or dense");
  const HopGraph graph = hop_graph(P);
  std::vector<std::int64_t> goal_hops;  // hops_from_least_cost, once a round keeps values
  const Eigen::VectorXd ones = Eigen::VectorXd::Ones(n);
  const double level = -std::log(options.resolve_threshold);
  const double guess_threshold = options.guess_factor * options.resolve_threshold;
  const double guess_level = -std::log(guess_threshold);

  BalancedResult result;
  Eigen::VectorXd v0 =
      options.initial_value.size() ? options.initial_value : Eigen::VectorXd::Zero(n).eval();
  v0.array() -= v0.minCoeff();
  // States whose v₀ was measured in an earlier round (v₀ has their shape); none before round 0,
  // not even with initial_value (a coarser level's values, or the plain v whose far part is noise).
  std::vector<char> known(n, 0);
  std::ostringstream why;
  for (int round = 0; round <= options.max_rounds; ++round) {
    const auto t_round = std::chrono::steady_clock::now();
    BalancedRound record;
    const TransitionMatrix B = balanced_matrix(P, task, v0, options.threads);
    const QPOperator A(B, ones, options.threads);
    EigenOptions eo = options.eigen;
    if (round > 0 || options.initial_value.size() > 0) eo.start = warm_start(A);
    // Every round has the same λ (B is similar to Q P): the previous one's is shift_invert's shift.
    if (round > 0 && result.rounds.back().status == EigenStatus::converged)
      eo.eigenvalue_hint = result.lambda;
    const EigenResult solve = solve_perron(solver, A, eo);
    record.status = solve.status;
    record.lambda = solve.lambda;
    record.residual = solve.residual;
    record.iterations = solve.iterations;
    record.factorizations = solve.factorizations;
    record.solver_seconds = solve.seconds;
    if (solve.z.size() != n || !(solve.z.array() > 0).all() || !solve.z.allFinite()) {
      record.seconds = since(t_round);
      result.rounds.push_back(record);
      why << "round " << round << ": the " << to_string(solver)
          << " solve gave no positive vector (" << to_string(solve.status)
          << (solve.message.empty() ? "" : ": " + solve.message) << ")";
      break;
    }
    // v = v₀ − log s where s is measured (in this round's gauge: v = v₀ at max s); resolved
    // where s is at or above the resolve threshold.
    const double s_max = solve.z.maxCoeff();
    std::vector<char> resolved(n, 0), measured(n, 0);
    Eigen::VectorXd v(n);
    double log_s_min = kInf, log_s_max = -kInf;
    bool overlap = false, any_known = false;
    for (std::int64_t i = 0; i < n; ++i) {
      any_known = any_known || known[i];
      const double s = solve.z[i] / s_max;
      if (s >= guess_threshold) {
        measured[i] = 1;
        overlap = overlap || known[i];
        v[i] = v0[i] - std::log(s);
      }
      if (s >= options.resolve_threshold) {
        resolved[i] = 1;
        const double log_s = std::log(s);
        log_s_min = std::min(log_s_min, log_s);
        log_s_max = std::max(log_s_max, log_s);
        continue;
      }
      ++record.unresolved;
      if (measured[i]) ++record.measured;
    }
    record.log_s_range = log_s_max - log_s_min;
    record.overshoot = any_known && !overlap;
    if (record.unresolved > 0) {
      record.slope = fit_slope(graph, v, measured, level);
      HopPath p = hop_path(graph, v, measured, record.slope);
      // Known but unmeasured states keep their shape, one offset per connected group of them
      // (keep_known): an overshoot elsewhere must not cost values measured before.
      bool keep = false;
      for (std::int64_t i = 0; i < n && !keep; ++i) keep = known[i] && !measured[i];
      if (keep && goal_hops.empty()) goal_hops = hops_from_least_cost(graph, task.q);
      if (keep)
        record.kept =
            keep_known(graph, v0, measured, known, goal_hops, p, record.slope, guess_level, v);
      if (record.kept > 0) {  // the kept states are sources of the hop path too
        std::vector<char> source(measured);
        for (std::int64_t i = 0; i < n; ++i) source[i] = source[i] || known[i];
        p = hop_path(graph, v, source, record.slope);
      }
      // Never-measured states: rule (a) or (b), whichever is larger.
      for (std::int64_t i = 0; i < n; ++i)
        if (!measured[i] && !known[i])
          v[i] = std::max(v0[i] + guess_level, p.path[i] < kInf ? p.path[i] : -kInf);
    }
    for (std::int64_t i = 0; i < n; ++i) known[i] = known[i] || measured[i];
    v.array() -= v.minCoeff();
    BellmanCertificate certificate = bellman_certificate(P, task, v, options.threads);
    record.certificate_max = certificate.max_abs;
    record.certificate_rms = certificate.rms;
    record.seconds = since(t_round);
    result.rounds.push_back(record);
    result.v = std::move(v);
    result.lambda = solve.lambda;
    result.certificate = std::move(certificate);
    if (result.certificate.max_abs <= options.certificate_tolerance) {
      why << "round " << round << ": certificate max |r| = " << result.certificate.max_abs
          << " <= " << options.certificate_tolerance;
      break;
    }
    if (record.unresolved == 0 && record.log_s_range <= options.range_tolerance) {
      why << "round " << round << ": log s range " << record.log_s_range
          << " <= " << options.range_tolerance
          << " with certificate max |r| = " << result.certificate.max_abs
          << " (the solver's accuracy)";
      break;
    }
    if (round == options.max_rounds)
      why << "max_rounds = " << options.max_rounds
          << " reached with certificate max |r| = " << result.certificate.max_abs;
    v0 = result.v;
  }
  result.converged =
      result.v.size() == n && result.certificate.max_abs <= options.certificate_tolerance;
  result.message = why.str();
  result.seconds = since(t_start);
  return result;
}

}  // namespace dwplan
