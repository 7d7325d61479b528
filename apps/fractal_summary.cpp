// `dwplan fractal`, the outputs: DIR/values.csv, DIR/summary.json (written last by the summary
// stage; its presence marks a finished run) and the console report. Declared in fractal_run.hpp.
#include <algorithm>
#include <cstdint>
#include <iomanip>
#include <iostream>
#include <sstream>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "dwplan/error.hpp"
#include "fractal_run.hpp"

namespace dwplan::cli::fractal {

namespace {

// The certificate of a value function and its value at the start state.
nlohmann::json certificate_json(const FractalRun& run, const BellmanCertificate& c,
                                const Eigen::VectorXd& v) {
  return {
      {"max_abs_residual", c.max_abs},          {"rms_residual", c.rms},
      {"worst_state", c.worst_state},           {"log_lambda", c.c},
      {"v_range", v.maxCoeff() - v.minCoeff()}, {"v_at_start", v[run.start_state] - v.minCoeff()}};
}

nlohmann::json tree_json(const FractalRun& run) {
  nlohmann::json dims = nlohmann::json::array();
  for (int j = 0; j <= tree_levels(run); ++j) dims.push_back(tree_dim(run, j));
  nlohmann::json out = {
      {"basis", to_string(run.basis)},
      {"levels", tree_levels(run)},
      {"dims", dims},
      {"loaded_from",
       run.tree_files.load.empty() ? nlohmann::json(nullptr) : nlohmann::json(run.tree_files.load)},
      {"room_level", run.room_level},
      {"group_level", run.group_level},
      {"localization", run.localization}};
  if (run.basis == TreeBasis::orthonormal) {
    const TreeSummary& ts = run.tree.summary();
    out.update({{"engine", ts.engine},
                {"precision", ts.precision},
                {"stop_reason", ts.stop_reason},
                {"max_precision_error", ts.max_precision_error},
                {"max_orthonormality_error", ts.max_orthonormality_error},
                {"total_nnz", ts.total_nnz},
                {"seconds", ts.seconds}});
  } else {
    const LocalizedTreeSummary& ts = run.localized->summary();
    std::int64_t nnz = 0;
    for (const LocalizedLevelSummary& l : ts.levels) nnz += l.nnz_scaling;
    out.update({{"precision", ts.precision},
                {"stop_reason", ts.stop_reason},
                {"max_span_precision", ts.max_span_precision},
                {"max_gram_condition", ts.max_gram_condition},
                {"total_scaling_nnz", nnz},
                {"seconds", ts.seconds}});
  }
  return out;
}

// The Galerkin plan on the localized tree: summary.json's "global_plan" and "levels". v is defined
// up to a constant, so the v errors remove the best one (value_errors) and are given as a share
// of the reference's range max v − min v as well.
std::pair<nlohmann::json, nlohmann::json> galerkin_json(const FractalRun& run) {
  const PlanResult& p = run.plan;
  const GalerkinReport& g = run.galerkin;
  const double range = run.v.maxCoeff() - run.v.minCoeff();
  const std::vector<int> route = run.world().rooms_on_the_way();
  std::vector<char> on_route(static_cast<std::size_t>(run.v.size()), 0);
  for (Eigen::Index n = 0; n < run.v.size(); ++n)
    on_route[static_cast<std::size_t>(n)] =
        std::find(route.begin(), route.end(), run.world().room[n]) != route.end() ? 1 : 0;
  const ValueErrors all = value_errors(run.v, run.global_v);
  const ValueErrors way = value_errors(run.v, run.global_v, on_route);
  const auto share = [&](double e) { return range > 0 ? e / range : 0.0; };
  std::int64_t floored_for_controller = 0;
  controller_desirability(run.global_v, &floored_for_controller);
  nlohmann::json global_plan = {
      {"planner", "galerkin (planning/galerkin_planner.hpp)"},
      {"level", p.level},
      {"level_rule", g.level_rule},
      {"bases", tree_dim(run, p.level)},
      {"coarsest", p.coarsest},
      {"balanced", g.options.balanced},
      {"status", to_string(p.status)},
      {"message", p.message},
      {"lambda", p.lambda},
      {"lambda_reference", run.lambda},
      {"lambda_relative_error", eigenvalue_relative_error(run.lambda, p.lambda)},
      {"rms_v_error", all.rms},
      {"max_v_error", all.max},
      {"rms_v_error_share_of_range", share(all.rms)},
      {"route_rooms", route},
      {"route_states", way.states},
      {"route_rms_v_error", way.rms},
      {"route_max_v_error", way.max},
      {"route_rms_v_error_share_of_range", share(way.rms)},
      {"v_range_reference", range},
      {"v_hat_range", run.global_v.maxCoeff() - run.global_v.minCoeff()},
      {"nonpositive", p.nonpositive},
      {"floored", p.floored},
      {"completed", p.completed},
      {"nonpositive_policy", to_string(g.options.nonpositive_policy)},
      {"controller_floored", floored_for_controller},
      {"operators_build_seconds", g.build_seconds},
      {"plan_seconds", g.plan_seconds},
      {"times",
       {{"form_seconds", g.times.form_seconds},
        {"recursion_seconds", g.times.recursion_seconds},
        {"solve_seconds", g.times.solve_seconds},
        {"unpack_seconds", g.times.unpack_seconds},
        {"completion_seconds", g.times.completion_seconds},
        {"goal_eigenvalue_seconds", g.times.goal_eigenvalue_seconds},
        {"goal_eigenvalue_states", g.times.goal_eigenvalue_states},
        {"region_rows", g.times.region_rows}}},
      {"lambda_source", g.options.goal_eigenvalue && g.times.goal_eigenvalue_states > 0
                            ? "goal_eigenvalue (planning/goal_eigenvalue.hpp)"
                            : "pencil"},
      {"local",
       "the balanced Bellman region on v_hat (local_planning, "
       "local/bellman_region_refiner.hpp); Algorithm 3 takes the orthonormal tree"}};
  nlohmann::json levels = nlohmann::json::array();
  for (const PlannerLevel& lv : p.levels)
    levels.push_back({{"level", lv.level},
                      {"dim", lv.dim},
                      {"nnz", lv.nnz},
                      {"method", lv.method},
                      {"status", to_string(lv.status)},
                      {"lambda", lv.lambda},
                      {"residual", lv.residual},
                      {"iterations", lv.iterations},
                      {"matvecs", lv.matvecs},
                      {"seconds", lv.seconds}});
  return {global_plan, levels};
}

}  // namespace

void write_values_csv(const FractalRun& run) {
  const std::vector<int> levels = value_levels(run);
  std::vector<Eigen::VectorXd> columns;
  for (int j : levels) columns.push_back(v_hat_at(run, j));
  // v is the certified value; log z = −(v − min v) (z with max 1) is written as a logarithm so
  // that no entry underflows to 0 (z itself reaches e^{−95} at depth 4).
  const double v_min = run.v.minCoeff();
  run.out->write("values.csv", [&](std::ostream& s) {
    s << "x,y,room,group,q,v,log_z";
    for (int j : levels) s << ",v_hat_" << j;
    s << '\n' << std::setprecision(17);
    for (Eigen::Index n = 0; n < run.chain.states.rows(); ++n) {
      s << run.chain.states(n, 0) << ',' << run.chain.states(n, 1) << ',' << run.world().room[n]
        << ',' << run.world().group[n] << ',' << run.task.q[n] << ',' << run.v[n] << ','
        << -(run.v[n] - v_min);
      for (const Eigen::VectorXd& c : columns) s << ',' << c[n];
      s << '\n';
    }
  });
}

nlohmann::json summary_json(const FractalRun& run) {
  nlohmann::json exact = {
      {"solver", to_string(run.exact_solver)},
      {"status", to_string(run.exact.status)},
      {"lambda", run.lambda},
      {"average_cost", average_cost(run.lambda, run.task.h)},
      {"residual", run.exact.residual},
      {"seconds", run.exact.seconds},
      {"v_range", run.v.maxCoeff() - run.v.minCoeff()},
      {"start_state", run.start_state},
      {"certified", run.balanced_used ? "balanced" : "plain"},
      {"balanced_decision", run.balanced_reason},
      {"plain",
       {{"lambda", run.exact.lambda},
        {"residual", run.exact.residual},
        {"seconds", run.exact.seconds},
        {"certificate", certificate_json(run, run.plain_certificate, run.v_plain)}}}};
  if (run.balanced_used) {
    const BalancedResult& b = run.balanced;
    nlohmann::json rounds = nlohmann::json::array();
    for (const BalancedRound& r : b.rounds)
      rounds.push_back({{"status", to_string(r.status)},
                        {"lambda", r.lambda},
                        {"residual", r.residual},
                        {"log_s_range", r.log_s_range},
                        {"unresolved", r.unresolved},
                        {"certificate_max", r.certificate_max},
                        {"seconds", r.seconds}});
    exact["balanced"] = {
        {"converged", b.converged}, {"message", b.message},
        {"lambda", b.lambda},       {"seconds", b.seconds},
        {"rounds", rounds},         {"certificate", certificate_json(run, b.certificate, b.v)}};
  }
  nlohmann::json global_plan, levels = nlohmann::json::array();
  const int l = run.config.level;
  if (run.planned() && run.basis == TreeBasis::orthonormal) {
    levels = to_json(run.table);
    const auto at_it = std::find_if(run.table.begin(), run.table.end(),
                                    [&](const LevelAccuracy& a) { return a.level == l; });
    DWPLAN_DEMAND(at_it != run.table.end(), "level " << l << " missing from the accuracy table");
    const LevelAccuracy& at_l = *at_it;
    global_plan = {{"level", l},
                   {"bases", tree_dim(run, l)},
                   {"status", to_string(run.plan.status)},
                   {"message", run.plan.message},
                   {"lambda", run.plan.at(l).lambda},
                   {"rms_v_error", at_l.rms_v},
                   {"max_v_error", at_l.max_v},
                   {"mean_kl", at_l.mean_kl},
                   {"nonpositive", run.global.nonpositive},
                   {"floored", run.global.floored},
                   {"completed", run.global.completed},
                   {"nonpositive_policy", to_string(run.planner.nonpositive_policy)},
                   {"sweep_seconds", run.plan.seconds},
                   {"total_matvecs", run.plan.total_matvecs},
                   {"total_cold_matvecs", run.plan.total_cold_matvecs}};
  } else if (run.planned()) {
    std::tie(global_plan, levels) = galerkin_json(run);
  } else {
    global_plan = {{"skipped", run.global_skipped}};
  }
  return {
      {"command", "fractal"},
      {"parameters", run.config.to_json()},
      {"threads", run.common.threads},
      {"world",
       {{"depth", run.config.depth},
        {"rooms", run.world().room_count()},
        {"states", run.world().states.rows()},
        {"start_room", run.world().start_room},
        {"goal_room", run.world().goal_room},
        {"start", {run.world().start.x(), run.world().start.y()}},
        {"goal", {run.world().goal_center.x(), run.world().goal_center.y()}}}},
      {"chain", to_json(run.chain.summary)},
      {"tree", tree_json(run)},
      {"exact", exact},
      {"global_plan", global_plan},
      {"levels", levels},
      {"local_planning", run.local_report},
      {"closed_loop", closed_loop_json(run)},
      {"figures", run.figures},
      {"seconds", run.timings},
      {"wall_seconds", elapsed_seconds()},
  };
}

void print_report(const FractalRun& run) {
  const int l = run.config.level;
  std::cout << std::setprecision(4);
  std::cout << "fractal: depth " << run.config.depth << ", " << run.world().room_count()
            << " rooms, " << run.world().states.rows() << " states, P nnz " << run.chain.summary.nnz
            << "\n";
  std::cout << "  tree (" << to_string(run.basis) << "): " << tree_levels(run)
            << " levels, room level " << run.room_level << ", group level " << run.group_level
            << " (" << run.timings["tree"].get<double>() << " s)\n";
  std::cout << "  exact: lambda " << std::setprecision(10) << run.lambda << " ("
            << to_string(run.exact_solver) << (run.balanced_used ? ", balanced" : "")
            << ", residual " << std::setprecision(3) << run.exact.residual << "), v range "
            << run.v.maxCoeff() - run.v.minCoeff() << ", v at the start "
            << run.v[run.start_state] - run.v.minCoeff() << "\n";
  const auto print_certificate = [&](const char* what, const BellmanCertificate& c,
                                     const Eigen::VectorXd& v) {
    std::cout << "  " << what << ": Bellman certificate max |r| " << c.max_abs << ", RMS " << c.rms
              << ", v at the start " << v[run.start_state] - v.minCoeff() << "\n";
  };
  print_certificate("plain solve", run.plain_certificate, run.v_plain);
  if (run.balanced_used)
    print_certificate("balanced solve", run.balanced.certificate, run.balanced.v);
  if (!run.planned())
    std::cout << "  global and local planning skipped: " << run.global_skipped << "\n";
  if (run.planned() && run.basis != TreeBasis::orthonormal) {
    const GalerkinReport& g = run.galerkin;
    std::cout << std::setprecision(4) << "  global plan (Galerkin, level " << run.plan.level << ", "
              << tree_dim(run, run.plan.level) << " bases"
              << (g.options.balanced ? ", balanced" : "") << "): lambda rel. error "
              << eigenvalue_relative_error(run.lambda, run.plan.lambda) << ", RMS v error "
              << value_errors(run.v, run.global_v).rms << "; operators " << g.build_seconds
              << " s, plan " << g.plan_seconds << " s\n";
  }
  if (!run.table.empty())
    std::cout << " level    dim   rms v err  nonpos  method  warm it  cold it\n";
  for (const LevelAccuracy& a : run.table) {
    std::cout << std::setw(6) << a.level << std::setw(7) << a.dim << std::setw(12) << a.rms_v
              << std::setw(8) << a.nonpositive << std::setw(8) << a.method << std::setw(9)
              << a.iterations << std::setw(9) << a.cold_iterations
              << (a.level == l ? "   <- global plan level l" : "") << "\n";
  }
  for (const char* method : {"augmented_wavelets", "bellman_region", "stationary_refined_region"}) {
    if (!run.local_report.contains(method)) continue;
    const nlohmann::json& lp = run.local_report[method];
    std::cout << std::setprecision(3) << "  local planning (" << method << "): +"
              << lp["wavelets_added"].get<std::int64_t>() << " wavelets, "
              << lp["region_states"].get<std::int64_t>()
              << " region states; occupancy-weighted |v - v_hat| "
              << lp["occupancy_weighted_error"]["before"].get<double>() << " -> "
              << lp["occupancy_weighted_error"]["after"].get<double>() << ", rooms on the way "
              << lp["on_the_way_error"]["before"].get<double>() << " -> "
              << lp["on_the_way_error"]["after"].get<double>() << " (next rooms "
              << lp["next_on_the_way_error"]["before"].get<double>() << " -> "
              << lp["next_on_the_way_error"]["after"].get<double>() << ")\n";
  }
  if (run.local_report.value("method", std::string()) == "bellman_region_on_value") {
    const nlohmann::json& lp = run.local_report;
    std::cout << std::setprecision(3) << "  local planning (Bellman region on v_hat): "
              << lp["region_states"].get<std::int64_t>()
              << " region states; rooms on the way |v - v_hat| "
              << lp["on_the_way_error"]["before"].get<double>() << " -> "
              << lp["on_the_way_error"]["after"].get<double>() << "\n";
  }
  const auto print_runs = [](const std::vector<FractalRun::PolicyRuns>& runs,
                             const std::string& rule) {
    for (const FractalRun::PolicyRuns& p : runs) {
      const ClosedLoopStats& st = p.result.stats;
      std::cout << "  closed loop (" << rule << "), " << std::setw(16) << std::left << p.name
                << std::right << ": success " << st.successes << "/" << st.runs << ", collisions "
                << st.collisions << ", mean time " << st.mean_time << " s, mean cost "
                << st.mean_cost << "\n";
    }
  };
  std::ostringstream rule, strict_rule;
  rule << run.config.collision << ", noise x" << run.config.noise_scale;
  strict_rule << "fail, noise x" << run.config.strict_noise_scale;
  print_runs(run.closed_loop, rule.str());
  print_runs(run.strict_closed_loop, strict_rule.str());
  std::cout << "  wrote " << run.common.out << "/{";
  for (const std::string& f : run.figures) std::cout << f << ", ";
  std::cout << "values.csv, summary.json} in " << std::setprecision(4) << elapsed_seconds()
            << " s\n";
}

}  // namespace dwplan::cli::fractal
