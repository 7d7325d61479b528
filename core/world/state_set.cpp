// State sets: regular grids, reading and writing state files.
#include "dwplan/world/state_set.hpp"

#include <charconv>
#include <cmath>
#include <fstream>
#include <limits>
#include <ostream>
#include <sstream>
#include <string_view>

#include "dwplan/error.hpp"

namespace dwplan {

StateSet grid_states(const Eigen::VectorXd& lo, const Eigen::VectorXd& hi,
                     const std::vector<int>& counts) {
  const Eigen::Index d = lo.size();
  DWPLAN_REQUIRE(d >= 1 && d <= kMaxStateDim,
                 "grid_states: dimension " << d << " must be in 1…" << kMaxStateDim);
  DWPLAN_REQUIRE(hi.size() == d && static_cast<Eigen::Index>(counts.size()) == d,
                 "grid_states: lo has " << d << " values, hi has " << hi.size()
                                        << " and counts has " << counts.size()
                                        << "; they must agree");
  double total = 1.0;
  for (Eigen::Index i = 0; i < d; ++i) {
    DWPLAN_REQUIRE(std::isfinite(lo[i]) && std::isfinite(hi[i]) && lo[i] <= hi[i],
                   "grid_states: axis " << i << ": need finite lo ≤ hi, got lo = " << lo[i]
                                        << ", hi = " << hi[i]);
    DWPLAN_REQUIRE(counts[i] >= 1,
                   "grid_states: counts[" << i << "] = " << counts[i] << " must be ≥ 1");
    total *= counts[i];
  }
  constexpr double kMaxEntries = double(std::numeric_limits<int>::max());
  DWPLAN_REQUIRE(total * double(d) <= kMaxEntries,
                 "grid_states: " << total << " points of dimension " << d
                                 << " exceed the limit of 2^31 − 1 values");
  const Eigen::Index n = static_cast<Eigen::Index>(total);
  StateSet states(n, d);
  // Axis values: endpoints exact, a single point at the centre.
  std::vector<std::vector<double>> axis(d);
  for (Eigen::Index i = 0; i < d; ++i) {
    const int m = counts[i];
    axis[i].resize(m);
    if (m == 1) {
      axis[i][0] = 0.5 * (lo[i] + hi[i]);
      continue;
    }
    for (int k = 0; k < m; ++k) {
      axis[i][k] = k == m - 1 ? hi[i] : lo[i] + (hi[i] - lo[i]) * (double(k) / double(m - 1));
    }
  }
  std::vector<int> idx(d, 0);
  for (Eigen::Index row = 0; row < n; ++row) {
    for (Eigen::Index i = 0; i < d; ++i) states(row, i) = axis[i][idx[i]];
    for (Eigen::Index i = d - 1; i >= 0; --i) {  // the last axis varies fastest
      if (++idx[i] < counts[i]) break;
      idx[i] = 0;
    }
  }
  return states;
}

namespace {

bool is_space(char ch) { return ch == ' ' || ch == '\t' || ch == '\r' || ch == '\f' || ch == '\v'; }

}  // namespace

StateSet read_states(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  DWPLAN_REQUIRE(in.good(), path << ": cannot open the state file");
  std::vector<double> values;
  Eigen::Index dim = 0;
  std::int64_t rows = 0;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    std::size_t pos = 0;
    const std::size_t len = line.size();
    while (pos < len && is_space(line[pos])) ++pos;
    if (pos == len || line[pos] == '#') continue;  // blank or comment line
    Eigen::Index count = 0;
    bool expect_value = true;  // after the line start or a comma
    bool after_comma = false;
    std::size_t comma_col = 0;
    while (true) {
      while (pos < len && is_space(line[pos])) ++pos;
      if (pos == len) break;
      const std::size_t col = pos + 1;
      if (line[pos] == ',') {
        DWPLAN_REQUIRE(!expect_value,
                       path << ":" << line_no << ":" << col << ": empty value before ','");
        expect_value = true;
        after_comma = true;
        comma_col = col;
        ++pos;
        continue;
      }
      std::size_t end = pos;
      while (end < len && !is_space(line[end]) && line[end] != ',') ++end;
      const std::string_view token(line.data() + pos, end - pos);
      std::string_view digits = token;
      const bool plus = digits[0] == '+';
      if (plus) digits.remove_prefix(1);
      double value = 0.0;
      const auto result = std::from_chars(digits.data(), digits.data() + digits.size(), value);
      const bool whole = !digits.empty() && result.ptr == digits.data() + digits.size() &&
                         !(plus && (digits[0] == '-' || digits[0] == '+'));
      DWPLAN_REQUIRE(!(whole && result.ec == std::errc::result_out_of_range),
                     path << ":" << line_no << ":" << col << ": value '" << token
                          << "' is out of the range of double");
      DWPLAN_REQUIRE(whole && result.ec == std::errc(),
                     path << ":" << line_no << ":" << col << ": '" << token << "' is not a number");
      DWPLAN_REQUIRE(std::isfinite(value), path << ":" << line_no << ":" << col << ": value '"
                                                << token << "' is not finite (NaN or Inf)");
      values.push_back(value);
      ++count;
      DWPLAN_REQUIRE(count <= kMaxStateDim || dim > 0,
                     path << ":" << line_no << ":" << col << ": more than " << kMaxStateDim
                          << " values per state (the dimension must be at most " << kMaxStateDim
                          << ")");
      DWPLAN_REQUIRE(dim == 0 || count <= dim, path << ":" << line_no << ":" << col
                                                    << ": wrong number of columns: value " << count
                                                    << " on a line, but the first state has " << dim
                                                    << " values (the dimension)");
      expect_value = false;
      after_comma = false;
      pos = end;
    }
    DWPLAN_REQUIRE(!after_comma,
                   path << ":" << line_no << ":" << comma_col << ": trailing ',' without a value");
    if (dim == 0) {
      dim = count;
    } else {
      DWPLAN_REQUIRE(count == dim, path << ":" << line_no << ":" << len + 1
                                        << ": wrong number of columns: the line ends after "
                                        << count << " values, but the first state has " << dim
                                        << " values (the dimension)");
    }
    ++rows;
  }
  DWPLAN_REQUIRE(!in.bad(), path << ": read error after line " << line_no);
  DWPLAN_REQUIRE(rows > 0, path << ": no states (the file is empty or holds only comments)");
  StateSet states(rows, dim);
  for (std::int64_t n = 0; n < rows; ++n) {
    for (Eigen::Index i = 0; i < dim; ++i) states(n, i) = values[n * dim + i];
  }
  return states;
}

void write_states_csv(const StateSet& states, std::ostream& out) {
  // Shortest decimal that parses back to the same double (std::to_chars guarantees it).
  char buffer[64];
  std::string line;
  for (Eigen::Index n = 0; n < states.rows(); ++n) {
    line.clear();
    for (Eigen::Index i = 0; i < states.cols(); ++i) {
      if (i) line += ',';
      const auto result = std::to_chars(buffer, buffer + sizeof(buffer), states(n, i));
      DWPLAN_DEMAND(result.ec == std::errc(), "to_chars failed");
      line.append(buffer, result.ptr);
    }
    line += '\n';
    out << line;
  }
  DWPLAN_REQUIRE(out.good(), "write_states_csv: the output stream failed");
}

}  // namespace dwplan
