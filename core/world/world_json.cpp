// World JSON: load_world, parse_world, world_to_json (format in world.hpp).
//
// Every error names the source, the key path (e.g. obstacles[3].hi) and the offending value.
// Unknown keys are errors too, so a misspelt "free_region" is not silently ignored.
#include <nlohmann/json.hpp>

#include <cmath>
#include <fstream>
#include <sstream>

#include "dwplan/error.hpp"
#include "dwplan/world/world.hpp"
#include "world_geometry.hpp"

namespace dwplan {
namespace {

using nlohmann::json;

// A JSON value for an error message, shortened when long.
std::string show(const json& value) {
  std::string text = value.dump();
  if (text.size() > 80) text = text.substr(0, 77) + "...";
  return text;
}

class Parser {
 public:
  explicit Parser(std::string source) : source_(std::move(source)) {}

  [[noreturn]] void fail(const std::string& path, const std::string& problem) const {
    throw InputError(source_ + ": " + path + ": " + problem);
  }

  void require_object(const json& j, const std::string& path) const {
    if (!j.is_object()) fail(path, "expected an object, got " + show(j));
  }

  void check_keys(const json& j, const std::string& path,
                  std::initializer_list<const char*> allowed) const {
    for (auto it = j.begin(); it != j.end(); ++it) {
      bool known = false;
      for (const char* key : allowed) known = known || it.key() == key;
      if (!known) {
        std::string list;
        for (const char* key : allowed) list += std::string(list.empty() ? "" : ", ") + key;
        fail(path.empty() ? it.key() : path + "." + it.key(),
             "unknown key (allowed here: " + list + ")");
      }
    }
  }

  const json& member(const json& j, const std::string& path, const char* key) const {
    auto it = j.find(key);
    if (it == j.end()) {
      fail(path.empty() ? std::string(key) : path + "." + key,
           "missing (required key), in " + show(j));
    }
    return *it;
  }

  double number(const json& j, const std::string& path) const {
    if (!j.is_number()) fail(path, "expected a number, got " + show(j));
    const double v = j.get<double>();
    if (!std::isfinite(v)) fail(path, "the number is not finite, got " + show(j));
    return v;
  }

  // An array of numbers; `dim` < 0 accepts any length ≥ 1.
  Eigen::VectorXd vector(const json& j, const std::string& path, int dim,
                         const char* dim_name) const {
    if (!j.is_array()) fail(path, "expected an array of numbers, got " + show(j));
    if (dim >= 0 && static_cast<int>(j.size()) != dim) {
      std::ostringstream out;
      out << "expected " << dim << " numbers (" << dim_name << "), got " << j.size() << ": "
          << show(j);
      fail(path, out.str());
    }
    if (j.empty()) fail(path, "expected a non-empty array of numbers, got []");
    Eigen::VectorXd v(j.size());
    for (std::size_t i = 0; i < j.size(); ++i) {
      v[i] = number(j[i], path + "[" + std::to_string(i) + "]");
    }
    return v;
  }

  Box box(const json& j, const std::string& path, int dim, const char* dim_name,
          std::initializer_list<const char*> keys) const {
    require_object(j, path);
    check_keys(j, path, keys);
    Box b;
    b.lo = vector(member(j, path, "lo"), path + ".lo", dim, dim_name);
    b.hi = vector(member(j, path, "hi"), path + ".hi", static_cast<int>(b.lo.size()),
                  dim < 0 ? "the length of lo" : dim_name);
    for (Eigen::Index i = 0; i < b.lo.size(); ++i) {
      if (b.lo[i] > b.hi[i]) {
        std::ostringstream out;
        out.precision(17);
        out << "hi[" << i << "] = " << b.hi[i] << " is less than lo[" << i << "] = " << b.lo[i]
            << " (lo = " << show(j["lo"]) << ", hi = " << show(j["hi"]) << ")";
        fail(path + ".hi", out.str());
      }
    }
    return b;
  }

