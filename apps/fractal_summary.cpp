// `dwplan fractal`, the outputs: DIR/values.csv, DIR/summary.json (written last by the summary
// stage; its presence marks a finished run) and the console report. Declared in fractal_run.hpp.
#include <algorithm>
#include <cstdint>
#include <iomanip>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "dwplan/error.hpp"
#include "fractal_run.hpp"

namespace dwplan::cli::fractal {

void write_values_csv(const FractalRun& run) {
  std::vector<int> levels = {run.config.level};
  for (int j : run.config.figure_levels)
    if (std::find(levels.begin(), levels.end(), j) == levels.end()) levels.push_back(j);
  std::vector<Eigen::VectorXd> columns;
  for (int j : levels) columns.push_back(v_hat_at(run, j));
  run.out->write("values.csv", [&](std::ostream& s) {
    s << "x,y,room,group,q,v";
    for (int j : levels) s << ",v_hat_" << j;
    s << '\n' << std::setprecision(17);
    for (Eigen::Index n = 0; n < run.chain.states.rows(); ++n) {
      s << run.chain.states(n, 0) << ',' << run.chain.states(n, 1) << ',' << run.world().room[n]
        << ',' << run.world().group[n] << ',' << run.task.q[n] << ',' << run.v[n];
      for (const Eigen::VectorXd& c : columns) s << ',' << c[n];
      s << '\n';
    }
  });
}

nlohmann::json summary_json(const FractalRun& run) {
  const nlohmann::json rows = to_json(run.table);
  nlohmann::json dims = nlohmann::json::array();
  for (int j = 0; j <= run.tree.levels(); ++j) dims.push_back(run.tree.dim(j));
  const TreeSummary& ts = run.tree.summary();
  const int l = run.config.level;
  const auto at_it = std::find_if(run.table.begin(), run.table.end(),
                                  [&](const LevelAccuracy& a) { return a.level == l; });
  DWPLAN_DEMAND(at_it != run.table.end(), "level " << l << " missing from the accuracy table");
  const LevelAccuracy& at_l = *at_it;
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
      {"tree",
       {{"levels", run.tree.levels()},
        {"dims", dims},
        {"engine", ts.engine},
        {"precision", ts.precision},
        {"stop_reason", ts.stop_reason},
        {"max_precision_error", ts.max_precision_error},
        {"max_orthonormality_error", ts.max_orthonormality_error},
        {"total_nnz", ts.total_nnz},
        {"seconds", ts.seconds},
        {"loaded_from", run.tree_files.load.empty() ? nlohmann::json(nullptr)
                                                    : nlohmann::json(run.tree_files.load)},
        {"room_level", run.room_level},
        {"group_level", run.group_level},
        {"localization", run.localization}}},
      {"exact",
       {{"solver", to_string(run.exact_solver)},
        {"status", to_string(run.exact.status)},
        {"lambda", run.exact.lambda},
        {"average_cost", average_cost(run.exact.lambda, run.task.h)},
        {"residual", run.exact.residual},
        {"seconds", run.exact.seconds},
        {"v_range", run.v.maxCoeff() - run.v.minCoeff()}}},
      {"global_plan",
       {{"level", l},
        {"bases", run.tree.dim(l)},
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
        {"total_cold_matvecs", run.plan.total_cold_matvecs}}},
      {"levels", rows},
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
  std::cout << "  tree: " << run.tree.levels() << " levels, room level " << run.room_level
            << ", group level " << run.group_level << " (" << run.timings["tree"].get<double>()
            << " s)\n";
  std::cout << "  exact: lambda " << std::setprecision(10) << run.exact.lambda << " ("
            << to_string(run.exact_solver) << ", residual " << std::setprecision(3)
            << run.exact.residual << "), v range " << run.v.maxCoeff() - run.v.minCoeff() << "\n";
  std::cout << " level    dim   rms v err  nonpos  method  warm it  cold it\n";
  for (const LevelAccuracy& a : run.table) {
    std::cout << std::setw(6) << a.level << std::setw(7) << a.dim << std::setw(12) << a.rms_v
              << std::setw(8) << a.nonpositive << std::setw(8) << a.method << std::setw(9)
              << a.iterations << std::setw(9) << a.cold_iterations
              << (a.level == l ? "   <- global plan level l" : "") << "\n";
  }
  for (const char* method : {"augmented_wavelets", "bellman_region", "stationary_refined_region"}) {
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
