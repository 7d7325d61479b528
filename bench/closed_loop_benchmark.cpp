// The fractal closed loop of issue 5 (paper Sections V and VI-A): receding-horizon control of the
// single integrator (h = 0.01, σ = 1) with the full-resolution desirability z (shift-invert on
// Q P at residual 1e-12), from the centre of the furthest-left, uppermost room
// (FractalWorld::start) to the goal disk. The world, chain and z are built once per depth before
// timing.
//
// BM_ClosedLoop/<depth>/<walls>: DWPLAN_BENCH_RUNS (default 100) seeded runs (seed 2017, run i
//   seeded by run_seed(2017, i)), ClosedLoopOptions defaults (k_RHC = 10, τ_r = h, 10 substeps
//   per h, 120 s limit); walls = 0: CollisionPolicy::fail (a wall contact ends the run), 1: stay
//   (a blocked substep is discarded and counted, as the chain's removed transitions).
//   Counters: success_rate, successes, collisions, timeouts, mean_time / std_time / mean_cost /
//   std_cost / mean_control_cost (successful runs), mean_end_time (all runs: for `fail`, the
//   mean time to the first wall contact), mean_contacts (stay), replans_per_s; and the model's
//   own answer for comparison: chain_hit_time and chain_cost, the expected first-passage time
//   (h per step) and cost (h q + KL(P*‖P) per step) of the optimal chain P* into the goal disk,
//   averaged over the first-step law from the start (sparse LU of I − P*_FF).
// BM_ClosedLoopPolicy/<policy>: the three policies of `dwplan fractal` on the depth-2 task with its
//   defaults (k_RHC = 10, τ_r = 0.05 s, CollisionPolicy::stay, DWPLAN_BENCH_RUNS runs, seed
//   2017): 0 = full-resolution z, 1 = the global level-8 plan ẑ_8 (Algorithm 2, Bellman
//   completion), 2 = global + local (LocalPlanner with stationary_share 0.04 and a Bellman
//   region of ≤ 6 % of |X|, re-planned every k_LP = 256 chain steps). The tree is cached
//   (bench::cached_tree). Counters as BM_ClosedLoop plus cost_ratio (mean cost over the
//   full-resolution policy's, measured in the same process) and added_share (local: states
//   re-solved at full resolution at the start, share of |X|).
// BM_Replan/<depth>: one receding-horizon plan (p(·|x_cur), k_RHC − 1 sparse steps of P*, y_new,
//   u*) from states cycling through the start room. Counter: law_nnz (support of Pr(x[k_RHC])).
#include <benchmark/benchmark.h>

#include <Eigen/SparseLU>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "blas_context.hpp"  // records the loaded BLAS in the context
#include "dwplan/control/closed_loop.hpp"
#include "dwplan/local/local_planner.hpp"
#include "dwplan/planning/multiscale_planner.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "dwplan/planning/task.hpp"
#include "dwplan/world/fractal_world.hpp"
#include "planning_fixture.hpp"

