// `dwplan fractal`, the figures stage: the run's results turned into the figures of
// fractal_figures.hpp (world, cost, values, scaling functions, levels, local planning,
// trajectories), written in the configured format. Declared in fractal_run.hpp.
#include <algorithm>
#include <iomanip>
#include <sstream>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "fractal_figures.hpp"
#include "fractal_run.hpp"
#include "plot/plot.hpp"

namespace dwplan::cli::fractal {
namespace {

// The column of Φ_j most concentrated on label `target` (Σ_{label n = target} φ(n)² / ‖φ‖²),
// skipping `exclude`; sign fixed so that the largest-magnitude entry is positive.
std::pair<int, double> most_concentrated(const SparseMatrixD& phi, const std::vector<int>& labels,
                                         int target, int exclude) {
  int best = -1;
  double best_share = -1;
  for (Eigen::Index k = 0; k < phi.cols(); ++k) {
    if (k == exclude) continue;
    double inside = 0, total = 0;
    for (SparseMatrixD::InnerIterator it(phi, k); it; ++it) {
      total += it.value() * it.value();
      if (labels[it.row()] == target) inside += it.value() * it.value();
    }
    const double share = total > 0 ? inside / total : 0;
    if (share > best_share) {
      best_share = share;
      best = static_cast<int>(k);
    }
  }
  return {best, best_share};
}

Eigen::VectorXd column(const SparseMatrixD& phi, int k) {
  Eigen::VectorXd c = Eigen::VectorXd(phi.col(k));
  Eigen::Index at = 0;
  c.cwiseAbs().maxCoeff(&at);
  if (c[at] < 0) c = -c;
  return c;
}

std::vector<StateFunction> scaling_function_panels(const FractalRun& run) {
  std::vector<StateFunction> panels;
  const auto add_level = [&](int j, const std::vector<int>& labels, int start_label, int goal_label,
                             const char* what) {
    if (j < 0) return;
    const SparseMatrixD& phi = scaling_functions(run, j);
    const auto a = most_concentrated(phi, labels, start_label, -1);
    const auto b = most_concentrated(phi, labels, goal_label, a.first);
    for (const auto& [k, share, where] :
         {std::tuple{a.first, a.second, "start"}, std::tuple{b.first, b.second, "goal"}}) {
      if (k < 0) continue;
      std::ostringstream title;
      title << "level " << j << " (" << what << " level), phi_" << k << ": " << where << " " << what
            << " (" << std::fixed << std::setprecision(0) << 100 * share << "% of mass)";
      panels.push_back({title.str(), column(phi, k)});
    }
  };
  const int start_room = run.world().start_room, goal_room = run.world().goal_room;
  add_level(run.room_level, run.world().room, start_room, goal_room, "room");
  add_level(run.group_level, run.world().group, start_room / 5, goal_room / 5, "group");
  return panels;
}

}  // namespace

void write_figures(FractalRun& run) {
  const plot::ImageFormat format = plot::parse_image_format(run.config.format);
  const auto save = [&](const plot::Figure& f, const std::string& stem) {
    const std::string name = stem + "." + plot::extension(format);
    plot::save_figure(f, *run.out, name);
    run.figures.push_back(name);
  };
  const WorldView view = make_world_view(run.world());
  save(plot_world(view), "world");
  save(plot_state_map(view, run.task.q, "cost q(x)", "q"), "cost");

  std::vector<StateFunction> v_hat;
  // The plain solve beside the certified v when it needed balancing: its v flattens where z
  // reaches the eigensolver's noise floor (issue 14).
  if (run.balanced_used)
    v_hat.push_back({"value v, plain solve (not certified, max |r| " +
                         [&] {
                           std::ostringstream r;
                           r << std::setprecision(2) << run.plain_certificate.max_abs;
                           return r.str();
                         }() +
                         ")",
                     run.v_plain});
  if (run.planned())
    for (int j : run.basis == TreeBasis::orthonormal ? run.config.figure_levels : value_levels(run))
      v_hat.push_back({"v_hat_" + std::to_string(j) + " = -log(Phi_" + std::to_string(j) + " w_" +
                           std::to_string(j) + "), " + std::to_string(tree_dim(run, j)) + " bases",
                       v_hat_at(run, j)});
  save(plot_cost_and_values(view, run.task.q, run.v, v_hat), "values");

  const std::vector<StateFunction> phi = scaling_function_panels(run);
  if (!phi.empty()) save(plot_scaling_functions(view, phi, 2), "scaling_functions");

  // Fig. 4 needs the orthonormal sweep's per-level accuracy table and Fig. 5 the local plan (on
  // the localized tree both are skipped, which summary.json says).
  if (!run.table.empty()) {  // the orthonormal sweep's per-level accuracy
    std::vector<LevelPoint> points;
    for (const LevelAccuracy& a : run.table)
      points.push_back(
          {a.level, a.dim, a.rms_v, a.method == "dense" ? -1 : a.iterations, a.cold_iterations});
    save(plot_level_accuracy(points), "levels");
  }
  if (run.has_local()) {
    // Fig. 5: |v − v̂_l| before and after local planning, the rooms on the way highlighted.
    std::vector<plot::Rect> highlight;
    for (int r : run.path_rooms) {
      const Box& b = run.world().rooms[r];
      highlight.push_back({b.lo[0], b.lo[1], b.hi[0], b.hi[1]});
    }
    save(plot_error_before_after(view, run.error_before, run.error_after, highlight),
         "local_planning");
  }

  // Closed-loop trajectories: the first three runs of each policy.
  std::vector<TrajectoryPath> paths;
  for (const FractalRun::PolicyRuns& p : run.closed_loop) {
    const int shown = std::min<int>(3, static_cast<int>(p.result.runs.size()));
    for (int i = 0; i < shown; ++i) {
      const ClosedLoopRun& r = p.result.runs[i];
      TrajectoryPath path;
      path.policy = p.name;
      path.reached_goal = r.outcome == ClosedLoopOutcome::goal;
      path.collided = r.outcome == ClosedLoopOutcome::collision;
      for (Eigen::Index k = 0; k < r.trajectory.rows(); ++k)
        path.points.emplace_back(r.trajectory(k, 0), r.trajectory(k, 1));
      if (path.points.empty()) path.points.emplace_back(run.world().start);
      paths.push_back(std::move(path));
    }
  }
  save(plot_trajectories(view, paths, run.world().start, run.world().goal_center,
                         run.world().options.goal_radius),
       "trajectories");
}

}  // namespace dwplan::cli::fractal
