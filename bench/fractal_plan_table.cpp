// The fractal table of issue 4: per level j of the multiscale planner (Algorithm 2, run down to
// level 0 so every level is solved once), |X_j|, RMS and max v error (all states, best constant
// offset removed), |λ̂−λ|/λ, mean KL of the optimal policies (eq. opt_pi), nonpositive and
// floored ẑ entries, warm and cold iterations and times. Reference: shift-invert at 1e-12.
//
// Usage: fractal_plan_table [depth=2] [tree_precision=1e-6] [dense_max=400] [tolerance=1e-8]
//                           [threads=0] [solver=power|arnoldi] [max_iterations=100000]
//                           [cold_starts=1]
#include <cstdio>
#include <cstdlib>
#include <string>

#include "blas_context.hpp"  // records the loaded BLAS in the context
#include "dwplan/planning/multiscale_planner.hpp"
#include "dwplan/planning/planning_metrics.hpp"
#include "planning_fixture.hpp"

int main(int argc, char** argv) {
  using namespace dwplan;
  const int depth = argc > 1 ? std::atoi(argv[1]) : 2;
  const double precision = argc > 2 ? std::atof(argv[2]) : 1e-6;
  const long dense_max = argc > 3 ? std::atol(argv[3]) : 400;
  const double tolerance = argc > 4 ? std::atof(argv[4]) : 1e-8;
  const int threads = argc > 5 ? std::atoi(argv[5]) : 0;
  const std::string solver = argc > 6 ? argv[6] : "power";
  const int max_iterations = argc > 7 ? std::atoi(argv[7]) : 100000;
  const bool cold = argc > 8 ? std::atoi(argv[8]) != 0 : true;
  try {
    auto f = bench::make_fractal_planning(depth, precision, threads);
    const EigenResult& ref = f->reference;
    const Eigen::VectorXd v = value_from_desirability(ref.z);
    std::printf(
        "depth %d: |X| = %lld, nnz P = %lld, chain %.2f s, tree %.2f s (J = %d, eps = %g)\n", depth,
        static_cast<long long>(f->chain.P.rows()), static_cast<long long>(f->chain.P.nonZeros()),
        f->chain_seconds, f->tree_seconds, f->tree.levels(), precision);
    std::printf(
        "reference shift_invert: %s lambda = %.15g residual %.2e, %lld solves, %lld LU, %.2f s;"
        " v range %.4g\n",
        to_string(ref.status), ref.lambda, ref.residual, static_cast<long long>(ref.iterations),
        static_cast<long long>(ref.factorizations), ref.seconds, v.maxCoeff() - v.minCoeff());
    std::printf("blas: %s\n", bench::blas_context().c_str());
    PlannerOptions po;
    po.level = 0;
    po.dense_max_size = dense_max;
    po.tolerance = tolerance;
    po.threads = threads;
    po.cold_start_reference = cold;
    po.max_iterations = max_iterations;
    po.solver = solver == "arnoldi" ? LevelSolver::arnoldi : LevelSolver::power;
    const PlanResult plan = plan_multiscale(f->tree, f->chain.P, f->task, po);
    std::printf("planner: %s (%s); compress %.3f s, solve %.3f s, matvecs warm %lld cold %lld\n",
                to_string(plan.status), plan.message.c_str(), plan.compress_seconds,
                plan.solve_seconds, static_cast<long long>(plan.total_matvecs),
                static_cast<long long>(plan.total_cold_matvecs));
    const auto table =
        plan_accuracy(f->tree, f->chain.P, plan, ref.lambda, ref.z, po.z_floor, threads);
    std::printf("%5s %7s %7s %10s %10s %10s %10s %6s %6s %8s %8s %9s %9s %8s\n", "level", "|X_j|",
                "method", "rms_v", "max_v", "lam_err", "mean_KL", "nonpos", "floor", "warm_it",
                "cold_it", "warm_s", "cold_s", "comp_s");
    for (const LevelAccuracy& r : table)
      std::printf(
          "%5d %7lld %7s %10.3e %10.3e %10.3e %10.3e %6lld %6lld %8lld %8lld %9.4f %9.4f %8.4f\n",
          r.level, static_cast<long long>(r.dim), r.method.c_str(), r.rms_v, r.max_v,
          r.lambda_error, r.mean_kl, static_cast<long long>(r.nonpositive),
          static_cast<long long>(r.floored), static_cast<long long>(r.iterations),
          static_cast<long long>(r.cold_iterations), r.seconds, r.cold_seconds,
          plan.at(r.level).compress_seconds);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fractal_plan_table: %s\n", e.what());
    return 1;
  }
  return 0;
}
