// Local planning (Algorithm 3) on the localized tree against the global plan it refines (issue
// 15, "Local planning must cost less than the global plan it refines at depths 3–5"): the
// fractal goal task at depths DWPLAN_BENCH_DEPTHS (default "3,4"), the localized tree with default
// options and the operators at the room level (built once, not timed), then
//   BM_GlobalPlan/<depth>:  plan_galerkin at the room level (everything that depends on q)
//   BM_LocalPlan/<depth>:   LocalizedLocalPlanner setup (P*, M_l and G_l, stage 1, the
//                           dictionary's index, λ when the plan has no goal eigenvalue) + one
//                           re-plan from the start room centre, default options
//                           (AugmentedSolve::known_lambda, k_LP = 4 · 2^l, K = 1 % of |X|), with
//                           its counters (setup_s, replan_s and the re-plan's occupancy / score /
//                           form / solve / unpack seconds; the occupancy's support and dropped
//                           mass; wavelets, dim, nonpositive and completed entries)
//   BM_LocalPlanLongHorizon/<depth>: the paper's eigenpencil (AugmentedSolve::eigenpencil) with
//                           k_LP = 16 · 2^l and K = 1 % of |X|
//   BM_Occupancy/<depth>/<every_state | drop_x>: the default re-plan's occupancy alone, over every
//                           state (occupancy_from_transposed) or on its support with relative drop
//                           x (occupancy_on_support), and its ℓ₁ distance to the every-state one
//   BM_GlobalPlanBalanced/<depth>: plan_galerkin balanced (what `dwplan fractal` runs at depth ≥ 3)
//   BM_BellmanRegion/<depth>/<per-mille>: the balanced Bellman region on that plan's v̂
//                           (bellman_region_refiner.hpp; the fractal's global + local on the
//                           localized tree): setup (B) + one re-plan from the start room centre,
//                           region share 6 % (the fractal default) or 2 %
// and the ratio local / global in the local benchmarks' counters. 2 threads.
#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "dwplan/local/bellman_region_refiner.hpp"
#include "dwplan/local/localized_local_planner.hpp"
#include "dwplan/planning/galerkin_planner.hpp"
#include "dwplan/planning/task.hpp"
#include "dwplan/tree/localized_tree.hpp"
#include "fractal_chain_fixture.hpp"

