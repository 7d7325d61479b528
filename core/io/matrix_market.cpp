#include "dwplan/io/matrix_market.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <fstream>
#include <istream>
#include <limits>
#include <ostream>
#include <sstream>
#include <vector>

#include "dwplan/error.hpp"

namespace dwplan {
namespace {

/// Rows or columns beyond the entry count that a file may declare (empty ones: 4 bytes each).
constexpr long kMaxEmptyDim = 1L << 24;

std::string lowercase(std::string text) {
  std::transform(text.begin(), text.end(), text.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return text;
}

}  // namespace

void write_matrix_market(const SparseRowMatrix& matrix, std::ostream& out) {
  out << "%%MatrixMarket matrix coordinate real general\n";
  out << matrix.rows() << ' ' << matrix.cols() << ' ' << matrix.nonZeros() << '\n';
  char buffer[64];
  for (Eigen::Index r = 0; r < matrix.outerSize(); ++r) {
    for (SparseRowMatrix::InnerIterator it(matrix, r); it; ++it) {
      const auto result =
          std::to_chars(buffer, buffer + sizeof buffer, it.value(), std::chars_format::general, 17);
      out << (r + 1) << ' ' << (it.col() + 1) << ' ';
      out.write(buffer, result.ptr - buffer);
      out << '\n';
    }
  }
}

SparseRowMatrix read_matrix_market(std::istream& in, const std::string& source) {
  std::string line;
  long line_number = 0;
  DWPLAN_REQUIRE(std::getline(in, line), source << ": empty file, expected a Matrix Market header");
  ++line_number;
  std::istringstream header(lowercase(line));
  std::string banner, object, format, field, symmetry;
  header >> banner >> object >> format >> field >> symmetry;
  DWPLAN_REQUIRE(banner == "%%matrixmarket" && object == "matrix" && format == "coordinate" &&
                     (field == "real" || field == "double" || field == "integer") &&
                     (symmetry == "general" || symmetry == "symmetric"),
                 source << ":1: unsupported Matrix Market header '" << line
                        << "' (need 'matrix coordinate real general|symmetric')");
  const bool symmetric = symmetry == "symmetric";

  long rows = -1, cols = -1, entries = -1;
  while (std::getline(in, line)) {
    ++line_number;
    if (line.empty() || line[0] == '%') continue;
    std::istringstream size_line(line);
    DWPLAN_REQUIRE(size_line >> rows >> cols >> entries && rows >= 0 && cols >= 0 && entries >= 0,
                   source << ":" << line_number << ": bad size line '" << line << "'");
    // Eigen stores indices as int (and rows + 1 offsets): the largest size it can hold.
    constexpr long kMaxDim = std::numeric_limits<int>::max() - 1;
    DWPLAN_REQUIRE(rows <= kMaxDim && cols <= kMaxDim,
                   source << ":" << line_number << ": size " << rows << " x " << cols
                          << " exceeds the limit of " << kMaxDim << " rows and columns");
    DWPLAN_REQUIRE(static_cast<double>(entries) <= static_cast<double>(rows) * cols,
                   source << ":" << line_number << ": " << entries << " entries do not fit in "
                          << rows << " x " << cols);
    // Every row and column costs memory even when empty: bound the empty ones, so that a short
    // file cannot demand gigabytes (a chain's P has an entry in every row).
    DWPLAN_REQUIRE(rows <= entries + kMaxEmptyDim && cols <= entries + kMaxEmptyDim,
                   source << ":" << line_number << ": size " << rows << " x " << cols << " with "
                          << entries << " entries: at most entries + " << kMaxEmptyDim
                          << " rows and columns are accepted");
    DWPLAN_REQUIRE(!symmetric || rows == cols, source << ":" << line_number
                                                      << ": a symmetric matrix must be square, got "
                                                      << rows << " x " << cols);
    break;
  }
  DWPLAN_REQUIRE(rows >= 0, source << ": missing size line");

  std::vector<Eigen::Triplet<double>> triplets;
  // Grows with the entries actually read, not with the count the size line claims.
  triplets.reserve(static_cast<std::size_t>(std::min(entries, 1L << 16)));
  long read = 0;
  while (read < entries && std::getline(in, line)) {
    ++line_number;
    if (line.empty() || line[0] == '%') continue;
    std::istringstream entry(line);
    long r = 0, c = 0;
    double value = 0;
    DWPLAN_REQUIRE(entry >> r >> c >> value,
                   source << ":" << line_number << ": bad entry '" << line << "'");
    DWPLAN_REQUIRE(r >= 1 && r <= rows && c >= 1 && c <= cols,
                   source << ":" << line_number << ": index (" << r << ", " << c << ") outside "
                          << rows << " x " << cols);
    DWPLAN_REQUIRE(std::isfinite(value),
                   source << ":" << line_number << ": non-finite value '" << line << "'");
    DWPLAN_REQUIRE(!symmetric || r >= c, source << ":" << line_number << ": entry (" << r << ", "
                                                << c
                                                << ") above the diagonal of a symmetric matrix "
                                                   "(only the lower triangle is stored)");
    triplets.emplace_back(r - 1, c - 1, value);
    if (symmetric && r != c) triplets.emplace_back(c - 1, r - 1, value);
    ++read;
  }
  DWPLAN_REQUIRE(read == entries, source << ": expected " << entries << " entries, found " << read
                                         << " (truncated file?)");
  SparseRowMatrix matrix(rows, cols);
  matrix.setFromTriplets(triplets.begin(), triplets.end());  // sums repeated entries
  matrix.makeCompressed();
  for (Eigen::Index r = 0; r < matrix.outerSize(); ++r) {
    for (SparseRowMatrix::InnerIterator it(matrix, r); it; ++it) {
      DWPLAN_REQUIRE(std::isfinite(it.value()), source << ": the repeated entries at (" << r + 1
                                                       << ", " << it.col() + 1
                                                       << ") sum to a non-finite value");
    }
  }
  return matrix;
}

SparseRowMatrix read_matrix_market_file(const std::string& path) {
  std::ifstream in(path);
  DWPLAN_REQUIRE(in.good(), "cannot open Matrix Market file '" << path << "'");
  return read_matrix_market(in, path);
}

}  // namespace dwplan
