// Fuzz target: the Matrix Market reader (read_matrix_market, core/io/matrix_market.cpp). An
// accepted matrix must hold only finite values and round-trip exactly through
// write_matrix_market (17 significant digits, matrix_market.hpp).
#include <cmath>
#include <sstream>
#include <string>

#include "dwplan/error.hpp"
#include "dwplan/io/matrix_market.hpp"
#include "fuzz_target.hpp"

namespace dwplan::fuzz {

bool parse_input(const std::uint8_t* data, std::size_t size) {
  std::istringstream in(std::string(reinterpret_cast<const char*>(data), size));
  SparseRowMatrix A;
  try {
    A = read_matrix_market(in, "fuzz.mtx");
  } catch (const InputError&) {
    return false;
  }
  for (Eigen::Index k = 0; k < A.nonZeros(); ++k)
    check(std::isfinite(A.valuePtr()[k]), "every stored value is finite");
  std::stringstream text;
  write_matrix_market(A, text);
  const SparseRowMatrix B = read_matrix_market(text, "fuzz.mtx (written)");
  check(B.rows() == A.rows() && B.cols() == A.cols() && B.nonZeros() == A.nonZeros() &&
            (B.nonZeros() == 0 || SparseRowMatrix(B - A).norm() == 0.0),
        "write/read round trip");
  return true;
}

}  // namespace dwplan::fuzz