namespace dwplan {
namespace {

constexpr int kThreads = 2;

struct Fixture {
  const bench::FractalChain* fc = nullptr;
  Task task;
  LocalizedTree tree;
  int level = 0;
  GalerkinOperators ops;
  PlanResult plan, balanced_plan;
  Eigen::SparseVector<double> p_passive;
  double global_seconds = 0, balanced_seconds = 0;
};

std::map<int, std::unique_ptr<Fixture>>& fixtures() {
  static std::map<int, std::unique_ptr<Fixture>> f;
  return f;
}

std::unique_ptr<Fixture> make_fixture(int depth) {
  auto f = std::make_unique<Fixture>();
  f->fc = &bench::fractal_chain(depth);
  const FractalWorld& w = f->fc->world;
  f->task.h = ChainOptions{}.h;
  f->task.q = w.cost(w.states);
  LocalizedTreeOptions to;
  to.threads = kThreads;
  const Eigen::MatrixXd coords = f->fc->chain.states;
  f->tree = LocalizedTree::build(f->fc->chain.P, to, &coords);
  f->level = f->tree.levels();
  for (int j = 0; j <= f->tree.levels(); ++j)
    if (f->tree.dim(j) <= 2 * w.room_count()) {
      f->level = j;
      break;
    }
  f->ops = GalerkinOperators::build(f->tree, f->fc->chain.P, f->level, kThreads);
  Eigen::Index start = 0;
  (w.states.rowwise() - w.start.transpose()).rowwise().squaredNorm().minCoeff(&start);
  f->p_passive.resize(f->fc->chain.P.cols());
  for (TransitionMatrix::InnerIterator it(f->fc->chain.P, start); it; ++it)
    f->p_passive.insert(it.index()) = it.value();
  return f;
}

GalerkinPlannerOptions global_options() {
  GalerkinPlannerOptions o;
  o.threads = kThreads;
  return o;
}

void BM_GlobalPlan(benchmark::State& state, int depth) {
  Fixture& f = *fixtures().at(depth);
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    f.plan = plan_galerkin(f.tree, f.ops, f.fc->chain.P, f.task, global_options());
    f.global_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    state.SetIterationTime(f.global_seconds);
  }
  state.counters["states"] = static_cast<double>(f.tree.states());
  state.counters["level"] = f.level;
  state.counters["bases"] = static_cast<double>(f.tree.dim(f.level));
  state.counters["converged"] = f.plan.status == EigenStatus::converged ? 1 : 0;
}

void BM_LocalPlan(benchmark::State& state, int depth, bool tuned) {
  Fixture& f = *fixtures().at(depth);
  if (f.plan.v.size() == 0)
    f.plan = plan_galerkin(f.tree, f.ops, f.fc->chain.P, f.task, global_options());
  LocalizedLocalOptions o;
  o.threads = kThreads;
  if (tuned) {  // the depth-2 test's eigenpencil row: a horizon to the goal, K = 1 % of |X|
    o.solve = AugmentedSolve::eigenpencil;
    o.k_lp = 16 << f.level;
    o.top_k = f.tree.states() / 100;
  }
  LocalizedLocalResult r;
  double setup = 0, total = 0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    const LocalizedLocalPlanner planner(f.tree, f.ops, f.fc->chain.P, f.task, f.plan, o);
    r = planner.plan(f.p_passive);
    total = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    setup = planner.setup_seconds();
    state.SetIterationTime(total);
  }
  state.counters["wavelets"] = static_cast<double>(r.wavelets);
  state.counters["dim"] = static_cast<double>(r.dim);
  state.counters["k_lp"] = r.k_lp;
  state.counters["converged"] = r.status == EigenStatus::converged ? 1 : 0;
  state.counters["nonpositive"] = static_cast<double>(r.nonpositive);
  state.counters["completed"] = static_cast<double>(r.completed);
  state.counters["setup_s"] = setup;
  state.counters["replan_s"] = r.seconds;
  state.counters["lambda"] = r.lambda;
  state.counters["occupancy_s"] = r.occupancy_seconds;
  state.counters["support"] = static_cast<double>(r.occupancy_support);
  state.counters["dropped"] = r.occupancy_dropped;
  state.counters["score_s"] = r.score_seconds;
  state.counters["form_s"] = r.form_seconds;
  state.counters["solve_s"] = r.solve_seconds;
  state.counters["unpack_s"] = r.unpack_seconds;
  if (f.global_seconds > 0) state.counters["local_over_global"] = total / f.global_seconds;
  std::fprintf(stderr,
               "depth %d: local %s (%s), dim %lld, %lld wavelets, %.3f s vs global %.3f s\n", depth,
               r.method.c_str(), to_string(r.status), static_cast<long long>(r.dim),
               static_cast<long long>(r.wavelets), total, f.global_seconds);
}

// The occupancy of the default re-plan (k_LP = 4 · 2^l from the start room centre) alone: over
// every state (occupancy_from_transposed, drop < 0 here) or on its support with a relative drop.
void BM_Occupancy(benchmark::State& state, int depth, double drop) {
  Fixture& f = *fixtures().at(depth);
  if (f.plan.v.size() == 0)
    f.plan = plan_galerkin(f.tree, f.ops, f.fc->chain.P, f.task, global_options());
  const TransitionMatrix& P = f.fc->chain.P;
  const TransitionMatrix pt = optimal_transition_transposed(P, f.plan.v);
  const Eigen::VectorXd p1 = optimal_first_step_from_values(f.p_passive, f.plan.v);
  const int k_lp = 4 << f.level;
  const Eigen::VectorXd exact = occupancy_from_transposed(pt, p1, k_lp, kThreads);
  SparseOccupancy occ;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    if (drop < 0)
      occ.d = occupancy_from_transposed(pt, p1, k_lp, kThreads);
    else
      occ = occupancy_on_support(pt, P, p1, k_lp, drop);
    state.SetIterationTime(
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  state.counters["support"] = static_cast<double>(occ.max_support);
  state.counters["dropped"] = occ.dropped_mass;
  state.counters["l1_error"] = (occ.d - exact).lpNorm<1>();
}

void BM_GlobalPlanBalanced(benchmark::State& state, int depth) {
  Fixture& f = *fixtures().at(depth);
  GalerkinPlannerOptions o = global_options();
  o.balanced = true;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    f.balanced_plan = plan_galerkin(f.tree, f.ops, f.fc->chain.P, f.task, o);
    f.balanced_seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    state.SetIterationTime(f.balanced_seconds);
  }
  state.counters["bases"] = static_cast<double>(f.tree.dim(f.level));
  state.counters["converged"] = f.balanced_plan.status == EigenStatus::converged ? 1 : 0;
}

