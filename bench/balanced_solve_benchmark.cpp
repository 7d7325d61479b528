// Plain vs balanced full-resolution solves on the fractal family (issue 14): the fractal goal
// task with the single integrator (σ = 1, h = 0.01, Section VI-A), depths from
// DWPLAN_BENCH_DEPTHS (default "3,4"). The chain is built once per depth before timing.
//
// BM_Plain/<depth>: shift_invert at residual 1e-13 on Q P, v = −log z.
// BM_Balanced/<depth>: balanced_solve(shift_invert, tolerance 1e-13), rounds until the log-form
//   Bellman certificate is ≤ 1e-10. Per-round details (range of log s, unresolved states and of
//   them the measured and kept ones, overshoot rounds, the guess's rate, certificate, solver
//   time) go to stderr.
// Counters: max_v, v_start (the state nearest the fractal world's start), cert_max and cert_rms
//   (bellman_certificate of v), door_hops (start room → goal room), rounds (balanced; plain: 0),
//   ok (1 = converged / certified), v_start_err (plain − balanced at the start, once the balanced
//   solve of that depth has run), time_ratio (balanced / plain seconds, once both have run).
#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "blas_context.hpp"  // records the loaded BLAS in the context
#include "dwplan/chain/dynamics.hpp"
#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/planning/balanced_solve.hpp"
#include "dwplan/planning/bellman_certificate.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "dwplan/planning/task.hpp"
#include "dwplan/world/fractal_world.hpp"

namespace {

using namespace dwplan;

constexpr double kTolerance = 1e-13;

struct Fixture {
  explicit Fixture(FractalWorld w) : world(std::move(w)) {}
  FractalWorld world;
  MarkovChain chain;
  Task task;
  Eigen::VectorXd weights;
  Eigen::Index start = 0;
  int door_hops = 0;
  double plain_seconds = 0, balanced_seconds = 0;
  double plain_v_start = 0, balanced_v_start = 0;
  bool plain_done = false, balanced_done = false;
};

std::map<int, std::unique_ptr<Fixture>>& fixtures() {
  static std::map<int, std::unique_ptr<Fixture>> f;
  return f;
}

std::unique_ptr<Fixture> make_fixture(int depth) {
  FractalOptions fo;
  fo.depth = depth;
  auto f = std::make_unique<Fixture>(make_fractal_world(fo));
  ChainOptions co;
  co.h = 0.01;
  SingleIntegrator dynamics(2, 1.0);  // σ = 1 (Section VI-A)
  f->chain = build_markov_chain(f->world.states, dynamics, &f->world.world, co);
  f->task.h = co.h;
  f->task.q = f->world.cost(f->world.states);
  f->weights = f->task.weights();
  (f->world.states.rowwise() - f->world.start.transpose())
      .rowwise()
      .squaredNorm()
      .minCoeff(&f->start);
  f->door_hops = static_cast<int>(f->world.rooms_on_the_way().size()) - 1;
  return f;
}

void set_common(benchmark::State& state, const Fixture& f, const Eigen::VectorXd& v,
                const BellmanCertificate& cert) {
  state.counters["max_v"] = v.maxCoeff() - v.minCoeff();
  state.counters["v_start"] = v[f.start] - v.minCoeff();
  state.counters["cert_max"] = cert.max_abs;
  state.counters["cert_rms"] = cert.rms;
  state.counters["door_hops"] = f.door_hops;
}

void BM_Plain(benchmark::State& state, int depth) {
  Fixture& f = *fixtures().at(depth);
  QPOperator A(f.chain.P, f.weights, 0);
  EigenOptions eo;
  eo.tolerance = kTolerance;
  EigenResult r;
  for (auto _ : state) {
    r = shift_invert(A, eo);
    state.SetIterationTime(r.seconds);
  }
  const Eigen::VectorXd v = value_from_desirability(r.z);
  const BellmanCertificate cert = bellman_certificate(f.chain.P, f.task, v);
  set_common(state, f, v, cert);
  state.counters["rounds"] = 0;
  state.counters["ok"] = r.ok() ? 1 : 0;
  state.counters["needs_balancing"] = needs_balancing(r.z) ? 1 : 0;
  f.plain_seconds = r.seconds;
  f.plain_v_start = v[f.start] - v.minCoeff();
  f.plain_done = true;
  if (f.balanced_done) {
    state.counters["v_start_err"] = f.plain_v_start - f.balanced_v_start;
    state.counters["time_ratio"] = f.balanced_seconds / f.plain_seconds;
  }
}

void BM_Balanced(benchmark::State& state, int depth) {
  Fixture& f = *fixtures().at(depth);
  BalancedOptions bo;
  bo.eigen.tolerance = kTolerance;
  BalancedResult r;
  for (auto _ : state) {
    r = balanced_solve(PerronSolver::shift_invert, f.chain.P, f.task, bo);
    state.SetIterationTime(r.seconds);
  }
  set_common(state, f, r.v, r.certificate);
  state.counters["rounds"] = static_cast<double>(r.rounds.size());
  state.counters["ok"] = r.converged ? 1 : 0;
  std::fprintf(stderr, "depth %d balanced: %s\n", depth, r.message.c_str());
  for (std::size_t k = 0; k < r.rounds.size(); ++k) {
    const BalancedRound& b = r.rounds[k];
    std::fprintf(stderr,
                 "  round %zu: %s, residual %.2e, %lld its, %lld LU, log s range %.3f, unresolved "
                 "%lld (measured %lld, kept %lld%s), rate %.4f, "
                 "certificate max %.2e rms %.2e, solver %.2f s, round %.2f s\n",
                 k, to_string(b.status), b.residual, static_cast<long long>(b.iterations),
                 static_cast<long long>(b.factorizations), b.log_s_range,
                 static_cast<long long>(b.unresolved), static_cast<long long>(b.measured),
                 static_cast<long long>(b.kept), b.overshoot ? ", overshoot" : "", b.slope,
                 b.certificate_max, b.certificate_rms, b.solver_seconds, b.seconds);
  }
  f.balanced_seconds = r.seconds;
  f.balanced_v_start = r.v[f.start];
  f.balanced_done = true;
  if (f.plain_done) {
    state.counters["v_start_err"] = f.plain_v_start - f.balanced_v_start;
    state.counters["time_ratio"] = f.balanced_seconds / f.plain_seconds;
  }
}

std::vector<int> depths() {
  const char* env = std::getenv("DWPLAN_BENCH_DEPTHS");
  std::stringstream in(env ? env : "3,4");
  std::vector<int> out;
  for (std::string item; std::getline(in, item, ',');) out.push_back(std::stoi(item));
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  for (int depth : depths()) {
    const auto t0 = std::chrono::steady_clock::now();
    fixtures()[depth] = make_fixture(depth);
    const Fixture& f = *fixtures().at(depth);
    std::fprintf(stderr, "depth %d: %lld states, %lld nonzeros, %d door hops, chain %.1f s\n",
                 depth, static_cast<long long>(f.chain.P.rows()),
                 static_cast<long long>(f.chain.P.nonZeros()), f.door_hops,
                 std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    const std::string d = std::to_string(depth);
    benchmark::RegisterBenchmark(("BM_Plain/" + d).c_str(), BM_Plain, depth)
        ->UseManualTime()
        ->Iterations(1)
        ->Unit(benchmark::kMillisecond);
    benchmark::RegisterBenchmark(("BM_Balanced/" + d).c_str(), BM_Balanced, depth)
        ->UseManualTime()
        ->Iterations(1)
        ->Unit(benchmark::kMillisecond);
  }
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
