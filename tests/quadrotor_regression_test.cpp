// Accuracy regression reference of the localized quadrotor (issue 15): the 40,000-state Kronecker
// chain P̄ ⊗ P̃ of `dwplan quadrotor` (default axes), both tasks, planned with localized axis
// trees and the Galerkin pencil (plan_kronecker_galerkin, defaults, output level 2 so that every
// compressed level 2 … J of one coarse-to-fine sweep is judged), against the full-resolution
// solve. Kept in datasets/regression/quadrotor_localized.json; part of the regression_tests
// binary, so scripts/regenerate_references.sh (DWPLAN_REGENERATE_REFERENCES=1) rewrites it with
// the others. Per level j: the dimension and method (exact), λ̂_j, ẑ_j = Φ_j w_j's nonpositive
// count, and the v errors after the two completions the CLI offers (floor only at every level,
// --refine-below 0.1 at levels ≤ 4; both with λ̂_j), over the states with z ≥ 1e-8 max z (below
// that v is not resolved by the reference either). Tolerances: datasets/regression/README.md.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "dwplan/io/atomic_output.hpp"
#include "dwplan/planning/planning_metrics.hpp"
#include "dwplan/quadrotor/kronecker.hpp"
#include "dwplan/quadrotor/kronecker_completion.hpp"
#include "dwplan/quadrotor/kronecker_galerkin_planner.hpp"
#include "dwplan/quadrotor/kronecker_planner.hpp"
#include "dwplan/quadrotor/quadrotor_outer_loop.hpp"
#include "dwplan/quadrotor/quadrotor_tasks.hpp"
#include "dwplan/quadrotor/reduced_quadrotor.hpp"
#include "dwplan/tree/localized_tree.hpp"
#include "regression_reference.hpp"