void BM_BellmanRegion(benchmark::State& state, int depth, int per_mille) {
  Fixture& f = *fixtures().at(depth);
  if (f.balanced_plan.v.size() == 0) {
    GalerkinPlannerOptions o = global_options();
    o.balanced = true;
    f.balanced_plan = plan_galerkin(f.tree, f.ops, f.fc->chain.P, f.task, o);
  }
  BellmanRegionOptions o;
  o.max_region_share = per_mille / 1000.0;
  o.threads = kThreads;
  RegionRefinement r;
  double setup = 0, total = 0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    const BellmanRegionRefiner refiner(f.fc->chain.P, f.task, f.balanced_plan.v,
                                       f.balanced_plan.lambda, o);
    setup = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    r = refiner.refine(f.p_passive);
    total = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    state.SetIterationTime(total);
  }
  state.counters["region_states"] = static_cast<double>(r.region_states);
  state.counters["floored"] = static_cast<double>(r.floored);
  state.counters["setup_s"] = setup;
  state.counters["replan_s"] = r.seconds;
  if (f.balanced_seconds > 0) state.counters["local_over_global"] = total / f.balanced_seconds;
  std::fprintf(stderr,
               "depth %d: Bellman region %.1f %%, %lld states, setup %.3f s + re-plan %.3f s vs "
               "balanced global %.3f s\n",
               depth, per_mille / 10.0, static_cast<long long>(r.region_states), setup, r.seconds,
               f.balanced_seconds);
}

std::vector<int> depths() {
  const char* env = std::getenv("DWPLAN_BENCH_DEPTHS");
  std::stringstream in(env ? env : "3,4");
  std::vector<int> out;
  for (std::string item; std::getline(in, item, ',');) out.push_back(std::stoi(item));
  return out;
}

}  // namespace
}  // namespace dwplan

int main(int argc, char** argv) {
  using namespace dwplan;
  benchmark::Initialize(&argc, argv);
  for (int depth : depths()) {
    const auto t0 = std::chrono::steady_clock::now();
    fixtures()[depth] = make_fixture(depth);
    const Fixture& f = *fixtures().at(depth);
    std::fprintf(stderr, "depth %d: %lld states, room level %d (%lld bases), setup %.1f s\n", depth,
                 static_cast<long long>(f.tree.states()), f.level,
                 static_cast<long long>(f.tree.dim(f.level)),
                 std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    const std::string d = std::to_string(depth);
    benchmark::RegisterBenchmark(("BM_GlobalPlan/" + d).c_str(), BM_GlobalPlan, depth)
        ->UseManualTime()
        ->Iterations(1)
        ->Unit(benchmark::kMillisecond);
    for (bool tuned : {false, true})
      benchmark::RegisterBenchmark(
          ((tuned ? "BM_LocalPlanLongHorizon/" : "BM_LocalPlan/") + d).c_str(), BM_LocalPlan, depth,
          tuned)
          ->UseManualTime()
          ->Iterations(1)
          ->Unit(benchmark::kMillisecond);
    for (double drop : {-1.0, 0.0, 1e-12, 1e-9})
      benchmark::RegisterBenchmark(("BM_Occupancy/" + d + "/" +
                                    (drop < 0 ? std::string("every_state")
                                              : "drop_" +
                                                    [&] {
                                                      char b[16];
                                                      std::snprintf(b, sizeof b, "%g", drop);
                                                      return std::string(b);
                                                    }()))
                                       .c_str(),
                                   BM_Occupancy, depth, drop)
          ->UseManualTime()
          ->Iterations(3)
          ->Unit(benchmark::kMillisecond);
    benchmark::RegisterBenchmark(("BM_GlobalPlanBalanced/" + d).c_str(), BM_GlobalPlanBalanced,
                                 depth)
        ->UseManualTime()
        ->Iterations(1)
        ->Unit(benchmark::kMillisecond);
    for (int per_mille : {60, 20})
      benchmark::RegisterBenchmark(
          ("BM_BellmanRegion/" + d + "/" + std::to_string(per_mille)).c_str(), BM_BellmanRegion,
          depth, per_mille)
          ->UseManualTime()
          ->Iterations(1)
          ->Unit(benchmark::kMillisecond);
  }
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
