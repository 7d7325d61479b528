#pragma once
// What every accuracy-regression test shares (datasets/regression/README.md): where the
// references live, whether this run rewrites them (scripts/regenerate_references.sh sets
// DWPLAN_REGENERATE_REFERENCES=1), and the comparison that lists every moved figure at once.
#include <cmath>
#include <cstdlib>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

namespace dwplan::regression {

inline bool regenerating() {
  const char* v = std::getenv("DWPLAN_REGENERATE_REFERENCES");
  return v != nullptr && std::string(v) == "1";
}

inline std::string reference_dir() {
  return std::string(DWPLAN_SOURCE_DIR) + "/datasets/regression";
}
inline std::string reference_path(const std::string& name) {
  return reference_dir() + "/" + name + ".json";
}

// Collects every difference as one readable report.
class Comparison {
 public:
  void exact(const std::string& what, long long ref, long long now) {
    if (ref != now) add(what, std::to_string(ref), std::to_string(now), "exact");
  }
  void exact(const std::string& what, const nlohmann::json& ref, const nlohmann::json& now) {
    if (ref != now) add(what, ref.dump(), now.dump(), "exact");
  }
  void close(const std::string& what, double ref, double now, double abs_tol, double rel_tol) {
    const double tol = abs_tol + rel_tol * std::abs(ref);
    if (!(std::abs(ref - now) <= tol)) add(what, num(ref), num(now), "±" + num(tol));
  }
  const std::string& report() const { return report_; }

 private:
  static std::string num(double v) {
    std::ostringstream s;
    s << std::setprecision(12) << v;
    return s.str();
  }
  void add(const std::string& what, const std::string& ref, const std::string& now,
           const std::string& tol) {
    report_ += "  " + what + ": reference " + ref + ", now " + now + " (tolerance " + tol + ")\n";
  }
  std::string report_;
};

}  // namespace dwplan::regression