  World world(const json& root) const {
    require_object(root, "(top level)");
    check_keys(root, "", {"bounds", "free_regions", "obstacles", "name", "description"});
    const Box bounds = box(member(root, "", "bounds"), "bounds", -1, "", {"lo", "hi"});
    const int dim = static_cast<int>(bounds.lo.size());
    if (dim > kMaxStateDim) {
      fail("bounds.lo", "the world dimension " + std::to_string(dim) + " exceeds " +
                            std::to_string(kMaxStateDim));
    }
    const char* dim_name = "the world dimension, from bounds";
    std::vector<Box> free_regions;
    if (auto it = root.find("free_regions"); it != root.end()) {
      if (!it->is_array()) fail("free_regions", "expected an array of boxes, got " + show(*it));
      for (std::size_t k = 0; k < it->size(); ++k) {
        free_regions.push_back(
            box((*it)[k], "free_regions[" + std::to_string(k) + "]", dim, dim_name, {"lo", "hi"}));
      }
    }
    std::vector<Box> boxes;
    std::vector<ConvexPolygon> polygons;
    if (auto it = root.find("obstacles"); it != root.end()) {
      if (!it->is_array()) fail("obstacles", "expected an array of obstacles, got " + show(*it));
      for (std::size_t k = 0; k < it->size(); ++k) {
        const std::string path = "obstacles[" + std::to_string(k) + "]";
        const json& o = (*it)[k];
        require_object(o, path);
        const json& type = member(o, path, "type");
        if (type == "box") {
          boxes.push_back(box(o, path, dim, dim_name, {"type", "lo", "hi"}));
        } else if (type == "polygon") {
          check_keys(o, path, {"type", "vertices"});
          if (dim != 2) {
            fail(path + ".type", "polygon obstacles need a 2-D world, but bounds have dimension " +
                                     std::to_string(dim));
          }
          const json& vs = member(o, path, "vertices");
          const std::string vpath = path + ".vertices";
          if (!vs.is_array()) fail(vpath, "expected an array of [x, y] points, got " + show(vs));
          ConvexPolygon polygon;
          for (std::size_t v = 0; v < vs.size(); ++v) {
            const Eigen::VectorXd p =
                vector(vs[v], vpath + "[" + std::to_string(v) + "]", 2, "a 2-D point");
            polygon.vertices.emplace_back(p[0], p[1]);
          }
          const std::string problem = detail::normalize_convex_polygon(polygon);
          if (!problem.empty()) fail(vpath, problem + "; vertices = " + show(vs));
          polygons.push_back(std::move(polygon));
        } else {
          fail(path + ".type", "expected \"box\" or \"polygon\", got " + show(type));
        }
      }
    }
    try {
      return World(bounds, std::move(free_regions), std::move(boxes), std::move(polygons));
    } catch (const InputError& e) {
      throw InputError(source_ + ": " + e.what());
    }
  }

 private:
  std::string source_;
};

// Line and column (1-based) of byte offset `byte` in `text`.
std::string line_column(const std::string& text, std::size_t byte) {
  std::size_t line = 1, column = 1;
  for (std::size_t i = 0; i < byte && i < text.size(); ++i) {
    if (text[i] == '\n') {
      ++line;
      column = 1;
    } else {
      ++column;
    }
  }
  return std::to_string(line) + ":" + std::to_string(column);
}

nlohmann::ordered_json box_json(const Box& b) {
  nlohmann::ordered_json j;
  j["lo"] = std::vector<double>(b.lo.data(), b.lo.data() + b.lo.size());
  j["hi"] = std::vector<double>(b.hi.data(), b.hi.data() + b.hi.size());
  return j;
}

}  // namespace

World parse_world(const std::string& json_text, const std::string& source) {
  json root;
  try {
    root = json::parse(json_text);
  } catch (const json::parse_error& e) {
    // e.byte is 1-based and points just past the offending character.
    const std::size_t byte = e.byte > 0 ? e.byte - 1 : 0;
    throw InputError(source + ":" + line_column(json_text, byte) + ": invalid JSON: " + e.what());
  } catch (const json::exception& e) {  // e.g. out_of_range.406 for a number like 1e400
    throw InputError(source + ": invalid JSON: " + e.what());
  }
  return Parser(source).world(root);
}

World load_world(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  DWPLAN_REQUIRE(in.good(), path << ": cannot open the world file");
  std::ostringstream text;
  text << in.rdbuf();
  DWPLAN_REQUIRE(!in.bad(), path << ": read error");
  return parse_world(text.str(), path);
}

std::string world_to_json(const World& world) {
  // One object per line: readable, diff-friendly, and exact (nlohmann writes the shortest
  // decimal that round-trips each double).
  std::string out = "{\n  \"bounds\": " + box_json(world.bounds()).dump();
  if (!world.free_regions().empty()) {
    out += ",\n  \"free_regions\": [";
    for (std::size_t k = 0; k < world.free_regions().size(); ++k) {
      out += (k ? ",\n    " : "\n    ") + box_json(world.free_regions()[k]).dump();
    }
    out += "\n  ]";
  }
  const std::size_t count = world.box_obstacles().size() + world.polygon_obstacles().size();
  if (count > 0) {
    out += ",\n  \"obstacles\": [";
    std::size_t k = 0;
    for (const Box& b : world.box_obstacles()) {
      nlohmann::ordered_json o = {{"type", "box"}};
      o.update(box_json(b));
      out += (k++ ? ",\n    " : "\n    ") + o.dump();
    }
    for (const ConvexPolygon& p : world.polygon_obstacles()) {
      nlohmann::ordered_json vs = nlohmann::ordered_json::array();
      for (const Eigen::Vector2d& v : p.vertices) vs.push_back({v.x(), v.y()});
      nlohmann::ordered_json o = {{"type", "polygon"}, {"vertices", vs}};
      out += (k++ ? ",\n    " : "\n    ") + o.dump();
    }
    out += "\n  ]";
  }
  out += "\n}\n";
  return out;
}

}  // namespace dwplan
