#include "fractal_config.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <sstream>

#include "dwplan/error.hpp"

namespace dwplan::cli {
namespace {

using nlohmann::json;

// A closed or open interval, printed as e.g. "(0, 1]".
struct Bound {
  double lo, hi;
  bool lo_open = false, hi_open = false;
  bool contains(double v) const {
    return std::isfinite(v) && (lo_open ? v > lo : v >= lo) && (hi_open ? v < hi : v <= hi);
  }
};

std::ostream& operator<<(std::ostream& out, const Bound& b) {
  return out << (b.lo_open ? "(" : "[") << b.lo << ", " << b.hi << (b.hi_open ? ")" : "]");
}

// One parameter: its key, option help, and how to bind, read, copy, print and check it.
struct Field {
  std::string key;
  std::function<void(CLI::App&, FractalConfig&)> add_option;
  std::function<void(const json&, FractalConfig&, const std::string&)> from_json;
  std::function<void(const FractalConfig&, FractalConfig&)> copy;
  std::function<void(const FractalConfig&, json&)> to_json;
  std::function<void(const FractalConfig&, const std::string&)> validate;
};

std::string option_name(const std::string& key) {
  std::string name = "--" + key;
  std::replace(name.begin(), name.end(), '_', '-');
  return name;
}

template <class T>
Field numeric_field(const std::string& key, T FractalConfig::*member, const std::string& help,
                    Bound bound) {
  Field f;
  f.key = key;
  f.add_option = [=](CLI::App& app, FractalConfig& c) {
    app.add_option(option_name(key), c.*member, help)->capture_default_str();
  };
  f.from_json = [=](const json& j, FractalConfig& c, const std::string& source) {
    if constexpr (std::is_same_v<T, double>) {
      DWPLAN_REQUIRE(j.is_number(),
                     source << ": " << key << " = " << j.dump() << ": expected a number");
      c.*member = j.get<double>();
    } else if constexpr (std::is_same_v<T, std::uint64_t>) {
      DWPLAN_REQUIRE(j.is_number_unsigned(), source << ": " << key << " = " << j.dump()
                                                    << ": expected a non-negative integer");
      c.*member = j.get<std::uint64_t>();
    } else {
      DWPLAN_REQUIRE(j.is_number_integer(),
                     source << ": " << key << " = " << j.dump() << ": expected an integer");
      // Range-check before narrowing so that the message shows the value as written.
      const double v = j.is_number_unsigned() ? static_cast<double>(j.get<std::uint64_t>())
                                              : static_cast<double>(j.get<std::int64_t>());
      DWPLAN_REQUIRE(bound.contains(v),
                     source << ": " << key << " = " << j.dump() << " is out of range " << bound);
      c.*member = static_cast<T>(v);
    }
  };
  f.copy = [=](const FractalConfig& from, FractalConfig& to) { to.*member = from.*member; };
  f.to_json = [=](const FractalConfig& c, json& j) { j[key] = c.*member; };
  f.validate = [=](const FractalConfig& c, const std::string& source) {
    if constexpr (!std::is_same_v<T, std::uint64_t>) {
      const double v = static_cast<double>(c.*member);
      DWPLAN_REQUIRE(bound.contains(v),
                     source << ": " << key << " = " << c.*member << " is out of range " << bound);
    }
  };
  return f;
}

Field choice_field(const std::string& key, std::string FractalConfig::*member,
                   const std::string& help, std::vector<std::string> choices) {
  const auto list = [choices] {
    std::string s;
    for (const std::string& c : choices) s += (s.empty() ? "" : ", ") + c;
    return s;
  }();
  Field f;
  f.key = key;
  f.add_option = [=](CLI::App& app, FractalConfig& c) {
    app.add_option(option_name(key), c.*member, help + " (" + list + ")")->capture_default_str();
  };
  f.from_json = [=](const json& j, FractalConfig& c, const std::string& source) {
    DWPLAN_REQUIRE(j.is_string(),
                   source << ": " << key << " = " << j.dump() << ": expected a string");
    c.*member = j.get<std::string>();
  };
  f.copy = [=](const FractalConfig& from, FractalConfig& to) { to.*member = from.*member; };
  f.to_json = [=](const FractalConfig& c, json& j) { j[key] = c.*member; };
  f.validate = [=](const FractalConfig& c, const std::string& source) {
    DWPLAN_REQUIRE(std::find(choices.begin(), choices.end(), c.*member) != choices.end(),
                   source << ": " << key << " = '" << c.*member << "' is not one of " << list);
  };
  return f;
}

Field level_list_field(const std::string& key, std::vector<int> FractalConfig::*member,
                       const std::string& help, std::size_t max_count, Bound bound) {
  Field f;
  f.key = key;
  f.add_option = [=](CLI::App& app, FractalConfig& c) {
    app.add_option(option_name(key), c.*member, help)
        ->delimiter(',')
        ->expected(1, static_cast<int>(max_count))
        ->capture_default_str();
  };
  f.from_json = [=](const json& j, FractalConfig& c, const std::string& source) {
    DWPLAN_REQUIRE(j.is_array(),
                   source << ": " << key << " = " << j.dump() << ": expected an array of integers");
    std::vector<int> values;
    for (const json& e : j) {
      DWPLAN_REQUIRE(e.is_number_integer(), source << ": " << key << " = " << j.dump()
                                                   << ": expected an array of integers");
      const auto v = e.get<std::int64_t>();
      DWPLAN_REQUIRE(bound.contains(static_cast<double>(v)),
                     source << ": " << key << " = " << j.dump() << ": value " << v
                            << " is out of range " << bound);
      values.push_back(static_cast<int>(v));
    }
    c.*member = values;
  };
  f.copy = [=](const FractalConfig& from, FractalConfig& to) { to.*member = from.*member; };
  f.to_json = [=](const FractalConfig& c, json& j) { j[key] = c.*member; };
  f.validate = [=](const FractalConfig& c, const std::string& source) {
    const std::vector<int>& v = c.*member;
    DWPLAN_REQUIRE(!v.empty() && v.size() <= max_count, source << ": " << key << " has " << v.size()
                                                               << " entries (1 … " << max_count
                                                               << ")");
    for (int x : v)
      DWPLAN_REQUIRE(bound.contains(x),
                     source << ": " << key << ": value " << x << " is out of range " << bound);
  };
  return f;
}

const std::vector<Field>& fields() {
  static const std::vector<Field> table = [] {
    using C = FractalConfig;
    std::vector<Field> t;
    t.push_back(numeric_field("depth", &C::depth, "Fractal depth L: 5^L rooms", {1, 4}));
    t.push_back(
        numeric_field("samples_per_room", &C::samples_per_room, "Samples per room", {4, 2000}));
    t.push_back(numeric_field("seed", &C::seed, "Sampling seed", {0, 0}));
    t.push_back(numeric_field("h", &C::h, "Time step h", {0, 1, true, false}));
    t.push_back(numeric_field("sigma", &C::sigma, "Noise level sigma", {0, 100, true, false}));
    t.push_back(
        numeric_field("radius", &C::radius, "Gaussian truncation radius (Mahalanobis)", {1, 10}));
    t.push_back(numeric_field("eps", &C::eps, "Tree QR precision epsilon", {1e-12, 0.5}));
    t.push_back(choice_field("engine", &C::engine, "Tree QR engine", {"gram-schmidt", "spqr"}));
    t.push_back(choice_field("basis", &C::basis,
                             "Tree basis (auto: orthonormal at depth <= 2, localized above)",
                             {"auto", "orthonormal", "localized"}));
    t.push_back(choice_field("balanced", &C::balanced,
                             "Balanced reference solve (auto: when the plain solution's range "
                             "exceeds double precision)",
                             {"auto", "on", "off"}));
    t.push_back(numeric_field("level", &C::level,
                              "Output level l of the global plan (localized tree: the room "
                              "level unless given)",
                              {0, 40}));
    t.push_back(choice_field("solver", &C::solver, "Level solver", {"power", "arnoldi"}));
    t.push_back(numeric_field("tolerance", &C::tolerance, "Residual tolerance per level",
                              {0, 1e-2, true, false}));
    t.push_back(numeric_field("dense_max_size", &C::dense_max_size,
                              "Levels with at most this many bases are solved densely", {0, 3000}));
    t.push_back(level_list_field("figure_levels", &C::figure_levels,
                                 "Levels of v_hat drawn beside v (comma-separated)", 4, {0, 40}));
    t.push_back(
        numeric_field("k_lp", &C::k_lp, "Local planning horizon k_LP (steps)", {1, 1 << 20}));
    t.push_back(numeric_field("stationary_share", &C::stationary_share,
                              "Local planning: share of the states re-solved where the optimal "
                              "chain settles (0 = off)",
                              {0, 0.5}));
    t.push_back(numeric_field("region_share", &C::region_share,
                              "Local planning: at most this share of the states in the robot's "
                              "Bellman region",
                              {0, 1, true, false}));
    t.push_back(numeric_field("k_rhc", &C::k_rhc, "Receding-horizon steps k_RHC", {1, 10000}));
    t.push_back(numeric_field("tau_r", &C::tau_r, "Re-planning period tau_r (<= h k_RHC)",
                              {0, 10, true, false}));
    t.push_back(numeric_field("runs", &C::runs, "Closed-loop runs per policy", {1, 100000}));
    t.push_back(numeric_field("run_seed", &C::run_seed, "Closed-loop noise seed", {0, 0}));
    t.push_back(numeric_field("time_limit", &C::time_limit,
                              "Closed loop: simulated seconds per run (0 = auto: max(120, 8 s per "
                              "door hop from start to goal))",
                              {0, 1e5}));
    t.push_back(choice_field("collision", &C::collision,
                             "Closed loop: a substep crossing a wall is discarded and counted "
                             "(stay) or ends the run (fail)",
                             {"stay", "fail"}));
    t.push_back(numeric_field("noise_scale", &C::noise_scale,
                              "Closed loop: simulated noise / sigma", {0, 10}));
    t.push_back(
        numeric_field("strict_noise_scale", &C::strict_noise_scale,
                      "Closed loop: noise / sigma of the extra runs in which a wall contact "
                      "ends the run (0 = skip)",
                      {0, 10}));
    t.push_back(choice_field("format", &C::format, "Figure format", {"png", "svg", "pdf"}));
    return t;
  }();
  return table;
}

}  // namespace

std::vector<std::string> fractal_config_keys() {
  std::vector<std::string> keys;
  for (const Field& f : fields()) keys.push_back(f.key);
  return keys;
}

void FractalConfig::validate(const std::string& source) const {
  for (const Field& f : fields()) f.validate(*this, source);
  const double tau = h * k_rhc;
  DWPLAN_REQUIRE(tau_r <= tau * (1 + 1e-12), source << ": tau_r = " << tau_r
                                                    << " exceeds tau = h * k_rhc = " << tau
                                                    << " (tau_r must be in (0, h k_RHC])");
}

nlohmann::json FractalConfig::to_json() const {
  json j = json::object();
  for (const Field& f : fields()) f.to_json(*this, j);
  return j;
}

void FractalConfig::apply_json(const nlohmann::json& object, const std::string& source) {
  DWPLAN_REQUIRE(object.is_object(),
                 source << ": expected a JSON object of parameters, got " << object.type_name());
  for (auto it = object.begin(); it != object.end(); ++it) {
    const auto f = std::find_if(fields().begin(), fields().end(),
                                [&](const Field& x) { return x.key == it.key(); });
    if (f == fields().end()) {
      std::string known;
      for (const std::string& k : fractal_config_keys()) known += (known.empty() ? "" : ", ") + k;
      DWPLAN_REQUIRE(false,
                     source << ": unknown key '" << it.key() << "' (known keys: " << known << ")");
    }
    f->from_json(it.value(), *this, source);
    if (it.key() == "level") level_given = true;
  }
}

FractalConfig read_fractal_config(const std::string& path, FractalConfig base) {
  DWPLAN_REQUIRE(!std::filesystem::is_directory(path),
                 "--config " << path << ": is a directory, not a file");
  std::ifstream in(path);
  DWPLAN_REQUIRE(in.good(), "--config " << path << ": cannot open the file");
  std::stringstream text;
  text << in.rdbuf();
  const std::string content = text.str();
  json object;
  try {
    object = json::parse(content);
  } catch (const json::parse_error& e) {
    // Convert the byte offset to line:column.
    const std::size_t at = std::min<std::size_t>(e.byte == 0 ? 0 : e.byte - 1, content.size());
    const auto line = 1 + std::count(content.begin(), content.begin() + at, '\n');
    const std::size_t nl = content.rfind('\n', at == 0 ? 0 : at - 1);
    const std::size_t column = nl == std::string::npos ? at + 1 : at - nl;
    DWPLAN_REQUIRE(
        false, path << ":" << line << ":" << column << ": JSON syntax error (" << e.what() << ")");
  } catch (const json::exception& e) {  // e.g. out_of_range.406 for a number like 1e999
    DWPLAN_REQUIRE(false, path << ": invalid JSON (" << e.what() << ")");
  }
  base.apply_json(object, path);
  base.validate(path);
  return base;
}

FractalOptionBinding::FractalOptionBinding(CLI::App& command)
    : command_(&command),
      cli_(std::make_shared<FractalConfig>()),
      config_path_(std::make_shared<std::string>()) {
  command.add_option("--config", *config_path_,
                     "JSON file of parameters (keys as the options, '_' for '-'); options given "
                     "here override it");
  for (const Field& f : fields()) f.add_option(command, *cli_);
}

FractalConfig FractalOptionBinding::resolve() const {
  FractalConfig c;
  if (!config_path_->empty()) c = read_fractal_config(*config_path_);
  for (const Field& f : fields())
    if (command_->get_option(option_name(f.key))->count() > 0) {
      f.copy(*cli_, c);
      if (f.key == "level") c.level_given = true;
    }
  c.validate("command line");
  return c;
}

}  // namespace dwplan::cli
