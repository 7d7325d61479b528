#pragma once
// A benchmark's rows (JSON objects, one per measured figure set) written to a file for the
// closing notes: JSON (an array of rows), or CSV when the path ends in ".csv" — the union of the
// rows' keys as columns in order of first appearance, strings quoted (with " turned into '),
// missing and non-finite figures empty. JSON writes non-finite numbers as null.
#include <algorithm>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "dwplan/error.hpp"

namespace dwplan::bench {

inline void write_rows(const nlohmann::json& rows, const std::string& path) {
  DWPLAN_REQUIRE(rows.is_array(), "write_rows: rows must be a JSON array");
  std::ofstream out(path);
  DWPLAN_REQUIRE(out.good(), "write_rows: cannot open '" << path << "' for writing");
  const bool csv = path.size() >= 4 && path.substr(path.size() - 4) == ".csv";
  if (!csv) {
    out << rows.dump(1) << "\n";
    return;
  }
  std::vector<std::string> keys;
  for (const nlohmann::json& row : rows)
    for (auto it = row.begin(); it != row.end(); ++it)
      if (std::find(keys.begin(), keys.end(), it.key()) == keys.end()) keys.push_back(it.key());
  for (std::size_t c = 0; c < keys.size(); ++c) out << (c ? "," : "") << keys[c];
  out << "\n";
  for (const nlohmann::json& row : rows) {
    for (std::size_t c = 0; c < keys.size(); ++c) {
      if (c) out << ",";
      if (!row.contains(keys[c])) continue;
      const nlohmann::json& v = row[keys[c]];
      if (v.is_string()) {
        std::string s = v.get<std::string>();
        std::replace(s.begin(), s.end(), '"', '\'');
        out << '"' << s << '"';
      } else if (!(v.is_number_float() && !std::isfinite(v.get<double>()))) {
        out << v.dump();
      }
    }
    out << "\n";
  }
}

}  // namespace dwplan::bench
