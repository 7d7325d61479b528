// The local Bellman region on a global value, balanced (dwplan/local/bellman_region_refiner.hpp).
#include "dwplan/local/bellman_region_refiner.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>

#include "dwplan/error.hpp"
#include "dwplan/planning/balanced_solve.hpp"
#include "dwplan/planning/desirability_policy.hpp"

namespace dwplan {

void BellmanRegionOptions::validate() const {
  DWPLAN_REQUIRE(
      max_region_share > 0 && max_region_share <= 1,
      "BellmanRegionOptions.max_region_share = " << max_region_share << " must be in (0, 1]");
  DWPLAN_REQUIRE(z_floor > 0 && z_floor < 1,
                 "BellmanRegionOptions.z_floor = " << z_floor << " must be in (0, 1)");
  DWPLAN_REQUIRE(threads >= 0, "BellmanRegionOptions.threads = " << threads << " must be >= 0");
}

BellmanRegionRefiner::BellmanRegionRefiner(const TransitionMatrix& P, const Task& task,
                                           Eigen::VectorXd v_global, double lambda,
                                           const BellmanRegionOptions& options)
    : v_global_(std::move(v_global)), lambda_(lambda), options_(options) {
  options_.validate();
  const Eigen::Index N = P.rows();
  DWPLAN_REQUIRE(P.cols() == N && N > 0,
                 "BellmanRegionRefiner: P is " << P.rows() << "x" << P.cols());
  task.validate(N);
  DWPLAN_REQUIRE(v_global_.size() == N, "BellmanRegionRefiner: v_global has "
                                            << v_global_.size() << " entries, P has " << N
                                            << " states");
  DWPLAN_REQUIRE(v_global_.allFinite(), "BellmanRegionRefiner: v_global holds NaN or Inf");
  DWPLAN_REQUIRE(std::isfinite(lambda) && lambda > 0,
                 "BellmanRegionRefiner: lambda = " << lambda << " must be > 0");
  v_global_.array() -= v_global_.minCoeff();
  B_ = balanced_matrix(P, task, v_global_, options_.threads);
  cap_ = std::max<std::int64_t>(
      1, static_cast<std::int64_t>(std::floor(options_.max_region_share * static_cast<double>(N))));
}

std::vector<char> BellmanRegionRefiner::region(const Eigen::SparseVector<double>& p_passive) const {
  const Eigen::Index N = B_.rows();
  DWPLAN_REQUIRE(p_passive.size() == N, "BellmanRegionRefiner: p_passive has "
                                            << p_passive.size() << " entries, P has " << N
                                            << " states");
  std::vector<char> in(static_cast<std::size_t>(N), 0);
  std::deque<Eigen::Index> frontier;
  std::int64_t taken = 0;
  bool positive = false;
  for (Eigen::SparseVector<double>::InnerIterator it(p_passive); it; ++it) {
    DWPLAN_REQUIRE(std::isfinite(it.value()) && it.value() >= 0,
                   "BellmanRegionRefiner: p_passive[" << it.index() << "] = " << it.value()
                                                      << " must be finite and >= 0");
    if (it.value() > 0 && !in[static_cast<std::size_t>(it.index())]) {
      positive = true;
      in[static_cast<std::size_t>(it.index())] = 1;  // the passive support, always in F
      frontier.push_back(it.index());
      ++taken;
    }
  }
  DWPLAN_REQUIRE(positive, "BellmanRegionRefiner: p_passive has no positive entry");
  // Breadth first: a sparse vector's entries come in index order, and so does each row of B.
  while (!frontier.empty() && taken < cap_) {
    const Eigen::Index n = frontier.front();
    frontier.pop_front();
    for (TransitionMatrix::InnerIterator it(B_, n); it && taken < cap_; ++it) {
      char& mark = in[static_cast<std::size_t>(it.index())];
      if (mark) continue;
      mark = 1;
      frontier.push_back(it.index());
      ++taken;
    }
  }
  return in;
}

RegionRefinement BellmanRegionRefiner::refine(const Eigen::SparseVector<double>& p_passive) const {
  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<char> F = region(p_passive);
  const Eigen::Index N = B_.rows();
  const Eigen::VectorXd ones = Eigen::VectorXd::Ones(N);
  const FlooredDesirability s =
      complete_desirability_on(B_, ones, lambda_, ones, F, options_.z_floor);
  RegionRefinement out;
  out.v = v_global_ - s.z.array().log().matrix();
  out.v.array() -= out.v.minCoeff();
  out.region_states = std::count(F.begin(), F.end(), char{1});
  out.floored = s.floored;
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

}  // namespace dwplan
