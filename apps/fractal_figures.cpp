#include "fractal_figures.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

#include "dwplan/error.hpp"

namespace dwplan::cli {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
const plot::Color kWall{0.20, 0.20, 0.23, 1};
const plot::Color kGoal{0.90, 0.10, 0.10, 1};
const plot::Color kStart{1.0, 1.0, 1.0, 1};

plot::Rect to_rect(const Box& b) { return {b.lo[0], b.lo[1], b.hi[0], b.hi[1]}; }

// A map figure's default size in device units, grown by the view's figure_scale.
int scaled(int px, const WorldView& view) {
  return static_cast<int>(std::lround(px * std::max(1.0, view.figure_scale)));
}

// Panel pixels per data unit of a map figure `width` px wide with `columns` panels, roughly
// (the axes, labels and colour bar take ≈ 100 px of each panel's width).
double pixels_per_unit(const WorldView& view, int width, int columns) {
  const double extent = std::max(view.hi.x() - view.lo.x(), view.hi.y() - view.lo.y());
  return std::max(1.0, static_cast<double>(width) / columns - 100) / extent;
}

std::vector<double> to_std(const Eigen::VectorXd& v) {
  return std::vector<double>(v.data(), v.data() + v.size());
}

void require_size(const WorldView& view, const Eigen::VectorXd& values, const std::string& what) {
  DWPLAN_REQUIRE(static_cast<std::size_t>(values.size()) == view.states(),
                 what << " has " << values.size() << " values for " << view.states() << " states");
}

plot::Panel& map_panel(plot::Figure& f, const WorldView& view, const std::string& title) {
  plot::Panel& p = f.add_panel();
  p.title = title;
  p.x_range = std::make_pair(view.lo.x(), view.hi.x());
  p.y_range = std::make_pair(view.lo.y(), view.hi.y());
  p.equal_aspect = true;
  p.x_label = "x";
  p.y_label = "y";
  p.legend_corner = plot::Corner::bottom_right;
  return p;
}

void add_walls(plot::Panel& p, const WorldView& view) {
  if (!view.walls.empty()) p.add_rectangles(view.walls, kWall);
  if (!view.polygons.empty()) p.add_polygons(view.polygons, kWall);
}

void add_circle(plot::Panel& p, const Eigen::Vector2d& c, double r, plot::Color color, double width,
                const std::string& label) {
  std::vector<double> x, y;
  for (int k = 0; k <= 64; ++k) {
    const double a = 2 * M_PI * k / 64;
    x.push_back(c.x() + r * std::cos(a));
    y.push_back(c.y() + r * std::sin(a));
  }
  p.add_polyline(std::move(x), std::move(y), color, width, label);
}

void add_start_goal(plot::Panel& p, const WorldView& view, bool labels) {
  if (view.goal_radius > 0)
    add_circle(p, view.goal, view.goal_radius, kGoal, 2.0, labels ? "goal" : "");
  if (view.has_start) {
    p.add_points({view.start.x()}, {view.start.y()}, {0, 0, 0, 1}, plot::Marker::disc, 10,
                 labels ? "start" : "");
    p.add_points({view.start.x()}, {view.start.y()}, kStart, plot::Marker::disc, 5);
  }
}

void add_values(plot::Panel& p, const WorldView& view, const Eigen::VectorXd& values) {
  p.add_scatter(view.x, view.y, to_std(values), plot::Marker::square, view.marker_size);
}

// The best constant shift of a onto b over finite entries: mean(b − a).
// A map of `values` on the colour scale [0, hi] that the figure's panels share (so that they
// compare by colour): walls, the `highlight`ed rooms (outlined, when given), start and goal.
void add_shared_scale_panel(plot::Figure& f, const WorldView& view, const std::string& title,
                            const Eigen::VectorXd& values, double hi, const std::string& label,
                            const std::vector<plot::Rect>& highlight = {}) {
  plot::Panel& p = map_panel(f, view, title);
  add_values(p, view, values);
  add_walls(p, view);
  if (!highlight.empty()) p.add_rectangle_outlines(highlight, kGoal, 2.5, "rooms on the way");
  add_start_goal(p, view, false);
  p.color_scale.automatic = false;
  p.color_scale.lo = 0;
  p.color_scale.hi = hi;
  p.color_scale.label = label;
}

double best_offset(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  double sum = 0;
  std::int64_t n = 0;
  for (Eigen::Index i = 0; i < a.size(); ++i)
    if (std::isfinite(a[i]) && std::isfinite(b[i])) {
      sum += b[i] - a[i];
      ++n;
    }
  return n > 0 ? sum / static_cast<double>(n) : 0.0;
}

double finite_max(const Eigen::VectorXd& v) {
  double m = -std::numeric_limits<double>::infinity();
  for (Eigen::Index i = 0; i < v.size(); ++i)
    if (std::isfinite(v[i])) m = std::max(m, v[i]);
  return m;
}

double finite_min(const Eigen::VectorXd& v) {
  double m = std::numeric_limits<double>::infinity();
  for (Eigen::Index i = 0; i < v.size(); ++i)
    if (std::isfinite(v[i])) m = std::min(m, v[i]);
  return m;
}

}  // namespace