namespace {

using namespace dwplan;

struct FractalControl {
  FractalWorld fw;
  SingleIntegrator dynamics{2, 1.0};  // σ = 1 (Section VI-A)
  ChainOptions options;
  MarkovChain chain;
  EigenResult reference;
  std::unique_ptr<PassiveTransitionModel> model;
  ClosedLoopTask task;
  Task chain_task;  // q on the samples, h
  double chain_hit_time = 0, chain_cost = 0;
  explicit FractalControl(int depth) : fw(make_fractal_world(options_for(depth))) {
    options.h = 0.01;
    chain = build_markov_chain(fw.states, dynamics, &fw.world, options);
    Task t;
    t.h = options.h;
    t.q = fw.cost(fw.states);
    chain_task = t;
    const Eigen::VectorXd w = t.weights();
    QPOperator A(chain.P, w);
    EigenOptions eo;
    eo.tolerance = 1e-12;
    reference = shift_invert(A, eo);
    model = std::make_unique<PassiveTransitionModel>(chain, dynamics, &fw.world, options);
    task.goal = goal_ball(fw.goal_center, fw.options.goal_radius);
    const Eigen::Vector2d g = fw.goal_center;
    const double r = fw.options.goal_radius, in = fw.options.goal_cost, out = fw.options.free_cost;
    task.q = [g, r, in, out](const Eigen::VectorXd& x) { return (x - g).norm() <= r ? in : out; };
    if (reference.ok()) first_passage(t);
  }
  // T = h + P*_FF T and C = h q + KL + P*_FF C off the goal (F), 0 in it.
  void first_passage(const Task& t) {
    const OptimalPropagator pi(chain.P, reference.z);
    const TransitionMatrix ps = pi.matrix();
    const Eigen::Index n = ps.rows();
    std::vector<char> in_goal(static_cast<std::size_t>(n));
    for (Eigen::Index i = 0; i < n; ++i)
      in_goal[static_cast<std::size_t>(i)] = task.goal(fw.states.row(i).transpose()) ? 1 : 0;
    std::vector<Eigen::Triplet<double>> trip;
    Eigen::VectorXd bt = Eigen::VectorXd::Zero(n), bc = Eigen::VectorXd::Zero(n);
    for (Eigen::Index i = 0; i < n; ++i) {
      trip.emplace_back(i, i, 1.0);
      if (in_goal[static_cast<std::size_t>(i)]) continue;
      double kl = 0;
      for (TransitionMatrix::InnerIterator it(ps, i); it; ++it) {
        kl += it.value() * std::log(it.value() / chain.P.coeff(i, it.col()));
        if (!in_goal[static_cast<std::size_t>(it.col())])
          trip.emplace_back(i, it.col(), -it.value());
      }
      bt[i] = options.h;
      bc[i] = options.h * t.q[i] + kl;
    }
    Eigen::SparseMatrix<double> m(n, n);
    m.setFromTriplets(trip.begin(), trip.end());
    Eigen::SparseLU<Eigen::SparseMatrix<double>> lu(m);
    if (lu.info() != Eigen::Success) return;
    const Eigen::VectorXd time = lu.solve(bt), cost = lu.solve(bc);
    const Eigen::SparseVector<double> p1 = pi.first_step((*model)(fw.start));
    for (Eigen::SparseVector<double>::InnerIterator it(p1); it; ++it) {
      chain_hit_time += it.value() * time[it.index()];
      chain_cost += it.value() * cost[it.index()];
    }
  }
  static FractalOptions options_for(int depth) {
    FractalOptions o;
    o.depth = depth;
    return o;
  }
};

FractalControl& fixture(int depth) {
  static std::map<int, std::unique_ptr<FractalControl>> f;
  auto& slot = f[depth];
  if (!slot) slot = std::make_unique<FractalControl>(depth);
  return *slot;
}

int bench_runs() {
  const char* env = std::getenv("DWPLAN_BENCH_RUNS");
  return env ? std::max(1, std::atoi(env)) : 100;
}

void set_stats_counters(benchmark::State& state, const ClosedLoopResult& r) {
  const ClosedLoopStats& s = r.stats;
  state.counters["success_rate"] = s.success_rate;
  state.counters["successes"] = s.successes;
  state.counters["collisions"] = s.collisions;
  state.counters["timeouts"] = s.timeouts;
  state.counters["mean_time"] = s.mean_time;
  state.counters["std_time"] = s.std_time;
  state.counters["mean_cost"] = s.mean_cost;
  state.counters["std_cost"] = s.std_cost;
  state.counters["mean_control_cost"] = s.mean_control_cost;
  state.counters["mean_contacts"] = s.mean_contacts;
  double end = 0, replans = 0;
  for (const ClosedLoopRun& run : r.runs) {
    end += run.time;
    replans += run.replans;
  }
  state.counters["mean_end_time"] = end / std::max<std::size_t>(r.runs.size(), 1);
  state.counters["replans_per_s"] = replans / std::max(r.seconds, 1e-9);
}

void BM_ClosedLoop(benchmark::State& state) {
  const int depth = static_cast<int>(state.range(0));
  FractalControl& f = fixture(depth);
  if (!f.reference.ok()) {
    state.SkipWithError(("reference z not converged: " + f.reference.message).c_str());
    return;
  }
  ClosedLoopOptions o;
  o.collision = state.range(1) == 0 ? CollisionPolicy::fail : CollisionPolicy::stay;
  o.record_trajectory = false;
  const ClosedLoopSimulator sim(*f.model, o);
  const int runs = bench_runs();
  ClosedLoopResult r;
  for (auto _ : state) {
    r = sim.run_many(f.fw.start, fixed_policy(f.reference.z), f.task, runs, 2017);
  }
  set_stats_counters(state, r);
  state.counters["chain_hit_time"] = f.chain_hit_time;
  state.counters["chain_cost"] = f.chain_cost;
  state.SetLabel(std::string("walls=") + to_string(o.collision) + " runs=" + std::to_string(runs));
}

// The depth-2 planners of BM_ClosedLoopPolicy, built once.
struct FractalPolicies {
  DiffusionWaveletTree tree;
  PlanResult global;
  std::unique_ptr<LocalPlanner> local;
  double full_cost = 0;  // mean cost of the full-resolution policy, set by its run
};

FractalPolicies& policies(FractalControl& f) {
  static std::unique_ptr<FractalPolicies> p = [&f] {
    auto x = std::make_unique<FractalPolicies>();
    x->tree = bench::cached_tree(f.chain.P, f.fw.states, "closed_loop_benchmark");
    PlannerOptions po;
    po.level = 8;
    x->global = plan_multiscale(x->tree, f.chain.P, f.chain_task, po);
    LocalPlanOptions lo;
    lo.k_lp = 256;
    lo.method = LocalMethod::bellman_region;
    lo.stationary_share = 0.04;
    lo.max_region_share = 0.06;
    x->local = std::make_unique<LocalPlanner>(x->tree, f.chain.P, f.chain_task, x->global, lo);
    return x;
  }();
  return *p;
}

void BM_ClosedLoopPolicy(benchmark::State& state) {
  FractalControl& f = fixture(2);
  if (!f.reference.ok()) {
    state.SkipWithError(("reference z not converged: " + f.reference.message).c_str());
    return;
  }
  FractalPolicies& p = policies(f);
  ClosedLoopOptions o;
  o.collision = CollisionPolicy::stay;
  o.replan_interval = 0.05;
  o.record_trajectory = false;
  const ClosedLoopSimulator sim(*f.model, o);
  const int policy = static_cast<int>(state.range(0));
  const LocalPlanner& local = *p.local;
  const PassiveTransitionModel& passive = *f.model;
  const int every = static_cast<int>(std::lround(256 * f.options.h / sim.replan_interval()));
  const PolicyFactory factory = policy == 0   ? fixed_policy(f.reference.z)
                                : policy == 1 ? fixed_policy(p.global.z)
                                              : periodic_policy(
                                                    [&local, &passive](const Eigen::VectorXd& x) {
                                                      return local.plan(passive(x)).solution.z;
                                                    },
                                                    every);
  const int runs = bench_runs();
  ClosedLoopResult r;
  for (auto _ : state) r = sim.run_many(f.fw.start, factory, f.task, runs, 2017);
  set_stats_counters(state, r);
  if (policy == 0) p.full_cost = r.stats.mean_cost;
  if (p.full_cost > 0) state.counters["cost_ratio"] = r.stats.mean_cost / p.full_cost;
  if (policy == 2) {
    const LocalPlanResult start = local.plan(passive(f.fw.start));
    state.counters["added_share"] =
        static_cast<double>(start.region_states +
                            static_cast<std::int64_t>(local.stationary_states().size())) /
        static_cast<double>(f.chain.P.rows());
  }
  static const char* names[] = {"full resolution", "global level 8", "global + local"};
  state.SetLabel(std::string(names[policy]) + " runs=" + std::to_string(runs));
}

void BM_Replan(benchmark::State& state) {
  const int depth = static_cast<int>(state.range(0));
  FractalControl& f = fixture(depth);
  const OptimalPropagator pi(f.chain.P, f.reference.z);
  RecedingHorizonOptions ro;
  const int room = f.fw.start_room;
  std::vector<Eigen::Index> starts;
  for (Eigen::Index n = 0; n < f.fw.states.rows(); ++n)
    if (f.fw.room[static_cast<std::size_t>(n)] == room) starts.push_back(n);
  std::size_t k = 0;
  double nnz = 0;
  std::int64_t plans = 0;
  for (auto _ : state) {
    // A point between two samples, so x_cur is not a sample.
    const Eigen::VectorXd x = 0.5 * (f.fw.states.row(starts[k % starts.size()]) +
                                     f.fw.states.row(starts[(k + 1) % starts.size()]))
                                        .transpose();
    ++k;
    const RecedingHorizonPlan plan = plan_receding_horizon(*f.model, pi, x, ro);
    nnz += static_cast<double>(plan.law.nonZeros());
    ++plans;
    benchmark::DoNotOptimize(plan.control.weight().data());
  }
  state.counters["law_nnz"] = nnz / std::max<std::int64_t>(plans, 1);
}

BENCHMARK(BM_ClosedLoop)
    ->ArgsProduct({{1, 2}, {0, 1}})
    ->Iterations(1)
    ->Unit(benchmark::kSecond)
    ->UseRealTime();
BENCHMARK(BM_ClosedLoopPolicy)  // policy 0 first: it sets the cost ratio's denominator
    ->DenseRange(0, 2)
    ->Iterations(1)
    ->Unit(benchmark::kSecond)
    ->UseRealTime();
BENCHMARK(BM_Replan)->Arg(1)->Arg(2)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
