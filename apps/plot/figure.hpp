#pragma once
// What a figure is (retained mode): a title and a grid of Panels, each with axes, a colour
// scale and layers drawn in the order they were added (filled rectangles and polygons, scatters
// of states coloured by a value, fixed-colour points, polylines, line-chart series). Nothing
// here draws; figure_output.hpp renders and writes a Figure.
//
// Coordinates of layers are data coordinates; sizes noted "px" are device units (pixels in PNG,
// points in SVG/PDF). The figure's width and height are device units too.
#include <Eigen/Core>

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "plot/color.hpp"

namespace dwplan::plot {

/// An axis-aligned rectangle in data coordinates (corners in any order).
struct Rect {
  double x0 = 0, y0 = 0, x1 = 0, y1 = 0;
};

enum class Marker { square, disc };

enum class Corner { top_right, top_left, bottom_right, bottom_left };

/// How a panel maps scatter values to colours.
struct ColorScale {
  /// true: [lo, hi] is the range of the finite scatter values of the panel (a constant range is
  /// widened by ±0.5). false: lo < hi as given (values outside are drawn with the end colours).
  bool automatic = true;
  double lo = 0, hi = 1;
  std::string label;     ///< the colour bar's title
  bool show_bar = true;  ///< draw the colour bar (only when the panel has a scatter layer)
};

/// One layer of a panel (use Panel's add_* functions; the fields are for the renderer).
struct Layer {
  enum class Kind { rectangles, rectangle_outlines, polygons, scatter, points, polyline, series };
  Kind kind = Kind::points;
  std::vector<Rect> rects;
  std::vector<std::vector<Eigen::Vector2d>> polygons;
  std::vector<double> x, y, values;
  Color color;
  Marker marker = Marker::disc;
  double size = 1;   ///< scatter: marker side/diameter in data units; points: diameter in px
  double width = 1;  ///< line width in px (polyline, series, outlines)
  bool dashed = false;
  bool markers = false;  ///< series: a disc at every point
  std::string label;     ///< legend entry ("" = none)
};

class Panel {
 public:
  std::string title, x_label, y_label;
  /// Data ranges; unset = the extent of the layers' coordinates, padded by `pad` of the span on
  /// each side (in log10 space on a log axis).
  std::optional<std::pair<double, double>> x_range, y_range;
  double pad = 0.04;
  bool equal_aspect = false;  ///< one data unit is as long on both axes (maps)
  /// Logarithmic y axis: decade ticks; points with y ≤ 0 are left out (they break a line).
  bool log_y = false;
  bool show_legend = true;  ///< when some layer has a label
  /// Preferred legend corner; another corner is used when it covers fewer line points.
  Corner legend_corner = Corner::top_right;
  ColorScale color_scale;

  /// Filled rectangles (walls, obstacles).
  Panel& add_rectangles(std::vector<Rect> rects, Color fill, const std::string& label = "");
  /// Rectangle outlines of `width` px (highlighted regions).
  Panel& add_rectangle_outlines(std::vector<Rect> rects, Color stroke, double width,
                                const std::string& label = "");
  /// Filled polygons (≥ 3 vertices each).
  Panel& add_polygons(std::vector<std::vector<Eigen::Vector2d>> polygons, Color fill);
  /// States coloured by `values` through the panel's colour scale; markers of side (square) or
  /// diameter (disc) `size` in data units, e.g. the sample spacing, so that they tile a region.
  /// x, y, values: equal sizes, finite coordinates (NaN values are drawn grey); size > 0.
  Panel& add_scatter(std::vector<double> x, std::vector<double> y, std::vector<double> values,
                     Marker marker, double size);
  /// Fixed-colour points of diameter `diameter_px` (samples, start and goal markers).
  Panel& add_points(std::vector<double> x, std::vector<double> y, Color color, Marker marker,
                    double diameter_px, const std::string& label = "");
  /// A polyline (a trajectory); non-finite points break it.
  Panel& add_polyline(std::vector<double> x, std::vector<double> y, Color color, double width_px,
                      const std::string& label = "", bool dashed = false);
  /// A line-chart series with a disc marker at each point; non-finite points (and y ≤ 0 on a
  /// log axis) break the line.
  Panel& add_series(std::vector<double> x, std::vector<double> y, const std::string& label,
                    Color color, bool dashed = false);

  const std::vector<Layer>& layers() const { return layers_; }

 private:
  std::vector<Layer> layers_;
};

struct Figure {
  std::string title;
  int width = 900, height = 700;  ///< device units, 64 … 10000
  int columns = 1;                ///< panels are laid out row-major in this many columns (≥ 1)
  std::vector<Panel> panels;
  Panel& add_panel() { return panels.emplace_back(); }
};

}  // namespace dwplan::plot
