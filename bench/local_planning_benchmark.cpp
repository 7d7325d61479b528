// Local planning (Algorithm 3) on the paper's fractal task (Section VI-A, Fig. 5): depth-2
// fractal (2,500 states), SingleIntegrator(2, σ = 1), h = 0.01, default chain and tree options,
// goal-disk cost (0 in the disk, 1 elsewhere), global plan at level 8 (100 bases), robot at the
// centre of the furthest-left, uppermost room (fw.start; p_passive = the row of P of the nearest
// sample). Reference z: shift-invert at 1e-12.
//
// The tree is cached in $DWPLAN_LOCAL_TREE (default /tmp/local_tree.dwt; bench::cached_tree).
//
// Counters (errors are means of |v − v̂|; "_off" after removing the weighted-median offset):
//   d_before / d_after      weighted by the full-resolution occupancy d^{π*}
//   path_before / path_after  uniform over the states of the rooms on the room-tree path from
//                           the start room to the goal room
//   near_before / near_after  uniform over the path rooms holding ≥ 1 % of d^{π*}
//   l1_occupancy            ‖d_compressed − d_full‖₁
//   wavelets, wavelet_frac  |Ψ_LP| and |Ψ_LP| / (|X| − |X_l|)
//   region_states, stationary_states  full-resolution states of the robot's Bellman region and
//                           of the stationary refinement (LocalPlanOptions::stationary_share)
//   nonpositive             ẑ entries ≤ 0 after local planning (floored)
#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "blas_context.hpp"  // records the loaded BLAS in the context
#include "dwplan/chain/dynamics.hpp"
#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/error.hpp"
#include "dwplan/local/local_planner.hpp"
#include "dwplan/planning/multiscale_planner.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "dwplan/world/fractal_world.hpp"
#include "planning_fixture.hpp"

