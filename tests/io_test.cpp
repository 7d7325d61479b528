#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "dwplan/error.hpp"
#include "dwplan/io/atomic_output.hpp"
#include "dwplan/io/matrix_market.hpp"

namespace fs = std::filesystem;
using dwplan::InputError;
using dwplan::SparseRowMatrix;

namespace {

fs::path fresh_dir(const std::string& name) {
  const fs::path dir = fs::path(DWPLAN_BINARY_DIR) / "io_test_work" / name;
  fs::remove_all(dir);
  return dir;
}

std::string read_all(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

std::string error_of(const std::function<void()>& action) {
  try {
    action();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(OutputDirectory, WritesCompleteFileAndLeavesNoTemporary) {
  const fs::path dir = fresh_dir("complete");
  dwplan::OutputDirectory out(dir.string());
  out.write_text("a.txt", "hello\n");
  EXPECT_EQ(read_all(dir / "a.txt"), "hello\n");
  int entries = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++entries;
  EXPECT_EQ(entries, 1);
}

TEST(OutputDirectory, FailingWriterLeavesNeitherFileNorTemporary) {
  const fs::path dir = fresh_dir("failing");
  dwplan::OutputDirectory out(dir.string());
  EXPECT_THROW(out.write("half.txt",
                         [](std::ostream& stream) {
                           stream << "partial";
                           throw std::runtime_error("writer failed midway");
                         }),
               std::runtime_error);
  EXPECT_FALSE(fs::exists(dir / "half.txt"));
  EXPECT_TRUE(fs::is_empty(dir));
}

TEST(OutputDirectory, FailedRewriteKeepsThePreviousFile) {
  const fs::path dir = fresh_dir("rewrite");
  dwplan::OutputDirectory out(dir.string());
  out.write_text("v.txt", "old");
  EXPECT_THROW(out.write("v.txt", [](std::ostream&) { throw std::runtime_error("boom"); }),
               std::runtime_error);
  EXPECT_EQ(read_all(dir / "v.txt"), "old");
}

TEST(OutputDirectory, PathThatIsAFileIsAnError) {
  const fs::path dir = fresh_dir("file_not_dir");
  fs::create_directories(dir);
  std::ofstream(dir / "plain") << "x";
  const std::string message = error_of([&] { dwplan::OutputDirectory((dir / "plain").string()); });
  EXPECT_NE(message.find("not a directory"), std::string::npos) << message;
}

TEST(MatrixMarket, RoundTripIsExact) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> value(-1, 1);
  std::vector<Eigen::Triplet<double>> triplets;
  for (int k = 0; k < 400; ++k) {
    triplets.emplace_back(static_cast<int>(rng() % 37), static_cast<int>(rng() % 23),
                          value(rng) * std::pow(10.0, static_cast<int>(rng() % 20) - 10));
  }
  SparseRowMatrix a(37, 23);
  a.setFromTriplets(triplets.begin(), triplets.end());
  std::stringstream stream;
  dwplan::write_matrix_market(a, stream);
  const SparseRowMatrix b = dwplan::read_matrix_market(stream, "roundtrip");
  ASSERT_EQ(a.rows(), b.rows());
  ASSERT_EQ(a.cols(), b.cols());
  ASSERT_EQ(a.nonZeros(), b.nonZeros());
  EXPECT_EQ((a - b).cwiseAbs().sum(), 0.0);  // bit-exact: 17 significant digits
}

TEST(MatrixMarket, ErrorsNameTheLineAndProblem) {
  auto read = [](const std::string& text) {
    return error_of([&] {
      std::istringstream in(text);
      dwplan::read_matrix_market(in, "m.mtx");
    });
  };
  EXPECT_NE(read("%%MatrixMarket matrix array real general\n2 2\n").find("m.mtx:1"),
            std::string::npos);
  EXPECT_NE(read("%%MatrixMarket matrix coordinate real general\n2 2 1\n3 1 0.5\n")
                .find("m.mtx:3: index (3, 1) outside 2 x 2"),
            std::string::npos);
  EXPECT_NE(read("%%MatrixMarket matrix coordinate real general\n2 2 2\n1 1 0.5\n")
                .find("expected 2 entries, found 1"),
            std::string::npos);
  EXPECT_NE(read("%%MatrixMarket matrix coordinate real general\n2 2 1\n1 1 nan\n").find("m.mtx:3"),
            std::string::npos);
  EXPECT_NE(read("").find("empty file"), std::string::npos);
}
