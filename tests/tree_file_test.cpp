// The tree file, version 3 (dwplan/tree/tree_io.hpp) with the localized tree (issue 13): an exact
// round trip of every matrix, the anchors, the wavelet indices, the options and the summary of
// the depth-1 fractal chain's tree; the basis kind (tree_file_basis, the wrong kind refused by
// name); truncated, corrupted and structurally malformed files; another chain's fingerprint; and
// old versions refused with "rebuild". The orthonormal payload's own tests: tree_test.cpp.
#include <gtest/gtest.h>

#include <Eigen/SparseCore>

#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <iterator>
#include <string>
#include <vector>

#include "dwplan/chain/dynamics.hpp"
#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/error.hpp"
#include "dwplan/tree/diffusion_wavelet_tree.hpp"
#include "dwplan/tree/localized_tree.hpp"
#include "dwplan/tree/tree_io.hpp"
#include "dwplan/world/fractal_world.hpp"

namespace dwplan {
namespace {

// The depth-1 fractal chain (5 rooms, 500 states) and its localized tree, built once.
struct Depth1 {
  FractalWorld world = make_fractal_world([] {
    FractalOptions fo;
    fo.depth = 1;
    return fo;
  }());
  MarkovChain chain =
      build_markov_chain(world.states, SingleIntegrator(2, 1.0), &world.world, ChainOptions{});
  Eigen::MatrixXd coords = world.states;  // column-major, as the trees take them
  LocalizedTree tree = LocalizedTree::build(chain.P, LocalizedTreeOptions{}, &coords);
};

const Depth1& depth1() {
  static const Depth1 d;
  return d;
}

/// Bitwise equality of two sparse matrices: sizes, pattern and values (compressed form).
bool identical(const SparseMatrixD& a_in, const SparseMatrixD& b_in) {
  SparseMatrixD a = a_in, b = b_in;
  a.makeCompressed();
  b.makeCompressed();
  if (a.rows() != b.rows() || a.cols() != b.cols() || a.nonZeros() != b.nonZeros()) return false;
  const auto nnz = static_cast<std::size_t>(a.nonZeros());
  if (std::memcmp(a.outerIndexPtr(), b.outerIndexPtr(), sizeof(int) * (a.cols() + 1)) != 0)
    return false;
  if (nnz == 0) return true;  // an empty matrix may hold null arrays: memcmp must not see them
  return std::memcmp(a.innerIndexPtr(), b.innerIndexPtr(), sizeof(int) * nnz) == 0 &&
         std::memcmp(a.valuePtr(), b.valuePtr(), sizeof(double) * nnz) == 0;
}

void expect_same_level_summary(const LocalizedLevelSummary& a, const LocalizedLevelSummary& b) {
  EXPECT_EQ(a.level, b.level);
  EXPECT_EQ(a.dim, b.dim);
  EXPECT_EQ(a.next_dim, b.next_dim);
  EXPECT_EQ(a.wavelet_dim, b.wavelet_dim);
  EXPECT_EQ(a.nnz_basis_change, b.nnz_basis_change);
  EXPECT_EQ(a.nnz_interpolation, b.nnz_interpolation);
  EXPECT_EQ(a.nnz_operator, b.nnz_operator);
  EXPECT_EQ(a.nnz_gram, b.nnz_gram);
  EXPECT_EQ(a.nnz_scaling, b.nnz_scaling);
  EXPECT_EQ(a.tolerance, b.tolerance);
  EXPECT_EQ(a.span_precision, b.span_precision);
  EXPECT_EQ(a.identity_basis, b.identity_basis);
  EXPECT_EQ(a.gram_condition, b.gram_condition);
  EXPECT_EQ(a.gram_condition_dense, b.gram_condition_dense);
  EXPECT_EQ(a.support_median, b.support_median);
  EXPECT_EQ(a.support_p95, b.support_p95);
  EXPECT_EQ(a.leaf_blocks, b.leaf_blocks);
  EXPECT_EQ(a.final_blocks, b.final_blocks);
  EXPECT_EQ(a.id_seconds, b.id_seconds);
  EXPECT_EQ(a.product_seconds, b.product_seconds);
  EXPECT_EQ(a.check_seconds, b.check_seconds);
  EXPECT_EQ(a.seconds, b.seconds);
  EXPECT_EQ(a.peak_rss_mib, b.peak_rss_mib);
}

void expect_same_options(const LocalizedTreeOptions& a, const LocalizedTreeOptions& b) {
  EXPECT_EQ(a.precision, b.precision);
  EXPECT_EQ(a.max_levels, b.max_levels);
  EXPECT_EQ(a.stop_dim, b.stop_dim);
  EXPECT_EQ(a.operator_drop, b.operator_drop);
  EXPECT_EQ(a.basis_drop, b.basis_drop);
  EXPECT_EQ(a.identity_ratio, b.identity_ratio);
  EXPECT_EQ(a.leaf_size, b.leaf_size);
  EXPECT_EQ(a.merge_candidates, b.merge_candidates);
  EXPECT_EQ(a.max_stalled_levels, b.max_stalled_levels);
  EXPECT_EQ(a.precision_probes, b.precision_probes);
  EXPECT_EQ(a.dense_condition_max, b.dense_condition_max);
  EXPECT_EQ(a.threads, b.threads);
}

// The header's layout (tree_io.hpp): magic 8, version 4, size 8, fingerprint 8, checksum 8.
constexpr std::size_t kVersionOffset = 8;
constexpr std::size_t kChecksumOffset = 28;
constexpr std::size_t kHeaderSize = 36;

std::uint64_t fnv1a(const char* p, std::size_t n) {
  std::uint64_t h = 1469598103934665603ull;
  for (std::size_t i = 0; i < n; ++i) {
    h ^= static_cast<unsigned char>(p[i]);
    h *= 1099511628211ull;
  }
  return h;
}

class LocalizedTreeFile : public ::testing::Test {
 protected:
  void SetUp() override {
    path_ = std::string(DWPLAN_BINARY_DIR) + "/tree_file_test_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name() + ".dwt";
    save_tree(depth1().tree, path_);
  }
  void TearDown() override { std::remove(path_.c_str()); }
  std::string read_all() const {
    std::ifstream in(path_, std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  }
  void write_all(const std::string& bytes) const {
    std::ofstream out(path_, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  }
  /// Rewrites the payload's checksum so that a crafted change passes the corruption check.
  static void reseal(std::string& bytes) {
    const std::uint64_t h = fnv1a(bytes.data() + kHeaderSize, bytes.size() - kHeaderSize);
    std::memcpy(&bytes[kChecksumOffset], &h, sizeof(h));
  }
  static void expect_error_containing(const std::function<void()>& f,
                                      const std::vector<std::string>& parts) {
    try {
      f();
      ADD_FAILURE() << "expected an InputError";
    } catch (const InputError& e) {
      for (const std::string& part : parts)
        EXPECT_NE(std::string(e.what()).find(part), std::string::npos)
            << "'" << part << "' not in: " << e.what();
    }
  }
  std::string path_;
};

TEST_F(LocalizedTreeFile, RoundTripIsExact) {
  const LocalizedTree& a = depth1().tree;
  ASSERT_GE(a.levels(), 2);
  EXPECT_EQ(a.chain_fingerprint(), chain_fingerprint(depth1().chain.P));
  EXPECT_EQ(tree_file_basis(path_), TreeBasis::localized);
  const LocalizedTree b = load_localized_tree_for(path_, depth1().chain.P);
  EXPECT_EQ(b.chain_fingerprint(), a.chain_fingerprint());
  ASSERT_EQ(b.levels(), a.levels());
  for (int j = 0; j <= a.levels(); ++j) {
    SCOPED_TRACE("level " + std::to_string(j));
    EXPECT_EQ(b.dim(j), a.dim(j));
    EXPECT_EQ(b.anchors(j), a.anchors(j));
    EXPECT_TRUE(identical(b.operator_at(j), a.operator_at(j)));
    EXPECT_TRUE(identical(b.gram(j), a.gram(j)));
    EXPECT_TRUE(identical(b.scaling_functions(j), a.scaling_functions(j)));
    if (j < a.levels()) {
      EXPECT_TRUE(identical(b.basis_change(j), a.basis_change(j)));
      EXPECT_TRUE(identical(b.interpolation(j), a.interpolation(j)));
      EXPECT_EQ(b.wavelet_indices(j), a.wavelet_indices(j));
      EXPECT_TRUE(identical(b.wavelet_functions(j), a.wavelet_functions(j)));
    }
  }
  expect_same_options(b.options(), a.options());
  const LocalizedTreeSummary& s = a.summary();
  const LocalizedTreeSummary& t = b.summary();
  EXPECT_EQ(t.stop_reason, s.stop_reason);
  EXPECT_EQ(t.threads, s.threads);
  EXPECT_EQ(t.precision, s.precision);
  EXPECT_EQ(t.operator_drop, s.operator_drop);
  EXPECT_EQ(t.basis_drop, s.basis_drop);
  EXPECT_EQ(t.max_span_precision, s.max_span_precision);
  EXPECT_EQ(t.max_gram_condition, s.max_gram_condition);
  EXPECT_EQ(t.seconds, s.seconds);
  ASSERT_EQ(t.levels.size(), s.levels.size());
  for (std::size_t j = 0; j < s.levels.size(); ++j) {
    SCOPED_TRACE("summary level " + std::to_string(j));
    expect_same_level_summary(t.levels[j], s.levels[j]);
  }
  // Saving the loaded tree gives the same bytes.
  const std::string bytes = read_all();
  save_tree(b, path_);
  EXPECT_EQ(read_all(), bytes);
}

TEST_F(LocalizedTreeFile, WrongKindIsRefusedByName) {
  // A localized file read as the orthonormal tree ...
  expect_error_containing([&] { load_tree_for(path_, depth1().chain.P); },
                          {path_, "holds a localized tree", "dwplan tree --basis orthonormal"});
  // ... and an orthonormal file read as the localized one.
  TreeOptions o;
  o.max_levels = 2;
  const DiffusionWaveletTree ortho =
      DiffusionWaveletTree::build(depth1().chain.P, o, &depth1().coords);
  save_tree(ortho, path_);
  EXPECT_EQ(tree_file_basis(path_), TreeBasis::orthonormal);
  expect_error_containing([&] { load_localized_tree_for(path_, depth1().chain.P); },
                          {path_, "holds an orthonormal tree", "dwplan tree --basis localized"});
  EXPECT_EQ(load_tree_for(path_, depth1().chain.P).levels(), ortho.levels());
}

TEST_F(LocalizedTreeFile, TruncatedFileIsAnError) {
  const std::string bytes = read_all();
  write_all(bytes.substr(0, bytes.size() / 2));
  expect_error_containing([&] { load_localized_tree(path_); }, {path_, "truncated"});
  write_all(bytes.substr(0, 10));
  expect_error_containing([&] { load_localized_tree(path_); }, {path_, "truncated"});
  expect_error_containing([&] { tree_file_basis(path_); }, {path_, "truncated"});
  write_all(bytes.substr(0, kHeaderSize));
  expect_error_containing([&] { tree_file_basis(path_); }, {path_, "truncated"});
}

TEST_F(LocalizedTreeFile, CorruptedFileIsAnError) {
  std::string bytes = read_all();
  bytes[bytes.size() / 2] ^= 0x5a;
  write_all(bytes);
  expect_error_containing([&] { load_localized_tree(path_); }, {path_, "corrupted"});
}

TEST_F(LocalizedTreeFile, MalformedPayloadWithAValidChecksumIsAnError) {
  const std::string bytes = read_all();
  // An unknown basis kind.
  std::string bad = bytes;
  bad[kHeaderSize] = 7;
  reseal(bad);
  write_all(bad);
  expect_error_containing([&] { load_localized_tree(path_); }, {path_, "unknown basis kind"});
  expect_error_containing([&] { tree_file_basis(path_); }, {path_, "unknown basis kind"});
  // The payload cut short (the header's size and checksum updated to match).
  bad = bytes.substr(0, bytes.size() - 100);
  const std::uint64_t size = bad.size() - kHeaderSize;
  std::memcpy(&bad[12], &size, sizeof(size));
  reseal(bad);
  write_all(bad);
  expect_error_containing([&] { load_localized_tree(path_); }, {path_, "malformed"});
}

TEST_F(LocalizedTreeFile, AnotherChainIsRefused) {
  TransitionMatrix other = depth1().chain.P;
  other.coeffRef(0, 0) += 1e-9;  // one bit of one entry is another chain
  expect_error_containing([&] { load_localized_tree_for(path_, other); },
                          {path_, "different chain", "fingerprint"});
  expect_error_containing([&] { load_localized_tree(path_, chain_fingerprint(other)); },
                          {"different chain"});
  EXPECT_EQ(load_localized_tree(path_).levels(), depth1().tree.levels());  // 0: no expectation
}

TEST_F(LocalizedTreeFile, OldVersionsAndMissingFilesAreRefused) {
  const std::string bytes = read_all();
  for (std::uint32_t version : {1u, 2u}) {
    SCOPED_TRACE("version " + std::to_string(version));
    std::string old = bytes;
    std::memcpy(&old[kVersionOffset], &version, sizeof(version));
    write_all(old);
    expect_error_containing([&] { load_localized_tree(path_); },
                            {path_, "version " + std::to_string(version), "rebuild"});
    expect_error_containing([&] { load_tree(path_); }, {path_, "rebuild"});
    expect_error_containing([&] { tree_file_basis(path_); }, {path_, "rebuild"});
  }
  std::string bad = bytes;
  bad[0] = 'X';
  write_all(bad);
  expect_error_containing([&] { tree_file_basis(path_); }, {path_, "bad magic"});
  expect_error_containing([&] { load_localized_tree(path_ + ".missing"); }, {"cannot open"});
  expect_error_containing([&] { tree_file_basis(path_ + ".missing"); }, {"cannot open"});
}

TEST(TreeBasisNames, RoundTripAndRefuseOthers) {
  EXPECT_EQ(parse_tree_basis(to_string(TreeBasis::localized)), TreeBasis::localized);
  EXPECT_EQ(parse_tree_basis(to_string(TreeBasis::orthonormal)), TreeBasis::orthonormal);
  try {
    parse_tree_basis("orthogonal");
    ADD_FAILURE() << "expected an InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("orthogonal"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("localized, orthonormal"), std::string::npos);
  }
}

}  // namespace
}  // namespace dwplan
