#pragma once
// The figures of the fractal example (paper Section VI-A, Figs. 2–5), built from plain data so
// that they can be drawn (and tested) without running the pipeline. Each function returns a
// plot::Figure; save it with plot::save_figure (PNG, SVG or PDF).
//
// Maps draw the states as squares of side `marker_size` (the sample spacing) coloured by a value
// with viridis and a colour bar, over the walls and solid blocks as dark filled rectangles. Map
// figures grow with the world (WorldView::figure_scale) so that walls and rooms stay legible at
// depths 3–4 (27 and 81 rooms across).
#include <Eigen/Core>

#include <string>
#include <vector>

#include "dwplan/world/fractal_world.hpp"
#include "dwplan/world/state_set.hpp"
#include "dwplan/world/world.hpp"
#include "plot/plot.hpp"

namespace dwplan::cli {

/// The geometry every map shares.
struct WorldView {
  Eigen::Vector2d lo{0, 0}, hi{1, 1};  ///< the world's bounds (the maps' axis ranges)
  std::vector<plot::Rect> walls;       ///< box obstacles
  std::vector<std::vector<Eigen::Vector2d>> polygons;  ///< polygon obstacles
  std::vector<double> x, y;                            ///< the states
  double marker_size = 0.1;  ///< side of a state's square (data units), > 0
  /// Map figures are figure_scale times their default size (≥ 1): the fractal view picks it so
  /// that a lattice cell (room + wall) spans ≥ 20 px (1 at depths ≤ 3, 2.3 at depth 4).
  double figure_scale = 1;
  bool has_start = false;
  Eigen::Vector2d start{0, 0};    ///< the robot's start (start room centre)
  Eigen::Vector2d goal{0, 0};     ///< the goal centre
  double goal_radius = 0;         ///< the goal disk (0 = none)
  std::vector<int> room;          ///< room of each state (optional; colours the samples)
  std::vector<plot::Rect> rooms;  ///< room interiors (optional)
  std::size_t states() const { return x.size(); }
};

/// A 2-D world and its states; marker_size > 0. InputError unless both are 2-D.
WorldView make_world_view(const World& world, const StateSet& states, double marker_size);
/// The fractal world with its samples, rooms, start and goal; marker_size = the room's inner
/// width / sqrt(samples per room), the mean spacing of the stratified samples; figure_scale as
/// documented above.
WorldView make_world_view(const FractalWorld& world);

/// The world with its samples (coloured by room when known), walls, start and goal. The samples
/// are discs of diameter 0.8 · marker_size in data units (at most 3 px), so that they stay apart
/// however dense the sampling.
plot::Figure plot_world(const WorldView& view);

/// One map of `values` (one per state) with a colour bar labelled `value_label`.
plot::Figure plot_state_map(const WorldView& view, const Eigen::VectorXd& values,
                            const std::string& title, const std::string& value_label);

/// A titled per-state function for a panel of a multi-map figure.
struct StateFunction {
  std::string title;
  Eigen::VectorXd values;
};

/// Paper Fig. 3: the cost q, the value v and the approximations v̂_j (eq. `lin_Bellman3`:
/// v̂_j = −log Φ_j w_j). v is shifted to min 0 and each v̂_j by the constant that best matches v
/// (v is defined up to a constant; planning_metrics.hpp), and v and all v̂_j share one colour
/// scale [0, max v] so that colours compare across panels. q has its own scale.
plot::Figure plot_cost_and_values(const WorldView& view, const Eigen::VectorXd& q,
                                  const Eigen::VectorXd& v,
                                  const std::vector<StateFunction>& v_hat);

/// Paper Fig. 2: scaling functions (columns of Φ_j, one per panel, each with its own colour
/// scale), `columns` panels per row.
plot::Figure plot_scaling_functions(const WorldView& view,
                                    const std::vector<StateFunction>& functions, int columns = 2);

/// One level of the global-planning table (plan_accuracy).
struct LevelPoint {
  int level = 0;
  std::int64_t bases = 0;             ///< |X_j|
  double rms_v = 0;                   ///< RMS error of v̂_j against v
  std::int64_t warm_iterations = -1;  ///< iterations from the warm start (−1 = not iterative)
  std::int64_t cold_iterations = -1;  ///< iterations from the cold start 1 (−1 = not run)
};

/// Paper Fig. 4: (top) RMS v error versus level, (middle) number of bases versus level, (bottom)
/// warm- and cold-start iterations versus level for the iteratively solved levels; log y axes.
plot::Figure plot_level_accuracy(const std::vector<LevelPoint>& levels);

/// Paper Fig. 5: |v − v̂| before and after local planning, two panels sharing one colour scale
/// [0, max of both]; `highlight` (optional) outlines regions, e.g. the rooms on the way to the
/// goal. Sizes must equal the view's states (InputError).
plot::Figure plot_error_before_after(const WorldView& view, const Eigen::VectorXd& error_before,
                                     const Eigen::VectorXd& error_after,
                                     const std::vector<plot::Rect>& highlight = {});

/// One closed-loop run for plot_trajectories.
struct TrajectoryPath {
  std::vector<Eigen::Vector2d> points;  ///< positions in time order (≥ 1)
  std::string policy;                   ///< legend group, e.g. "global + local"
  bool reached_goal = false;
  bool collided = false;  ///< ended on a wall (a cross marks the end)
};

/// Sampled closed-loop trajectories over the world, coloured by policy (one legend entry per
/// policy with its success count), start and goal marked.
plot::Figure plot_trajectories(const WorldView& view,
                               const std::vector<TrajectoryPath>& trajectories,
                               const Eigen::Vector2d& start, const Eigen::Vector2d& goal,
                               double goal_radius);

}  // namespace dwplan::cli