namespace {

using namespace dwplan;

constexpr int kLevel = 8;

struct Fixture {
  FractalWorld world = make_fractal_world(FractalOptions{});
  MarkovChain chain;
  DiffusionWaveletTree tree;
  Task task;
  Eigen::VectorXd weights;
  EigenResult reference;
  Eigen::VectorXd v;
  PlanResult plan;
  Eigen::SparseVector<double> p_passive;
  Eigen::VectorXd path_weight;  // 1 on the path rooms
  std::vector<int> path;
};

Fixture& fixture() {
  static std::unique_ptr<Fixture> f = [] {
    auto x = std::make_unique<Fixture>();
    ChainOptions co;
    SingleIntegrator dynamics(2, 1.0);
    x->chain = build_markov_chain(x->world.states, dynamics, &x->world.world, co);
    x->tree = bench::cached_tree(x->chain.P, x->world.states, "local_planning_benchmark");
    x->task.h = co.h;
    x->task.q = x->world.cost(x->world.states);
    x->weights = x->task.weights();
    QPOperator A(x->chain.P, x->weights, 0);
    EigenOptions eo;
    eo.tolerance = 1e-12;
    x->reference = shift_invert(A, eo);
    x->v = value_from_desirability(x->reference.z);
    PlannerOptions po;
    po.level = kLevel;
    po.tolerance = 1e-10;
    x->plan = plan_multiscale(x->tree, x->chain.P, x->task, po);
    Eigen::Index start = 0;
    (x->world.states.rowwise() - x->world.start.transpose())
        .rowwise()
        .squaredNorm()
        .minCoeff(&start);
    x->p_passive.resize(x->chain.P.cols());
    for (TransitionMatrix::InnerIterator it(x->chain.P, start); it; ++it)
      x->p_passive.insert(it.index()) = it.value();
    const FractalWorld& w = x->world;
    x->path = w.rooms_on_the_way();
    std::vector<char> on_path(w.room_count(), 0);
    for (const int r : x->path) on_path[r] = 1;
    x->path_weight.resize(w.states.rows());
    for (Eigen::Index n = 0; n < x->path_weight.size(); ++n)
      x->path_weight[n] = on_path[w.room[n]] ? 1.0 : 0.0;
    return x;
  }();
  return *f;
}

// Args: {K (0 = default), k_LP / 2^l, method (0 = augmented wavelets, 1 = Bellman region),
// stationary refinement share in % (0 = off; with it the region holds ≤ 6 % of |X| so that
// both add ≤ 10 %, as in `dwplan fractal`)}.
void BM_LocalPlan(benchmark::State& state) {
  Fixture& f = fixture();
  LocalPlanOptions o;
  o.method = state.range(2) == 0 ? LocalMethod::augmented_wavelets : LocalMethod::bellman_region;
  o.top_k = state.range(0);
  o.k_lp = static_cast<int>(state.range(1)) << kLevel;
  o.stationary_share = static_cast<double>(state.range(3)) / 100;
  if (o.stationary_share > 0) o.max_region_share = 0.1 - o.stationary_share;
  o.cold_start_reference = true;
  const auto t0 = std::chrono::steady_clock::now();
  const LocalPlanner planner(f.tree, f.chain.P, f.task, f.plan, o);
  const double setup = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  LocalPlanResult r;
  for (auto _ : state) {
    r = planner.plan(f.p_passive, false);
    benchmark::DoNotOptimize(r.solution.z.data());
  }
  r = planner.plan(f.p_passive, true);
  const Eigen::VectorXd& d = r.occupancy_reference;
  const WeightedValueError db = weighted_value_error(f.v, f.plan.v, d);
  const WeightedValueError da = weighted_value_error(f.v, r.solution.v, d);
  const WeightedValueError pb = weighted_value_error(f.v, f.plan.v, f.path_weight);
  const WeightedValueError pa = weighted_value_error(f.v, r.solution.v, f.path_weight);
  // Path rooms the robot is likely to reach within k_LP steps (≥ 1 % of d).
  std::vector<double> room_mass(f.world.room_count(), 0.0);
  for (Eigen::Index n = 0; n < d.size(); ++n) room_mass[f.world.room[n]] += d[n];
  Eigen::VectorXd near = Eigen::VectorXd::Zero(d.size());
  for (Eigen::Index n = 0; n < d.size(); ++n)
    if (f.path_weight[n] > 0 && room_mass[f.world.room[n]] >= 0.01) near[n] = 1;
  const WeightedValueError nb = weighted_value_error(f.v, f.plan.v, near);
  const WeightedValueError na = weighted_value_error(f.v, r.solution.v, near);
  state.counters["K"] = static_cast<double>(r.selected.size());
  state.counters["region_states"] = static_cast<double>(r.region_states);
  state.counters["stationary_states"] = static_cast<double>(planner.stationary_states().size());
  state.counters["k_lp"] = r.k_lp;
  state.counters["wavelet_frac"] =
      static_cast<double>(r.selected.size()) / static_cast<double>(r.candidate_wavelets);
  state.counters["d_before"] = db.mean_abs;
  state.counters["d_after"] = da.mean_abs;
  state.counters["d_before_off"] = db.mean_abs_offset;
  state.counters["d_after_off"] = da.mean_abs_offset;
  state.counters["path_before"] = pb.mean_abs;
  state.counters["path_after"] = pa.mean_abs;
  state.counters["near_before"] = nb.mean_abs;
  state.counters["near_after"] = na.mean_abs;
  state.counters["l1_occupancy"] = r.occupancy_l1_difference;
  state.counters["nonpositive"] = static_cast<double>(r.solution.nonpositive);
  state.counters["lambda_err"] =
      std::abs(r.solution.lambda - f.reference.lambda) / f.reference.lambda;
  state.counters["global_lambda_err"] =
      std::abs(f.plan.lambda - f.reference.lambda) / f.reference.lambda;
  state.counters["warm_it"] = static_cast<double>(r.solution.warm_iterations);
  state.counters["cold_it"] = static_cast<double>(r.solution.cold_iterations);
  state.counters["setup_s"] = setup;
  state.counters["compress_s"] = planner.compressed_chain().seconds;
}
BENCHMARK(BM_LocalPlan)
    ->ArgsProduct({{0, 60, 120, 240}, {4}, {0}, {0}})
    ->Args({120, 1, 0, 0})
    ->Args({120, 16, 0, 0})
    ->Args({0, 1, 1, 0})
    ->Args({0, 4, 1, 0})
    ->Args({0, 16, 1, 0})
    ->Args({0, 1, 1, 4})  // the `dwplan fractal` default: refinement + region
    ->Args({0, 4, 1, 4})
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1);

}  // namespace

BENCHMARK_MAIN();