WorldView make_world_view(const World& world, const StateSet& states, double marker_size) {
  DWPLAN_REQUIRE(world.dim() == 2, "figures need a 2-D world, got dimension " << world.dim());
  DWPLAN_REQUIRE(states.cols() == 2, "figures need 2-D states, got dimension " << states.cols());
  DWPLAN_REQUIRE(marker_size > 0 && std::isfinite(marker_size),
                 "marker size " << marker_size << " must be finite and > 0");
  WorldView v;
  v.lo = {world.bounds().lo[0], world.bounds().lo[1]};
  v.hi = {world.bounds().hi[0], world.bounds().hi[1]};
  for (const Box& b : world.box_obstacles()) v.walls.push_back(to_rect(b));
  for (const ConvexPolygon& poly : world.polygon_obstacles()) v.polygons.push_back(poly.vertices);
  v.x.resize(states.rows());
  v.y.resize(states.rows());
  for (Eigen::Index n = 0; n < states.rows(); ++n) {
    v.x[n] = states(n, 0);
    v.y[n] = states(n, 1);
  }
  v.marker_size = marker_size;
  return v;
}

WorldView make_world_view(const FractalWorld& world) {
  const FractalOptions& o = world.options;
  const double inner = o.cell_size - o.wall_thickness;
  WorldView v = make_world_view(world.world, world.states,
                                inner / std::sqrt(static_cast<double>(o.samples_per_room)));
  // ≥ 20 px per lattice cell in a ≈ 700 px map panel: 3^depth cells across.
  const double cells = (v.hi.x() - v.lo.x()) / o.cell_size;
  v.figure_scale = std::max(1.0, 20 * cells / 700);
  v.has_start = true;
  v.start = world.start;
  v.goal = world.goal_center;
  v.goal_radius = o.goal_radius;
  v.room = world.room;
  for (const Box& b : world.rooms) v.rooms.push_back(to_rect(b));
  return v;
}

plot::Figure plot_world(const WorldView& view) {
  plot::Figure f;
  f.title = "World: " + std::to_string(view.states()) + " sampled states, walls and goal";
  f.width = scaled(760, view);
  f.height = scaled(760, view);
  plot::Panel& p = map_panel(f, view, "");
  add_walls(p, view);
  // Sample discs scale with the sampling density (0.8 of the spacing), at most 3 px.
  const double disc =
      std::clamp(0.8 * view.marker_size * pixels_per_unit(view, f.width, 1), 0.5, 3.0);
  if (view.room.size() == view.states() && !view.room.empty()) {
    std::map<int, std::pair<std::vector<double>, std::vector<double>>> by_colour;
    for (std::size_t n = 0; n < view.states(); ++n) {
      auto& xy = by_colour[view.room[n] % 8];
      xy.first.push_back(view.x[n]);
      xy.second.push_back(view.y[n]);
    }
    for (auto& [c, xy] : by_colour)
      p.add_points(std::move(xy.first), std::move(xy.second), plot::palette(c), plot::Marker::disc,
                   disc);
  } else {
    p.add_points(view.x, view.y, plot::palette(0), plot::Marker::disc, disc, "samples");
  }
  add_start_goal(p, view, true);
  return f;
}