namespace dwplan {
namespace {

using nlohmann::json;

constexpr double kLambdaRelTol = 1e-9;    // Arnoldi at residual 1e-10 (level 0)
constexpr double kLevelLambdaTol = 1e-8;  // λ̂_j: dense or Arnoldi at 1e-10 on S_j
constexpr double kZTol = 1e-7;            // z at max z = 1
constexpr double kVAbsTol = 1e-6;         // v errors: abs + rel
constexpr double kVRelTol = 1e-3;
constexpr double kCountShare = 0.01;  // nonpositive / re-solved counts: share of the states
constexpr double kResolved = 1e-8;    // v errors over z ≥ kResolved · max z
constexpr int kOutputLevel = 2;
// The --refine-below 0.1 completion is judged up to the CLI's level 4: above it λ̂_j is so far
// below λ (50–80 %) that λ̂ I − Q_F P_FF is indefinite and BiCGSTAB/GMRES end unconverged after
// 2,000 iterations (measured at levels 6–8), an iterate no build reproduces to 1e-3.
constexpr int kLastRefinedLevel = 4;
constexpr int kFingerprintSamples = 16;
const char* const kName = "quadrotor_localized";

using regression::regenerating;
std::string reference_path() { return regression::reference_path(kName); }

json compute() {
  ReducedAxisOptions ao;  // `dwplan quadrotor`'s axes
  const ReducedAxis ax = build_reduced_axis(QuadrotorAxis::x, ao);
  const ReducedAxis ay = build_reduced_axis(QuadrotorAxis::y, ao);
  const Eigen::MatrixXd cx = ax.chain.states, cy = ay.chain.states;
  const LocalizedTree tx = LocalizedTree::build(ax.chain.P, LocalizedTreeOptions{}, &cx);
  const LocalizedTree ty = LocalizedTree::build(ay.chain.P, LocalizedTreeOptions{}, &cy);
  const QuadrotorOuterLoop loop(ax, ay, ao, QuadrotorLoopOptions{});
  const std::vector<LocalizedKroneckerSubspace> subspaces = {{ax.chain.P, tx}, {ay.chain.P, ty}};
  const std::vector<KroneckerFactor> factors = {KroneckerFactor(ax.chain.P),
                                                KroneckerFactor(ay.chain.P)};
  json dims = json::array();
  for (int j = 0; j <= std::min(tx.levels(), ty.levels()); ++j)
    dims.push_back({tx.dim(j), ty.dim(j)});
  json out = {{"case", kName},
              {"description",
               "dwplan quadrotor's 40,000-state chain (default axes), tasks 1 and 2; localized "
               "axis trees (LocalizedTreeOptions defaults), plan_kronecker_galerkin (defaults, "
               "output level 2); reference: Arnoldi on Q (P_x kron P_y), residual 1e-10"},
              {"axis_states", ax.chain.P.rows()},
              {"nnz", {ax.chain.P.nonZeros(), ay.chain.P.nonZeros()}},
              {"tree_dims", dims}};
  json tasks = json::object();
  for (int which : {1, 2}) {
    const QuadrotorTask qt = make_quadrotor_task(quadrotor_scenario(which), QuadrotorTaskCosts(),
                                                 loop.states(), loop.h(), loop.arena_half_width());
    KroneckerPlannerOptions po;  // level 0 of `dwplan quadrotor`
    po.coarsest = 0;
    po.solver = LevelSolver::arnoldi;
    po.tolerance = 1e-10;
    const PlanResult full = plan_kronecker(ax.chain.P, ax.tree, ay.chain.P, ay.tree, qt.task, po);
    if (full.status != EigenStatus::converged)
      throw std::runtime_error("full-resolution reference: " + full.message);
    const Eigen::VectorXd z = full.z / full.z.maxCoeff();
    const Eigen::VectorXd v = -z.array().log();
    std::vector<char> resolved(static_cast<std::size_t>(z.size()));
    for (Eigen::Index n = 0; n < z.size(); ++n)
      resolved[static_cast<std::size_t>(n)] = z[n] >= kResolved;
    json samples = json::array();
    for (int k = 0; k < kFingerprintSamples; ++k) {
      const Eigen::Index i = (z.size() - 1) * k / (kFingerprintSamples - 1);
      samples.push_back({{"index", i}, {"z", z[i]}});
    }
    KroneckerGalerkinOptions go;
    go.level = kOutputLevel;
    const PlanResult plan = plan_kronecker_galerkin(subspaces, qt.task, go);
    json levels = json::array();
    for (const PlannerLevel& lv : plan.levels) {
      const Eigen::VectorXd raw =
          kronecker_apply(kronecker_localized_basis(subspaces, lv.level), lv.w);
      json level = {{"level", lv.level},
                    {"dim", lv.dim},
                    {"method", lv.method},
                    {"status", to_string(lv.status)},
                    {"lambda", lv.lambda},
                    {"lambda_error", eigenvalue_relative_error(full.lambda, lv.lambda)}};
      for (double refine : {0.0, 0.1}) {
        if (refine > 0 && lv.level > kLastRefinedLevel) continue;
        KroneckerCompletionOptions co;
        co.resolve_below = refine;
        const KroneckerCompletion c =
            complete_desirability_kronecker(factors, qt.task.weights(), lv.lambda, raw, {}, co);
        const ValueErrors e = value_errors(v, c.desirability.v, resolved);
        const std::string key = refine == 0 ? "floor_only" : "refine_0.1";
        level["nonpositive"] = c.desirability.nonpositive;
        level[key] = {{"resolved", c.solved},
                      {"status", to_string(c.status)},
                      {"rms_v_error", e.rms},
                      {"max_v_error", e.max}};
      }
      levels.push_back(level);
    }
    tasks["task" + std::to_string(which)] = {
        {"lambda", full.lambda},
        {"z_fingerprint", {{"sum", z.sum()}, {"norm2", z.norm()}, {"samples", samples}}},
        {"levels", levels}};
  }
  out["tasks"] = tasks;
  return out;
}

TEST(AccuracyRegression, QuadrotorLocalized) {
  const json now = compute();
  if (regenerating()) {
    OutputDirectory(regression::reference_dir())
        .write_text(std::string(kName) + ".json", now.dump(2) + "\n");
    std::cout << "regenerated " << reference_path() << "\n";
    return;
  }
  std::ifstream in(reference_path());
  ASSERT_TRUE(in) << "missing reference " << reference_path()
                  << " (create it with scripts/regenerate_references.sh)";
  const json ref = json::parse(in);
  regression::Comparison r;
  r.exact("axis states", ref.at("axis_states"), now.at("axis_states"));
  r.exact("nnz", ref.at("nnz"), now.at("nnz"));
  r.exact("tree dims", ref.at("tree_dims"), now.at("tree_dims"));
  const double n = std::pow(now.at("axis_states").get<double>(), 2);
  for (const char* task : {"task1", "task2"}) {
    const std::string t = std::string(task) + " ";
    const json& rt = ref.at("tasks").at(task);
    const json& nt = now.at("tasks").at(task);
    r.close(t + "lambda", rt["lambda"], nt["lambda"], 0, kLambdaRelTol);
    const json& rf = rt["z_fingerprint"];
    const json& nf = nt["z_fingerprint"];
    r.close(t + "z sum", rf["sum"], nf["sum"], kZTol * n, 0);
    r.close(t + "z norm2", rf["norm2"], nf["norm2"], kZTol * std::sqrt(n), 0);
    for (std::size_t k = 0; k < rf["samples"].size() && k < nf["samples"].size(); ++k)
      r.close(t + "z[" + rf["samples"][k]["index"].dump() + "]", rf["samples"][k]["z"],
              nf["samples"][k]["z"], kZTol, 0);
    const json& rl = rt["levels"];
    const json& nl = nt["levels"];
    r.exact(t + "levels", rl.size(), nl.size());
    for (std::size_t j = 0; j < rl.size() && j < nl.size(); ++j) {
      const std::string tag = t + "level " + rl[j]["level"].dump() + " ";
      for (const char* key : {"level", "dim", "method", "status"})
        r.exact(tag + key, rl[j][key], nl[j][key]);
      r.close(tag + "lambda", rl[j]["lambda"], nl[j]["lambda"], 0, kLevelLambdaTol);
      r.close(tag + "nonpositive", rl[j]["nonpositive"], nl[j]["nonpositive"], kCountShare * n, 0);
      for (const char* completion : {"floor_only", "refine_0.1"}) {
        r.exact(tag + completion, rl[j].contains(completion), nl[j].contains(completion));
        if (!rl[j].contains(completion) || !nl[j].contains(completion)) continue;
        const json& rc = rl[j][completion];
        const json& nc = nl[j][completion];
        const std::string c = tag + completion + " ";
        r.close(c + "resolved", rc["resolved"], nc["resolved"], kCountShare * n, 0);
        r.exact(c + "status", rc["status"], nc["status"]);
        r.close(c + "rms_v_error", rc["rms_v_error"], nc["rms_v_error"], kVAbsTol, kVRelTol);
        r.close(c + "max_v_error", rc["max_v_error"], nc["max_v_error"], kVAbsTol, kVRelTol);
      }
    }
  }
  EXPECT_TRUE(r.report().empty())
      << kName << " moved away from " << reference_path() << ":\n"
      << r.report()
      << "If the change is intended, regenerate with scripts/regenerate_references.sh and "
         "commit the new references.";
}

}  // namespace
}  // namespace dwplan
