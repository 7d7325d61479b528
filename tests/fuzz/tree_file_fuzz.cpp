// Fuzz target: the tree file loaders (load_tree, load_localized_tree, tree_file_basis;
// core/tree/tree_io.cpp, localized_tree_io.cpp). The input is a whole tree file. Before loading,
// the header's payload size and FNV-1a checksum are rewritten to match the bytes, so that mutated
// payloads reach the payload parser instead of stopping at the checksum (which
// tree_file_test.cpp covers). A loaded tree must then answer every accessor at every level
// without going out of bounds, as localized_tree_io.cpp promises for crafted files.
#include <cmath>
#include <cstring>
#include <string>

#include "dwplan/error.hpp"
#include "dwplan/tree/diffusion_wavelet_tree.hpp"
#include "dwplan/tree/localized_tree.hpp"
#include "dwplan/tree/tree_io.hpp"
#include "fuzz_target.hpp"
#include "tree_file_codec.hpp"

namespace dwplan::fuzz {
namespace {

constexpr std::size_t kHeaderSize = 36;  // magic, version, size, fingerprint, checksum

// Reads every stored value; a loaded tree holds only finite numbers (the planners divide by and
// exponentiate them, so a NaN here would reach a written plan).
void touch(const SparseMatrixD& M) {
  for (Eigen::Index k = 0; k < M.nonZeros(); ++k)
    check(std::isfinite(M.valuePtr()[k]), "a loaded tree holds only finite values");
}

void exercise(const DiffusionWaveletTree& t) {
  for (int j = 0; j <= t.levels(); ++j) {
    check(t.operator_at(j).rows() == t.dim(j), "|X_j| = rows of T_j");
    touch(t.operator_at(j));
    touch(t.scaling_functions(j));
    if (j < t.levels()) {
      touch(t.basis_change(j));
      touch(t.wavelets(j));
      touch(t.wavelet_functions(j));
      check(static_cast<std::int64_t>(t.pivots(j).size()) == t.dim(j + 1), "one pivot per basis");
    }
  }
}

void exercise(const LocalizedTree& t) {
  for (int j = 0; j <= t.levels(); ++j) {
    check(static_cast<std::int64_t>(t.anchors(j).size()) == t.dim(j), "one anchor per function");
    touch(t.operator_at(j));
    touch(t.gram(j));
    touch(t.scaling_functions(j));
    if (j < t.levels()) {
      touch(t.basis_change(j));
      touch(t.interpolation(j));
      touch(t.wavelet_functions(j));
      check(static_cast<std::int64_t>(t.wavelet_indices(j).size()) == t.dim(j) - t.dim(j + 1),
            "|W_j| = |X_j| - |X_{j+1}|");
    }
  }
}

}  // namespace

bool parse_input(const std::uint8_t* data, std::size_t size) {
  std::string bytes(reinterpret_cast<const char*>(data), size);
  if (bytes.size() >= kHeaderSize) {
    const std::uint64_t payload = bytes.size() - kHeaderSize;
    const std::uint64_t checksum = detail::fnv1a(bytes.data() + kHeaderSize, payload);
    std::memcpy(&bytes[12], &payload, 8);
    std::memcpy(&bytes[28], &checksum, 8);
  }
  const std::string& path =
      write_input_file(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size(), ".tree");
  // Only the loaders may refuse; an accessor's InputError on a loaded tree is a finding.
  TreeBasis basis;
  DiffusionWaveletTree orthonormal;
  LocalizedTree localized;
  try {
    basis = tree_file_basis(path);
    if (basis == TreeBasis::orthonormal) {
      orthonormal = load_tree(path);
    } else {
      localized = load_localized_tree(path);
    }
  } catch (const InputError&) {
    return false;
  }
  if (basis == TreeBasis::orthonormal) {
    exercise(orthonormal);
  } else {
    exercise(localized);
  }
  return true;
}

}  // namespace dwplan::fuzz
