// Accuracy regression checks (issue 4): a fresh run of world → chain → tree → exact solve →
// multiscale plan against the reference values kept in datasets/regression/*.json.
//
// The references are produced by this same code with DWPLAN_REGENERATE_REFERENCES=1 (see
// scripts/regenerate_references.sh); a normal run compares and fails with a message that shows,
// for every figure that moved, the reference value, the new one and the tolerance. The
// tolerances are documented in datasets/regression/README.md.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "dwplan/chain/dynamics.hpp"
#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/io/atomic_output.hpp"
#include "dwplan/planning/desirability_policy.hpp"
#include "dwplan/planning/galerkin_planner.hpp"
#include "dwplan/planning/goal_ball_solve.hpp"
#include "dwplan/planning/linear_operator.hpp"
#include "dwplan/planning/multiscale_planner.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "dwplan/planning/planning_metrics.hpp"
#include "dwplan/planning/task.hpp"
#include "dwplan/tree/diffusion_wavelet_tree.hpp"
#include "dwplan/tree/localized_tree.hpp"
#include "dwplan/world/fractal_world.hpp"
#include "dwplan/world/world.hpp"
#include "regression_reference.hpp"

namespace dwplan {
namespace {

using nlohmann::json;

// Tolerances (datasets/regression/README.md explains each choice).
constexpr double kLambdaRelTol = 1e-10;  // shift-invert at residual ≤ 1e-12
constexpr double kZTol = 1e-7;           // z normalized to max z = 1
constexpr double kRmsAbsTol = 1e-6;      // per-level RMS / max v error: abs + rel
constexpr double kRmsRelTol = 1e-3;
constexpr int kFingerprintSamples = 16;

using regression::Comparison;
using regression::reference_dir;
using regression::reference_path;
using regression::regenerating;

// One regression case: the chain's states, world and task, and the tree it plans on.
struct Case {
  std::string name, description;
  /// false: the orthonormal diffusion wavelet tree and plan_multiscale (issue 4's references);
  /// true: the localized tree (LocalizedTreeOptions defaults) and plan_galerkin (issue 15).
  bool localized = false;
  StateSet states;
  std::unique_ptr<World> world;
  Eigen::VectorXd q;
};

Case fractal_case(int depth) {
  FractalOptions fo;
  fo.depth = depth;
  FractalWorld fw = make_fractal_world(fo);
  Case c;
  c.name = "fractal_depth" + std::to_string(depth);
  c.description = "fractal rooms world, depth " + std::to_string(depth) +
                  ", 100 stratified samples per room, seed 1; goal disk cost 0, else 1";
  c.q = fw.cost(fw.states);
  c.states = std::move(fw.states);
  c.world = std::make_unique<World>(std::move(fw.world));
  return c;
}

Case two_rooms_case() {
  Case c;
  c.name = "two_rooms";
  c.description =
      "datasets/worlds/two_rooms.json, 800 uniform samples (seed 7); goal disk (3.6, 1.6) "
      "r = 0.3 cost 0, else 1";
  c.world = std::make_unique<World>(
      load_world(std::string(DWPLAN_SOURCE_DIR) + "/datasets/worlds/two_rooms.json"));
  c.states = sample_free_states(*c.world, 800, 7);
  c.q = Eigen::VectorXd::Ones(c.states.rows());
  for (Eigen::Index n = 0; n < c.states.rows(); ++n)
    if (std::hypot(c.states(n, 0) - 3.6, c.states(n, 1) - 1.6) <= 0.3) c.q[n] = 0;
  return c;
}

// The localized tree's per-level figures: one Galerkin sweep from the coarsest level to level 0
// (GalerkinPlannerOptions defaults), then at every level j ẑ_j = Φ_j w_j with the Bellman
// completion and its errors against the exact solution, as plan_accuracy does for the
// orthonormal tree.
std::vector<LevelAccuracy> localized_table(const TransitionMatrix& P, const Eigen::MatrixXd& X,
                                           const Task& task, const EigenResult& exact,
                                           int* tree_levels) {
  const LocalizedTree tree = LocalizedTree::build(P, LocalizedTreeOptions{}, &X);
  *tree_levels = tree.levels();
  const GalerkinOperators ops = GalerkinOperators::build(tree, P, 0);
  const GalerkinPlannerOptions options;
  const PlanResult plan = plan_galerkin(tree, ops, P, task, options);
  if (plan.status != EigenStatus::converged)
    throw std::runtime_error("localized plan: " + plan.message);
  const Eigen::VectorXd weights = task.weights();
  const Eigen::VectorXd v = -exact.z.array().log();
  std::vector<LevelAccuracy> table;
  for (const PlannerLevel& lv : plan.levels) {
    const Eigen::VectorXd z_raw = tree.scaling_functions(lv.level) * lv.w;
    const FlooredDesirability d = apply_nonpositive_policy(options.nonpositive_policy, P, weights,
                                                           lv.lambda, z_raw, options.z_floor);
    const ValueErrors e = value_errors(v, d.v);
    LevelAccuracy a;
    a.level = lv.level;
    a.dim = lv.dim;
    a.rms_v = e.rms;
    a.max_v = e.max;
    a.lambda_error = eigenvalue_relative_error(exact.lambda, lv.lambda);
    a.nonpositive = d.nonpositive;
    a.completed = d.completed;
    table.push_back(a);
  }
  return table;
}

// The figures a case is judged by.
json compute(const Case& c) {
  const SingleIntegrator dynamics(2, 1.0);
  const ChainOptions chain_options;  // h = 0.01, r = 3, importance weights
  const MarkovChain chain = build_markov_chain(c.states, dynamics, c.world.get(), chain_options);
  const Eigen::MatrixXd X = c.states;
  TreeOptions tree_options;  // the defaults (ε = 1e-6); without wavelets, which the global
  tree_options.compute_wavelets = false;  // planner never reads (they do not change Φ_j)

  Task task;
  task.q = c.q;
  task.h = chain_options.h;
  const Eigen::VectorXd weights = task.weights();  // QPOperator keeps a reference
  const QPOperator qp(chain.P, weights);
  EigenOptions eo;
  eo.tolerance = 1e-12;
  const EigenResult exact = shift_invert(qp, eo);
  if (!exact.ok()) throw std::runtime_error("shift-invert reference: " + exact.message);

  std::vector<LevelAccuracy> table;
  int tree_levels = 0;
  if (c.localized) {
    table = localized_table(chain.P, X, task, exact, &tree_levels);
  } else {
    const DiffusionWaveletTree tree = DiffusionWaveletTree::build(chain.P, tree_options, &X);
    tree_levels = tree.levels();
    const PlannerOptions planner;  // defaults, incl. the Bellman completion of nonpositive ẑ
    const PlanResult plan = plan_multiscale(tree, chain.P, task, planner);
    table = plan_accuracy(tree, chain.P, task, plan, exact.lambda, exact.z, planner);
  }

  json out;
  out["case"] = c.name;
  out["description"] = c.description;
  out["states"] = chain.P.rows();
  out["nnz"] = chain.P.nonZeros();
  out["tree_levels"] = tree_levels;
  out["exact"] = {
      {"solver", "shift_invert"}, {"lambda", exact.lambda}, {"residual", exact.residual}};
  // Fingerprint of z (max z = 1): sum, 2-norm, min and its index, and evenly spaced samples.
  const Eigen::VectorXd& z = exact.z;
  Eigen::Index argmin = 0;
  const double zmin = z.minCoeff(&argmin);
  json samples = json::array();
  for (int k = 0; k < kFingerprintSamples; ++k) {
    const Eigen::Index i = (z.size() - 1) * k / (kFingerprintSamples - 1);
    samples.push_back({{"index", i}, {"z", z[i]}});
  }
  out["z_fingerprint"] = {{"sum", z.sum()},
                          {"norm2", z.norm()},
                          {"min", zmin},
                          {"argmin", argmin},
                          {"samples", samples}};
  json levels = json::array();
  for (const LevelAccuracy& a : table)
    levels.push_back({{"level", a.level},
                      {"dim", a.dim},
                      {"rms_v_error", a.rms_v},
                      {"max_v_error", a.max_v},
                      {"lambda_error", a.lambda_error},
                      {"nonpositive", a.nonpositive},
                      {"completed", a.completed}});
  out["levels"] = levels;
  return out;
}

void check_against_reference(const Case& c) {
  const json now = compute(c);
  const std::string path = reference_path(c.name);
  if (regenerating()) {
    OutputDirectory(reference_dir()).write_text(c.name + ".json", now.dump(2) + "\n");
    std::cout << "regenerated " << path << "\n";
    return;
  }
  std::ifstream in(path);
  ASSERT_TRUE(in) << "missing reference " << path
                  << " (create it with scripts/regenerate_references.sh)";
  const json ref = json::parse(in);

  Comparison cmp;
  cmp.exact("states", ref.at("states"), now.at("states"));
  cmp.exact("nnz of P", ref.at("nnz"), now.at("nnz"));
  cmp.exact("tree levels", ref.at("tree_levels"), now.at("tree_levels"));
  cmp.close("exact lambda", ref["exact"]["lambda"], now["exact"]["lambda"], 0, kLambdaRelTol);
  const json& rf = ref["z_fingerprint"];
  const json& nf = now["z_fingerprint"];
  const double n = static_cast<double>(now.at("states").get<long long>());
  cmp.close("z sum", rf["sum"], nf["sum"], kZTol * n, 0);
  cmp.close("z norm2", rf["norm2"], nf["norm2"], kZTol * std::sqrt(n), 0);
  cmp.close("z min", rf["min"], nf["min"], kZTol, 0);
  for (std::size_t k = 0; k < rf["samples"].size() && k < nf["samples"].size(); ++k)
    cmp.close("z[" + std::to_string(rf["samples"][k]["index"].get<long long>()) + "]",
              rf["samples"][k]["z"], nf["samples"][k]["z"], kZTol, 0);
  const json& rl = ref["levels"];
  const json& nl = now["levels"];
  cmp.exact("planner levels", static_cast<long long>(rl.size()), static_cast<long long>(nl.size()));
  for (std::size_t j = 0; j < rl.size() && j < nl.size(); ++j) {
    const std::string tag = "level " + std::to_string(rl[j]["level"].get<int>()) + " ";
    cmp.exact(tag + "dim", rl[j]["dim"], nl[j]["dim"]);
    cmp.close(tag + "rms_v_error", rl[j]["rms_v_error"], nl[j]["rms_v_error"], kRmsAbsTol,
              kRmsRelTol);
    cmp.close(tag + "max_v_error", rl[j]["max_v_error"], nl[j]["max_v_error"], kRmsAbsTol,
              kRmsRelTol);
    cmp.close(tag + "nonpositive", rl[j]["nonpositive"], nl[j]["nonpositive"], 0.01 * n, 0);
  }
  EXPECT_TRUE(cmp.report().empty())
      << c.name << " moved away from " << path << ":\n"
      << cmp.report()
      << "If the change is intended, regenerate with scripts/regenerate_references.sh and "
         "commit the new references.";
}

TEST(AccuracyRegression, FractalDepth1) { check_against_reference(fractal_case(1)); }

TEST(AccuracyRegression, TwoRooms) { check_against_reference(two_rooms_case()); }

// The same cases on the localized tree and the Galerkin pencil planner (issue 15).
Case localized(Case c) {
  c.name += "_localized";
  c.description += "; localized tree (LocalizedTreeOptions defaults), Galerkin pencil planner";
  c.localized = true;
  return c;
}

TEST(AccuracyRegression, FractalDepth1Localized) {
  check_against_reference(localized(fractal_case(1)));
}

TEST(AccuracyRegression, TwoRoomsLocalized) {
  check_against_reference(localized(two_rooms_case()));
}

TEST(AccuracyRegression, FractalDepth2Localized) {
#ifdef DWPLAN_SANITIZED_BUILD
  GTEST_SKIP() << "the depth-2 case is checked in Release (its sanitized run takes minutes)";
#endif
  check_against_reference(localized(fractal_case(2)));
}

// The paper's 2,500-state task. Its tree takes about a minute in Release; under the sanitizers
// it would take far longer, so that build skips it (the Release run covers it).
TEST(AccuracyRegression, FractalDepth2) {
#ifdef DWPLAN_SANITIZED_BUILD
  GTEST_SKIP() << "the depth-2 tree is too slow under ASan/UBSan; checked in Release";
#endif
  check_against_reference(fractal_case(2));
}

// The goal-ball solve (no eigensolver over |X|, planning/goal_ball_solve.hpp) against the stored
// exact solutions of the same chains: λ and the z fingerprint within the references' tolerances.
void check_goal_ball_against_reference(const Case& c) {
  std::ifstream in(reference_path(c.name));
  ASSERT_TRUE(in) << "missing reference " << reference_path(c.name);
  const json ref = json::parse(in);
  const SingleIntegrator dynamics(2, 1.0);
  const ChainOptions chain_options;
  const MarkovChain chain = build_markov_chain(c.states, dynamics, c.world.get(), chain_options);
  Task task;
  task.q = c.q;
  task.h = chain_options.h;
  const GoalBallResult g = goal_ball_solve(chain.P, task);
  ASSERT_TRUE(g.converged) << c.name << ": " << g.message;
  Comparison cmp;
  cmp.close("goal-ball lambda", ref["exact"]["lambda"], g.lambda, 0, kLambdaRelTol);
  const Eigen::VectorXd z = (-(g.v.array() - g.v.minCoeff())).exp().matrix();  // max z = 1
  const json& rf = ref["z_fingerprint"];
  cmp.close("goal-ball z min", rf["min"], z.minCoeff(), kZTol, 0);
  for (const json& sample : rf["samples"])
    cmp.close("goal-ball z[" + std::to_string(sample["index"].get<Eigen::Index>()) + "]",
              sample["z"], z[sample["index"].get<Eigen::Index>()], kZTol, 0);
  EXPECT_TRUE(cmp.report().empty()) << c.name << ":\n" << cmp.report();
}

TEST(AccuracyRegression, GoalBallSolveMatchesTheStoredExactSolutions) {
  check_goal_ball_against_reference(fractal_case(1));
  check_goal_ball_against_reference(two_rooms_case());
  check_goal_ball_against_reference(fractal_case(2));
}

// The comparison itself: a perturbed figure must be reported with both numbers.
TEST(AccuracyRegression, ComparisonReportsOldAndNew) {
  Comparison cmp;
  cmp.close("level 8 rms_v_error", 0.404, 0.5, kRmsAbsTol, kRmsRelTol);
  cmp.exact("level 8 dim", 100, 101);
  cmp.close("unchanged", 1.0, 1.0 + 1e-9, kRmsAbsTol, kRmsRelTol);
  EXPECT_NE(cmp.report().find("level 8 rms_v_error: reference 0.404, now 0.5"), std::string::npos)
      << cmp.report();
  EXPECT_NE(cmp.report().find("level 8 dim: reference 100, now 101"), std::string::npos);
  EXPECT_EQ(cmp.report().find("unchanged"), std::string::npos);
}

}  // namespace
}  // namespace dwplan
