// Figures of `dwplan quadrotor` (paper Fig. 7).
#include "quadrotor_figures.hpp"

#include <cmath>
#include <limits>
#include <map>

#include "dwplan/error.hpp"

namespace dwplan::cli {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

void add_outline(plot::Panel& p, const PlanarOutline& o, const plot::Color& c, double width,
                 const std::string& label) {
  if (!o.disk) {
    p.add_rectangle_outlines({{o.lo.x(), o.lo.y(), o.hi.x(), o.hi.y()}}, c, width, label);
    return;
  }
  std::vector<double> x, y;
  constexpr int kSegments = 72;
  for (int k = 0; k <= kSegments; ++k) {
    const double a = 6.283185307179586 * k / kSegments;
    x.push_back(o.center.x() + o.radius * std::cos(a));
    y.push_back(o.center.y() + o.radius * std::sin(a));
  }
  p.add_polyline(std::move(x), std::move(y), c, width, label);
}

}  // namespace

plot::Figure plot_quadrotor_trajectories(const QuadrotorFigureData& data) {
  DWPLAN_REQUIRE(data.grid_x.size() == data.grid_y.size() && data.grid_x.size() == data.cost.size(),
                 "quadrotor figure: grid x, y and cost have " << data.grid_x.size() << ", "
                                                              << data.grid_y.size() << " and "
                                                              << data.cost.size() << " values");
  DWPLAN_REQUIRE(data.cell > 0 && std::isfinite(data.cell),
                 "quadrotor figure: cell = " << data.cell << " must be > 0");
  plot::Figure f;
  f.title = data.title;
  f.width = 820;
  f.height = 760;
  plot::Panel& p = f.add_panel();
  p.x_label = "x (m)";
  p.y_label = "y (m)";
  p.equal_aspect = true;
  const double w = data.half_width + data.cell / 2;
  p.x_range = std::make_pair(-w, w);
  p.y_range = std::make_pair(-w, w);
  p.color_scale.label = "position cost q(x, y)";
  p.legend_corner = plot::Corner::bottom_right;
  p.add_scatter(data.grid_x, data.grid_y, data.cost, plot::Marker::square, data.cell);
  for (std::size_t k = 0; k < data.obstacles.size(); ++k)
    add_outline(p, data.obstacles[k], {1, 1, 1, 1}, 2.5, k == 0 ? "obstacle" : "");
  add_outline(p, data.goal, {0.0, 0.62, 0.45, 1}, 3.0, "goal region");

  std::map<std::string, int> counts;
  for (const PlanarTrajectory& t : data.trajectories) ++counts[t.outcome];
  std::map<std::string, bool> labelled;
  for (const PlanarTrajectory& t : data.trajectories) {
    DWPLAN_REQUIRE(!t.points.empty(), "quadrotor figure: a trajectory has no point");
    std::vector<double> x, y;
    for (const Eigen::Vector2d& q : t.points) {
      x.push_back(q.x());
      y.push_back(q.y());
    }
    const bool ok = t.outcome == "goal";
    const plot::Color c = ok ? plot::Color{0.90, 0.35, 0.0, 0.85} : plot::Color{0.8, 0.0, 0.0, 0.9};
    std::string label;
    if (!labelled[t.outcome]) {
      label = t.outcome + " (" + std::to_string(counts[t.outcome]) + " shown)";
      labelled[t.outcome] = true;
    }
    p.add_polyline(std::move(x), std::move(y), c, ok ? 1.4 : 2.0, label, !ok);
    if (!ok) {
      const Eigen::Vector2d& e = t.points.back();
      const double d = 0.06;
      p.add_polyline({e.x() - d, e.x() + d, kNaN, e.x() - d, e.x() + d},
                     {e.y() - d, e.y() + d, kNaN, e.y() + d, e.y() - d}, {0, 0, 0, 1}, 2.0);
    }
  }
  p.add_points({data.start.x()}, {data.start.y()}, {0, 0, 0, 1}, plot::Marker::disc, 11, "start");
  p.add_points({data.start.x()}, {data.start.y()}, {1, 1, 1, 1}, plot::Marker::disc, 5);
  return f;
}

}  // namespace dwplan::cli
