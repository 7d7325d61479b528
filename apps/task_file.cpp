#include "task_file.hpp"

#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "dwplan/error.hpp"

namespace dwplan::cli {
namespace {

using nlohmann::json;

double number_at(const json& node, const std::string& key, const std::string& where) {
  DWPLAN_REQUIRE(node.contains(key), where << ": missing key '" << key << "'");
  const json& value = node.at(key);
  DWPLAN_REQUIRE(value.is_number() && std::isfinite(value.get<double>()),
                 where << "." << key << ": expected a finite number, got " << value.dump());
  return value.get<double>();
}

Eigen::VectorXd vector_at(const json& node, const std::string& key, std::int64_t dim,
                          const std::string& where) {
  DWPLAN_REQUIRE(node.contains(key), where << ": missing key '" << key << "'");
  const json& value = node.at(key);
  DWPLAN_REQUIRE(
      value.is_array() && static_cast<std::int64_t>(value.size()) == dim,
      where << "." << key << ": expected an array of " << dim << " numbers, got " << value.dump());
  Eigen::VectorXd out(dim);
  for (std::int64_t i = 0; i < dim; ++i) {
    DWPLAN_REQUIRE(
        value[i].is_number() && std::isfinite(value[i].get<double>()),
        where << "." << key << "[" << i << "]: expected a finite number, got " << value[i].dump());
    out[i] = value[i].get<double>();
  }
  return out;
}

}  // namespace

Task read_task_file(const std::string& path, const StateSet& states, double h) {
  // A directory opens as a stream but throws std::ios_base::failure on the first read.
  DWPLAN_REQUIRE(!std::filesystem::is_directory(path),
                 "task file '" << path << "' is a directory, not a file");
  std::ifstream in(path);
  DWPLAN_REQUIRE(in.good(), "cannot open task file '" << path << "'");
  json root;
  try {
    root = json::parse(in);
  } catch (const json::parse_error& e) {
    throw InputError(path + ": invalid JSON: " + e.what());
  } catch (const json::exception& e) {  // e.g. out_of_range.406 for a number like 1e400
    throw InputError(path + ": invalid JSON: " + e.what());
  }
  DWPLAN_REQUIRE(root.is_object(), path << ": expected a JSON object");
  const std::int64_t n = states.rows();
  const std::int64_t d = states.cols();
  Task task;
  task.h = h;
  task.q.resize(n);
  for (auto it = root.begin(); it != root.end(); ++it) {
    DWPLAN_REQUIRE(it.key() == "q" || it.key() == "regions" || it.key() == "default_cost",
                   path << ": unknown key '" << it.key()
                        << "' (expected 'q', or 'regions' and 'default_cost')");
  }
  if (root.contains("q")) {
    DWPLAN_REQUIRE(!root.contains("regions"), path << ": give either 'q' or 'regions', not both");
    const json& q = root["q"];
    DWPLAN_REQUIRE(q.is_array() && static_cast<std::int64_t>(q.size()) == n,
                   path << ": q: expected an array of " << n << " values (one per state), got "
                        << (q.is_array() ? std::to_string(q.size()) + " values" : q.dump()));
    for (std::int64_t i = 0; i < n; ++i) {
      DWPLAN_REQUIRE(q[i].is_number() && std::isfinite(q[i].get<double>()),
                     path << ": q[" << i << "]: expected a finite number, got " << q[i].dump());
      task.q[i] = q[i].get<double>();
    }
  } else {
    DWPLAN_REQUIRE(root.contains("regions") && root["regions"].is_array(),
                   path << ": expected 'q' (per state) or a 'regions' array");
    const double default_cost = number_at(root, "default_cost", path);
    task.q.setConstant(default_cost);
    std::vector<char> assigned(static_cast<std::size_t>(n), 0);
    const json& regions = root["regions"];
    for (std::size_t r = 0; r < regions.size(); ++r) {
      const std::string where = path + ": regions[" + std::to_string(r) + "]";
      const json& region = regions[r];
      DWPLAN_REQUIRE(region.is_object() && region.contains("type") && region["type"].is_string(),
                     where << ": expected an object with a string 'type' (disk or box)");
      const std::string type = region["type"].get<std::string>();
      const double cost = number_at(region, "cost", where);
      std::int64_t covered = 0;
      if (type == "disk") {
        const Eigen::VectorXd center = vector_at(region, "center", d, where);
        const double radius = number_at(region, "radius", where);
        DWPLAN_REQUIRE(radius > 0, where << ".radius: must be > 0, got " << radius);
        for (std::int64_t i = 0; i < n; ++i) {
          if (!assigned[i] && (states.row(i).transpose() - center).norm() <= radius) {
            task.q[i] = cost;
            assigned[i] = 1;
            ++covered;
          }
        }
      } else if (type == "box") {
        const Eigen::VectorXd lo = vector_at(region, "lo", d, where);
        const Eigen::VectorXd hi = vector_at(region, "hi", d, where);
        for (std::int64_t k = 0; k < d; ++k) {
          DWPLAN_REQUIRE(lo[k] <= hi[k], where << ": lo[" << k << "] = " << lo[k] << " > hi[" << k
                                               << "] = " << hi[k]);
        }
        for (std::int64_t i = 0; i < n; ++i) {
          const Eigen::VectorXd x = states.row(i).transpose();
          if (!assigned[i] && (x.array() >= lo.array()).all() && (x.array() <= hi.array()).all()) {
            task.q[i] = cost;
            assigned[i] = 1;
            ++covered;
          }
        }
      } else {
        throw InputError(where + ".type: unknown region type '" + type + "' (disk or box)");
      }
      // A region without states (a goal inside a wall, outside the bounds or between the samples)
      // would be silently ignored, the task planned without its goal.
      DWPLAN_REQUIRE(covered > 0, where << ": covers none of the " << n
                                        << " states not assigned to an earlier region (outside "
                                           "the free space or the sampled states?)");
    }
  }
  task.validate(n);
  return task;
}

}  // namespace dwplan::cli