plot::Figure plot_state_map(const WorldView& view, const Eigen::VectorXd& values,
                            const std::string& title, const std::string& value_label) {
  require_size(view, values, title);
  plot::Figure f;
  f.width = scaled(800, view);
  f.height = scaled(700, view);
  plot::Panel& p = map_panel(f, view, title);
  add_values(p, view, values);
  add_walls(p, view);
  add_start_goal(p, view, true);
  p.color_scale.label = value_label;
  return f;
}

plot::Figure plot_cost_and_values(const WorldView& view, const Eigen::VectorXd& q,
                                  const Eigen::VectorXd& v,
                                  const std::vector<StateFunction>& v_hat) {
  require_size(view, q, "cost q");
  require_size(view, v, "value v");
  plot::Figure f;
  f.title = "Cost, value and its multiscale approximations (paper Fig. 3)";
  f.columns = 2;
  const int panels = 2 + static_cast<int>(v_hat.size());
  f.width = scaled(1200, view);
  f.height = 40 + scaled(520, view) * ((panels + 1) / 2);

  plot::Panel& pq = map_panel(f, view, "cost q(x)");
  add_values(pq, view, q);
  add_walls(pq, view);
  add_start_goal(pq, view, true);
  pq.color_scale.label = "q";

  const Eigen::VectorXd v0 = v.array() - finite_min(v);
  const double hi = std::max(finite_max(v0), 1e-12);
  const auto add_value_panel = [&](const std::string& title, const Eigen::VectorXd& values) {
    add_shared_scale_panel(f, view, title, values, hi, "value (shared scale)");
  };
  add_value_panel("value v(x) (full resolution)", v0);
  for (const StateFunction& s : v_hat) {
    require_size(view, s.values, s.title);
    const Eigen::VectorXd shifted = s.values.array() + best_offset(s.values, v0);
    add_value_panel(s.title, shifted);
  }
  return f;
}

plot::Figure plot_scaling_functions(const WorldView& view,
                                    const std::vector<StateFunction>& functions, int columns) {
  DWPLAN_REQUIRE(!functions.empty(), "plot_scaling_functions: no function given");
  DWPLAN_REQUIRE(columns >= 1, "plot_scaling_functions: columns = " << columns << " (≥ 1)");
  plot::Figure f;
  f.title = "Scaling functions (paper Fig. 2)";
  f.columns = columns;
  const int n = static_cast<int>(functions.size());
  const int rows = (n + columns - 1) / columns;
  f.width = scaled(600, view) * std::min(columns, n);
  f.height = 40 + scaled(520, view) * rows;
  for (const StateFunction& s : functions) {
    require_size(view, s.values, s.title);
    plot::Panel& p = map_panel(f, view, s.title);
    add_values(p, view, s.values);
    add_walls(p, view);
    p.color_scale.label = "phi(x)";
  }
  return f;
}

plot::Figure plot_level_accuracy(const std::vector<LevelPoint>& levels) {
  DWPLAN_REQUIRE(!levels.empty(), "plot_level_accuracy: no level given");
  plot::Figure f;
  f.title = "Global planning per level (paper Fig. 4)";
  f.width = 820;
  f.height = 1000;
  std::vector<double> level, rms, bases, warm_l, warm, cold_l, cold;
  for (const LevelPoint& l : levels) {
    level.push_back(l.level);
    rms.push_back(l.rms_v);
    bases.push_back(static_cast<double>(l.bases));
    if (l.warm_iterations > 0 && l.cold_iterations > 0) {
      warm_l.push_back(l.level);
      warm.push_back(static_cast<double>(l.warm_iterations));
      cold_l.push_back(l.level);
      cold.push_back(static_cast<double>(l.cold_iterations));
    }
  }
  const auto x_range = std::make_pair(*std::min_element(level.begin(), level.end()) - 0.5,
                                      *std::max_element(level.begin(), level.end()) + 0.5);
  // The three panels share the level axis and a log y axis.
  const auto level_panel = [&](const std::string& title,
                               const std::string& y_label) -> plot::Panel& {
    plot::Panel& p = f.add_panel();
    p.title = title;
    p.x_label = "level j";
    p.y_label = y_label;
    p.log_y = true;
    p.x_range = x_range;
    return p;
  };
  level_panel("RMS error of v_hat_j against v", "RMS v error")
      .add_series(level, rms, "RMS |v - v_hat_j| (offset removed)", plot::palette(0));
  level_panel("Number of bases |X_j|", "bases").add_series(level, bases, "|X_j|", plot::palette(1));
  plot::Panel& p3 = level_panel(warm.empty() ? "Solver iterations (no iteratively solved level)"
                                             : "Solver iterations, iteratively solved levels",
                                "iterations");
  p3.add_series(warm_l, warm, "warm start (from level j+1)", plot::palette(2));
  p3.add_series(cold_l, cold, "cold start (from 1)", plot::palette(1), true);
  return f;
}

