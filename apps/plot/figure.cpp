// Panel's layer builders (figure.hpp): each add_* records one Layer for the renderer.
#include "plot/figure.hpp"

#include <utility>

namespace dwplan::plot {
namespace {

Layer make_layer(Layer::Kind kind, std::vector<double> x, std::vector<double> y, Color color,
                 const std::string& label) {
  Layer l;
  l.kind = kind;
  l.x = std::move(x);
  l.y = std::move(y);
  l.color = color;
  l.label = label;
  return l;
}

}  // namespace

Panel& Panel::add_rectangles(std::vector<Rect> rects, Color fill, const std::string& label) {
  Layer l = make_layer(Layer::Kind::rectangles, {}, {}, fill, label);
  l.rects = std::move(rects);
  layers_.push_back(std::move(l));
  return *this;
}

Panel& Panel::add_rectangle_outlines(std::vector<Rect> rects, Color stroke, double width,
                                     const std::string& label) {
  Layer l = make_layer(Layer::Kind::rectangle_outlines, {}, {}, stroke, label);
  l.rects = std::move(rects);
  l.width = width;
  layers_.push_back(std::move(l));
  return *this;
}

Panel& Panel::add_polygons(std::vector<std::vector<Eigen::Vector2d>> polygons, Color fill) {
  Layer l = make_layer(Layer::Kind::polygons, {}, {}, fill, "");
  l.polygons = std::move(polygons);
  layers_.push_back(std::move(l));
  return *this;
}

Panel& Panel::add_scatter(std::vector<double> x, std::vector<double> y, std::vector<double> values,
                          Marker marker, double size) {
  Layer l = make_layer(Layer::Kind::scatter, std::move(x), std::move(y), {}, "");
  l.values = std::move(values);
  l.marker = marker;
  l.size = size;
  layers_.push_back(std::move(l));
  return *this;
}

Panel& Panel::add_points(std::vector<double> x, std::vector<double> y, Color color, Marker marker,
                         double diameter_px, const std::string& label) {
  Layer l = make_layer(Layer::Kind::points, std::move(x), std::move(y), color, label);
  l.marker = marker;
  l.size = diameter_px;
  layers_.push_back(std::move(l));
  return *this;
}

Panel& Panel::add_polyline(std::vector<double> x, std::vector<double> y, Color color,
                           double width_px, const std::string& label, bool dashed) {
  Layer l = make_layer(Layer::Kind::polyline, std::move(x), std::move(y), color, label);
  l.width = width_px;
  l.dashed = dashed;
  layers_.push_back(std::move(l));
  return *this;
}

Panel& Panel::add_series(std::vector<double> x, std::vector<double> y, const std::string& label,
                         Color color, bool dashed) {
  Layer l = make_layer(Layer::Kind::series, std::move(x), std::move(y), color, label);
  l.width = 1.8;
  l.dashed = dashed;
  l.markers = true;
  layers_.push_back(std::move(l));
  return *this;
}

}  // namespace dwplan::plot
