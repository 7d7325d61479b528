#pragma once
// Matrix Market (coordinate, real, general) I/O for sparse matrices such as the chain's P.
// Values are written with 17 significant digits, so a write/read round trip is exact.
#include <Eigen/SparseCore>

#include <iosfwd>
#include <string>

namespace dwplan {

using SparseRowMatrix = Eigen::SparseMatrix<double, Eigen::RowMajor>;

/// Writes `matrix` (1-based indices, row by row).
void write_matrix_market(const SparseRowMatrix& matrix, std::ostream& out);

/// Reads a coordinate real general (or symmetric) Matrix Market stream; `source` names it in
/// errors, which give the line number and the offending text (bad header, index out of range,
/// non-finite value, wrong entry count). Repeated entries are summed (a non-finite sum is an
/// error); a symmetric matrix must be square with its entries in the lower triangle. Sizes are
/// bounded before anything is allocated: at most 2^31 − 2 rows and columns (Eigen's int
/// indices), and at most entries + 2^24 of them, so that a short file cannot demand gigabytes.
SparseRowMatrix read_matrix_market(std::istream& in, const std::string& source);

/// Reads the file at `path` (InputError if it cannot be opened).
SparseRowMatrix read_matrix_market_file(const std::string& path);

}  // namespace dwplan