plot::Figure plot_error_before_after(const WorldView& view, const Eigen::VectorXd& error_before,
                                     const Eigen::VectorXd& error_after,
                                     const std::vector<plot::Rect>& highlight) {
  require_size(view, error_before, "error before local planning");
  require_size(view, error_after, "error after local planning");
  plot::Figure f;
  f.title = "Value error |v - v_hat| before and after local planning (paper Fig. 5)";
  f.columns = 2;
  f.width = scaled(1200, view);
  f.height = scaled(580, view);
  const double hi = std::max({finite_max(error_before), finite_max(error_after), 1e-12});
  const std::string label = "|v - v_hat| (shared scale)";
  add_shared_scale_panel(f, view, "before local planning", error_before, hi, label, highlight);
  add_shared_scale_panel(f, view, "after local planning", error_after, hi, label, highlight);
  return f;
}

plot::Figure plot_trajectories(const WorldView& view,
                               const std::vector<TrajectoryPath>& trajectories,
                               const Eigen::Vector2d& start, const Eigen::Vector2d& goal,
                               double goal_radius) {
  plot::Figure f;
  f.title = "Closed-loop trajectories";
  f.width = scaled(800, view);
  f.height = scaled(800, view);
  plot::Panel& p = map_panel(f, view, "");
  add_walls(p, view);

  // Policies in order of first appearance, with their success counts for the legend.
  std::vector<std::string> policies;
  std::map<std::string, std::pair<int, int>> counts;  // reached, total
  for (const TrajectoryPath& t : trajectories) {
    DWPLAN_REQUIRE(!t.points.empty(), "trajectory of policy '" << t.policy << "' has no point");
    if (!counts.count(t.policy)) policies.push_back(t.policy);
    auto& c = counts[t.policy];
    c.first += t.reached_goal ? 1 : 0;
    c.second += 1;
  }
  std::vector<double> cross_x, cross_y;
  const double d = 1.2 * view.marker_size;
  for (std::size_t k = 0; k < policies.size(); ++k) {
    const plot::Color c = plot::palette(static_cast<int>(k));
    bool labelled = false;
    for (const TrajectoryPath& t : trajectories) {
      if (t.policy != policies[k]) continue;
      std::vector<double> x, y;
      for (const Eigen::Vector2d& q : t.points) {
        x.push_back(q.x());
        y.push_back(q.y());
      }
      std::string label;
      if (!labelled) {
        const auto& n = counts[t.policy];
        label = (t.policy.empty() ? std::string("runs") : t.policy) + " (" +
                std::to_string(n.first) + "/" + std::to_string(n.second) + " reached goal)";
        labelled = true;
      }
      p.add_polyline(std::move(x), std::move(y), {c.r, c.g, c.b, 0.75}, 1.3, label);
      if (t.collided) {
        const Eigen::Vector2d& e = t.points.back();
        cross_x.insert(cross_x.end(), {e.x() - d, e.x() + d, kNaN, e.x() - d, e.x() + d, kNaN});
        cross_y.insert(cross_y.end(), {e.y() - d, e.y() + d, kNaN, e.y() + d, e.y() - d, kNaN});
      }
    }
  }
  if (!cross_x.empty()) p.add_polyline(cross_x, cross_y, {0, 0, 0, 1}, 2.5, "collision");
  if (goal_radius > 0) add_circle(p, goal, goal_radius, kGoal, 2.0, "goal");
  p.add_points({start.x()}, {start.y()}, {0, 0, 0, 1}, plot::Marker::disc, 10, "start");
  p.add_points({start.x()}, {start.y()}, kStart, plot::Marker::disc, 5);
  return f;
}

}  // namespace dwplan::cli
