// State sets: validation, regular grids, reading (errors name file:line:column) and exact
// round-trips of written files.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <string>

#include "dwplan/error.hpp"
#include "dwplan/world/state_set.hpp"

namespace dwplan {
namespace {

// A file under the build tree holding `text`; removed at the end of the test.
class TempFile {
 public:
  TempFile(const std::string& name, const std::string& text)
      : path_(std::string(DWPLAN_BINARY_DIR) + "/state_set_test_" + name) {
    std::ofstream out(path_, std::ios::binary);
    out << text;
  }
  ~TempFile() { std::remove(path_.c_str()); }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

// Expects read_states to throw an InputError whose message contains every part.
void expect_read_error(const std::string& name, const std::string& text,
                       const std::vector<std::string>& parts) {
  TempFile file(name, text);
  try {
    read_states(file.path());
    ADD_FAILURE() << name << ": accepted";
  } catch (const InputError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find(file.path()), std::string::npos) << name << ": " << message;
    for (const std::string& part : parts) {
      EXPECT_NE(message.find(part), std::string::npos)
          << name << ": '" << part << "' not in: " << message;
    }
  }
}

TEST(StateSetGrid, CountsEndpointsAndOrder) {
  const StateSet g = grid_states(Eigen::Vector3d(-1, 0, 2), Eigen::Vector3d(1, 3, 2), {3, 4, 1});
  ASSERT_EQ(g.rows(), 12);
  ASSERT_EQ(g.cols(), 3);
  // First axis slowest, last axis fastest; count 1 → centre of the (degenerate) axis.
  EXPECT_EQ(g(0, 0), -1.0);
  EXPECT_EQ(g(0, 1), 0.0);
  EXPECT_EQ(g(1, 1), 1.0);
  EXPECT_EQ(g(3, 1), 3.0);  // endpoint exact
  EXPECT_EQ(g(4, 0), 0.0);
  EXPECT_EQ(g(11, 0), 1.0);
  EXPECT_EQ(g(11, 1), 3.0);
  for (Eigen::Index r = 0; r < g.rows(); ++r) EXPECT_EQ(g(r, 2), 2.0);
  const StateSet c =
      grid_states(Eigen::VectorXd::Constant(1, 0.0), Eigen::VectorXd::Constant(1, 1.0), {1});
  ASSERT_EQ(c.rows(), 1);
  EXPECT_EQ(c(0, 0), 0.5);
  // Endpoints are exact even where lo + (hi − lo)·1 would round.
  const StateSet e =
      grid_states(Eigen::VectorXd::Constant(1, 0.1), Eigen::VectorXd::Constant(1, 0.7), {7});
  EXPECT_EQ(e(0, 0), 0.1);
  EXPECT_EQ(e(6, 0), 0.7);
  for (Eigen::Index r = 1; r < e.rows(); ++r) EXPECT_GT(e(r, 0), e(r - 1, 0));
}

TEST(StateSetGrid, RejectsBadInput) {
  const Eigen::Vector2d lo(0, 0), hi(1, 1);
  EXPECT_THROW(grid_states(lo, hi, {2}), InputError);
  EXPECT_THROW(grid_states(lo, hi, {2, 0}), InputError);
  EXPECT_THROW(grid_states(hi, lo, {2, 2}), InputError);
  EXPECT_THROW(grid_states(Eigen::VectorXd(0), Eigen::VectorXd(0), {}), InputError);
  EXPECT_THROW(
      grid_states(Eigen::VectorXd::Zero(13), Eigen::VectorXd::Ones(13), std::vector<int>(13, 1)),
      InputError);
  EXPECT_THROW(grid_states(lo, hi, {1 << 20, 1 << 20}), InputError);  // too many points
}

TEST(StateSetValidate, NamesTheProblem) {
  StateSet ok(2, 2);
  ok << 1, 2, 3, 4;
  EXPECT_NO_THROW(validate_states(ok, "states"));
  EXPECT_THROW(validate_states(StateSet(0, 2), "states"), InputError);
  EXPECT_THROW(validate_states(StateSet::Zero(3, 13), "states"), InputError);
  StateSet bad = ok;
  bad(1, 0) = std::numeric_limits<double>::quiet_NaN();
  try {
    validate_states(bad, "my states");
    FAIL();
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("my states"), std::string::npos) << m;
    EXPECT_NE(m.find("state 1, coordinate 0"), std::string::npos) << m;
  }
}

TEST(StateSetRead, CsvWhitespaceAndComments) {
  TempFile file("good.txt",
                "# x, y, z\n"
                "1, 2, 3\n"
                "\n"
                "   # indented comment\n"
                "4 5\t6\n"
                "-7.5e-3 ,+8,9.0\r\n"
                "1e2,2E-2 3\n");
  const StateSet s = read_states(file.path());
  ASSERT_EQ(s.rows(), 4);
  ASSERT_EQ(s.cols(), 3);
  EXPECT_EQ(s(0, 2), 3.0);
  EXPECT_EQ(s(1, 0), 4.0);
  EXPECT_EQ(s(2, 0), -7.5e-3);
  EXPECT_EQ(s(2, 1), 8.0);
  EXPECT_EQ(s(3, 1), 2e-2);
}

TEST(StateSetRead, ErrorsNameFileLineAndColumn) {
  expect_read_error("too_many.csv", "1,2\n3,4\n5,6,7\n", {":3:5:", "wrong number of columns"});
  expect_read_error("too_few.csv", "# header\n1 2 3\n4 5\n", {":3:4:", "wrong number of columns"});
  expect_read_error("word.csv", "1,2\n3,abc\n", {":2:3:", "'abc'", "not a number"});
  expect_read_error("half.csv", "1,2\n3,4x\n", {":2:3:", "'4x'"});
  expect_read_error("nan.csv", "1,2\n3,nan\n", {":2:3:", "not finite"});
  expect_read_error("inf.csv", "1,2\n-inf 4\n", {":2:1:", "not finite"});
  expect_read_error("huge.csv", "1,1e999\n", {":1:3:", "out of the range"});
  expect_read_error("empty.csv", "", {"no states"});
  expect_read_error("comments.csv", "# only\n\n#\n", {"no states"});
  expect_read_error("wide.csv", "0 1 2 3 4 5 6 7 8 9 10 11 12\n", {":1:27:", "at most 12"});
  expect_read_error("empty_field.csv", "1,,2\n", {":1:3:", "empty value"});
  expect_read_error("trailing.csv", "1,2,\n", {":1:4:", "trailing ','"});
  expect_read_error("plusminus.csv", "+-1,2\n", {":1:1:", "'+-1'"});
  try {
    read_states("/nonexistent/states.csv");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/states.csv"), std::string::npos);
  }
}

TEST(StateSetWrite, RoundTripsBitForBit) {
  std::mt19937_64 rng(5);
  StateSet s(500, 4);
  for (Eigen::Index r = 0; r < s.rows(); ++r) {
    for (Eigen::Index c = 0; c < s.cols(); ++c) {
      // Random bit patterns over a wide exponent range (finite only), and some fixed edge cases.
      double v;
      do {
        const std::uint64_t bits = rng();
        std::memcpy(&v, &bits, sizeof v);
      } while (!std::isfinite(v));
      s(r, c) = v;
    }
  }
  s(0, 0) = 0.1;
  s(0, 1) = -0.0;
  s(0, 2) = std::numeric_limits<double>::denorm_min();
  s(0, 3) = std::numeric_limits<double>::max();
  std::ostringstream out;
  write_states_csv(s, out);
  TempFile file("roundtrip.csv", out.str());
  const StateSet back = read_states(file.path());
  ASSERT_EQ(back.rows(), s.rows());
  ASSERT_EQ(back.cols(), s.cols());
  for (Eigen::Index r = 0; r < s.rows(); ++r) {
    for (Eigen::Index c = 0; c < s.cols(); ++c) {
      ASSERT_EQ(std::memcmp(&back(r, c), &s(r, c), sizeof(double)), 0)
          << "row " << r << " col " << c << ": " << s(r, c);
    }
  }
}

}  // namespace
}  // namespace dwplan
