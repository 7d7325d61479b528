// World: point and segment tests against brute force, the grid against a no-grid reference,
// clearance, the sampler, constructor validation and the JSON format.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "dwplan/error.hpp"
#include "dwplan/world/world.hpp"

namespace dwplan {
namespace {

constexpr double kEps = std::numeric_limits<double>::epsilon();

Box make_box(std::vector<double> lo, std::vector<double> hi) {
  Box b;
  b.lo = Eigen::Map<Eigen::VectorXd>(lo.data(), lo.size());
  b.hi = Eigen::Map<Eigen::VectorXd>(hi.data(), hi.size());
  return b;
}

// ---------------------------------------------------------------------------------------------
// Reference implementations that do not use the grid (and use other algorithms than world.cpp).

bool ref_in_box(const Box& b, const double* x) {
  for (Eigen::Index i = 0; i < b.lo.size(); ++i) {
    if (x[i] < b.lo[i] || x[i] > b.hi[i]) return false;
  }
  return true;
}

double cross(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return a.x() * b.y() - a.y() * b.x();
}

// Counter-clockwise polygon assumed (World normalizes; the test builds CCW ones).
bool ref_in_polygon(const ConvexPolygon& p, const double* x) {
  const Eigen::Vector2d q(x[0], x[1]);
  const auto& v = p.vertices;
  for (std::size_t k = 0; k < v.size(); ++k) {
    if (cross(v[(k + 1) % v.size()] - v[k], q - v[k]) < 0.0) return false;
  }
  return true;
}

double ref_box_distance(const Box& b, const double* x) {
  double s = 0.0;
  for (Eigen::Index i = 0; i < b.lo.size(); ++i) {
    const double e = std::max({b.lo[i] - x[i], 0.0, x[i] - b.hi[i]});
    s += e * e;
  }
  return std::sqrt(s);
}

double ref_polygon_distance(const ConvexPolygon& p, const double* x) {
  if (ref_in_polygon(p, x)) return 0.0;
  const Eigen::Vector2d q(x[0], x[1]);
  double best = std::numeric_limits<double>::infinity();
  const auto& v = p.vertices;
  for (std::size_t k = 0; k < v.size(); ++k) {
    const Eigen::Vector2d a = v[k], ab = v[(k + 1) % v.size()] - v[k];
    const double t = std::clamp((q - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
    best = std::min(best, (a + t * ab - q).norm());
  }
  return best;
}

bool ref_is_free(const World& w, const double* x) {
  if (!ref_in_box(w.bounds(), x)) return false;
  for (const Box& b : w.box_obstacles()) {
    if (ref_in_box(b, x)) return false;
  }
  for (const ConvexPolygon& p : w.polygon_obstacles()) {
    if (ref_in_polygon(p, x)) return false;
  }
  if (w.free_regions().empty()) return true;
  for (const Box& b : w.free_regions()) {
    if (ref_in_box(b, x)) return true;
  }
  return false;
}

// Segment vs box by the separating-axis theorem (box axes + the segment's normals in 2-D; in
// d-D the axis-aligned part and the interval clipping are equivalent, so use clipping in
// long double as an independent computation).
bool ref_segment_box_interval(const Box& b, const double* a, const double* c, long double& t0,
                              long double& t1) {
  t0 = 0.0L;
  t1 = 1.0L;
  for (Eigen::Index i = 0; i < b.lo.size(); ++i) {
    const long double d = (long double)c[i] - a[i];
    if (d == 0.0L) {
      if (a[i] < b.lo[i] || a[i] > b.hi[i]) return false;
      continue;
    }
    long double u = ((long double)b.lo[i] - a[i]) / d, v = ((long double)b.hi[i] - a[i]) / d;
    if (u > v) std::swap(u, v);
    t0 = std::max(t0, u);
    t1 = std::min(t1, v);
    if (t0 > t1) return false;
  }
  return true;
}

// Segment vs convex polygon by the separating-axis theorem: disjoint iff some edge normal or
// the segment's normal separates them.
bool ref_segment_hits_polygon(const ConvexPolygon& p, const double* a, const double* b) {
  const Eigen::Vector2d A(a[0], a[1]), B(b[0], b[1]);
  const auto& v = p.vertices;
  auto separated = [&](const Eigen::Vector2d& n) {
    double pmin = 1e300, pmax = -1e300;
    for (const auto& q : v) {
      pmin = std::min(pmin, n.dot(q));
      pmax = std::max(pmax, n.dot(q));
    }
    const double s0 = std::min(n.dot(A), n.dot(B)), s1 = std::max(n.dot(A), n.dot(B));
    return s1 < pmin || s0 > pmax;
  };
  for (std::size_t k = 0; k < v.size(); ++k) {
    const Eigen::Vector2d e = v[(k + 1) % v.size()] - v[k];
    if (separated(Eigen::Vector2d(e.y(), -e.x()))) return false;
  }
  const Eigen::Vector2d d = B - A;
  if (d.squaredNorm() > 0.0 && separated(Eigen::Vector2d(d.y(), -d.x()))) return false;
  if (separated(Eigen::Vector2d(1, 0)) || separated(Eigen::Vector2d(0, 1))) return false;
  return true;
}

bool ref_segment_free(const World& w, const double* a, const double* b) {
  if (!ref_in_box(w.bounds(), a) || !ref_in_box(w.bounds(), b)) return false;
  long double t0, t1;
  for (const Box& o : w.box_obstacles()) {
    if (ref_segment_box_interval(o, a, b, t0, t1)) return false;
  }
  for (const ConvexPolygon& p : w.polygon_obstacles()) {
    if (ref_segment_hits_polygon(p, a, b)) return false;
  }
  if (w.free_regions().empty()) return true;
  // Union of the free regions' intervals must cover [0, 1]: sort and sweep.
  std::vector<std::pair<long double, long double>> spans;
  for (const Box& f : w.free_regions()) {
    if (ref_segment_box_interval(f, a, b, t0, t1)) spans.emplace_back(t0, t1);
  }
  std::sort(spans.begin(), spans.end());
  long double reach = 0.0L;
  bool started = false;
  for (const auto& s : spans) {
    if (s.first > reach) break;
    if (!started && s.first > 0.0L) break;
    started = true;
    reach = std::max(reach, s.second);
  }
  return started && reach >= 1.0L;
}

// ---------------------------------------------------------------------------------------------
// Random worlds.

struct RandomWorldSpec {
  int dim = 2;
  int boxes = 10;
  int polygons = 0;
  int free_regions = 0;
  double extent = 10.0;
  double max_size = 2.0;
};

ConvexPolygon random_polygon(std::mt19937_64& rng, double extent, double max_size) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const Eigen::Vector2d c(u(rng) * extent, u(rng) * extent);
  const int n = 3 + static_cast<int>(rng() % 5);
  std::vector<double> angles(n);
  for (double& a : angles) a = u(rng) * 2.0 * M_PI;
  std::sort(angles.begin(), angles.end());
  ConvexPolygon p;
  const double r = (0.2 + 0.8 * u(rng)) * max_size * 0.5;
  for (double a : angles)
    p.vertices.emplace_back(c + r * Eigen::Vector2d(std::cos(a), std::sin(a)));
  return p;  // points on a circle in angle order: convex, counter-clockwise
}

World random_world(std::uint64_t seed, const RandomWorldSpec& s) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  auto random_box = [&](double size) {
    Box b;
    b.lo.resize(s.dim);
    b.hi.resize(s.dim);
    for (int i = 0; i < s.dim; ++i) {
      const double lo = u(rng) * s.extent, len = u(rng) * size;
      b.lo[i] = lo;
      b.hi[i] = std::min(lo + len, s.extent);
    }
    return b;
  };
  std::vector<Box> boxes, free;
  std::vector<ConvexPolygon> polygons;
  for (int k = 0; k < s.boxes; ++k) boxes.push_back(random_box(s.max_size));
  for (int k = 0; k < s.free_regions; ++k) free.push_back(random_box(3.0 * s.max_size));
  for (int k = 0; k < s.polygons; ++k)
    polygons.push_back(random_polygon(rng, s.extent, s.max_size));
  Box bounds = make_box(std::vector<double>(s.dim, 0.0), std::vector<double>(s.dim, s.extent));
  return World(bounds, free, boxes, polygons);
}

void random_segment(std::mt19937_64& rng, int dim, double extent, double max_length, double* a,
                    double* b) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int i = 0; i < dim; ++i) {
    a[i] = u(rng) * extent;
    b[i] = std::clamp(a[i] + (2.0 * u(rng) - 1.0) * max_length, 0.0, extent);
  }
}

// Dense sampling check: a sample inside an obstacle means the segment is blocked; a blocked
// segment must come within half a sample spacing of some obstacle.
void check_against_dense_sampling(const World& w, int trials, double max_length,
                                  std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  constexpr int kSamples = 1001;
  const int d = w.dim();
  const double extent = w.bounds().hi[0];
  int blocked = 0;
  for (int t = 0; t < trials; ++t) {
    double a[3], b[3], x[3];
    random_segment(rng, d, extent, max_length, a, b);
    const bool exact = w.segment_free(a, b);
    bool sample_hit = false;
    double min_dist = std::numeric_limits<double>::infinity();
    double length = 0.0;
    for (int i = 0; i < d; ++i) length += (b[i] - a[i]) * (b[i] - a[i]);
    length = std::sqrt(length);
    // Only obstacles whose bounding box comes within one sample spacing of the segment's can
    // hold a sample or lie within half a spacing of one; the others are skipped (speed only).
    const double spacing = length / (kSamples - 1);
    auto near_segment = [&](const double* lo, const double* hi) {
      for (int i = 0; i < d; ++i) {
        if (lo[i] > std::max(a[i], b[i]) + spacing || hi[i] < std::min(a[i], b[i]) - spacing)
          return false;
      }
      return true;
    };
    std::vector<const Box*> boxes;
    std::vector<const ConvexPolygon*> polygons;
    for (const Box& o : w.box_obstacles()) {
      if (near_segment(o.lo.data(), o.hi.data())) boxes.push_back(&o);
    }
    for (const ConvexPolygon& p : w.polygon_obstacles()) {
      double lo[2] = {1e300, 1e300}, hi[2] = {-1e300, -1e300};
      for (const auto& v : p.vertices) {
        for (int i = 0; i < 2; ++i) {
          lo[i] = std::min(lo[i], v[i]);
          hi[i] = std::max(hi[i], v[i]);
        }
      }
      if (near_segment(lo, hi)) polygons.push_back(&p);
    }
    for (int k = 0; k < kSamples; ++k) {
      const double s = double(k) / (kSamples - 1);
      for (int i = 0; i < d; ++i) x[i] = a[i] + s * (b[i] - a[i]);
      for (const Box* o : boxes) {
        sample_hit = sample_hit || ref_in_box(*o, x);
        min_dist = std::min(min_dist, ref_box_distance(*o, x));
      }
      for (const ConvexPolygon* p : polygons) {
        sample_hit = sample_hit || ref_in_polygon(*p, x);
        min_dist = std::min(min_dist, ref_polygon_distance(*p, x));
      }
    }
    if (sample_hit) {
      EXPECT_FALSE(exact) << "trial " << t << ": a sample of the segment lies in an obstacle";
    }
    if (!exact) {
      ++blocked;
      EXPECT_LE(min_dist, 0.5 * spacing + 1e-12)
          << "trial " << t << ": blocked, but the segment stays " << min_dist
          << " away from every obstacle";
    }
  }
  // The random worlds are built so that both outcomes are common (the test exercises both).
  EXPECT_GT(blocked, trials / 10);
  EXPECT_LT(blocked, trials - trials / 10);
}

TEST(WorldSegmentFree, BoxesMatchDenseSampling2D) {
  RandomWorldSpec s;
  s.boxes = 25;
  check_against_dense_sampling(random_world(11, s), 1000, 3.0, 101);
}

TEST(WorldSegmentFree, PolygonsMatchDenseSampling2D) {
  RandomWorldSpec s;
  s.boxes = 0;
  s.polygons = 20;
  s.max_size = 3.0;
  check_against_dense_sampling(random_world(12, s), 1000, 3.0, 102);
}

TEST(WorldSegmentFree, BoxesMatchDenseSampling3D) {
  RandomWorldSpec s;
  s.dim = 3;
  s.boxes = 60;
  s.max_size = 3.0;
  check_against_dense_sampling(random_world(13, s), 1000, 3.0, 103);
}

TEST(WorldSegmentFree, ThinWallTouchingAndGrazing) {
  // A wall [1, 1.1] × [0, 1]: a segment ending on its face or running along its top edge touches
  // the closed obstacle and is blocked; one passing just above is free.
  World w(make_box({0, 0}, {3, 3}), {}, {make_box({1.0, 0.0}, {1.1, 1.0})});
  const double a[2] = {0.5, 0.5}, face[2] = {1.0, 0.5};
  EXPECT_FALSE(w.segment_free(a, face));
  const double t0[2] = {0.0, 1.0}, t1[2] = {3.0, 1.0};
  EXPECT_FALSE(w.segment_free(t0, t1));
  const double u0[2] = {0.0, 1.0 + 1e-9}, u1[2] = {3.0, 1.0 + 1e-9};
  EXPECT_TRUE(w.segment_free(u0, u1));
  const double p[2] = {0.5, 0.5};
  EXPECT_TRUE(w.segment_free(p, p));  // degenerate segment at a free point
  const double q[2] = {1.05, 0.5};
  EXPECT_FALSE(w.segment_free(q, q));  // degenerate segment inside the wall
  const double out[2] = {-0.1, 0.5};
  EXPECT_FALSE(w.segment_free(a, out));  // leaves the bounds
}

TEST(WorldSegmentFree, OneDimensionalAndFlatWorlds) {
  // 1-D: the line [0, 10] with an obstacle [4, 5].
  World line(make_box({0}, {10}), {}, {make_box({4}, {5})});
  const double a[1] = {1}, b[1] = {3}, c[1] = {6};
  EXPECT_TRUE(line.segment_free(a, b));
  EXPECT_FALSE(line.segment_free(a, c));
  EXPECT_FALSE(line.is_free(std::vector<double>{4.5}.data()));
  EXPECT_DOUBLE_EQ(line.clearance(b), 1.0);
  // A flat 2-D world (zero extent along y) still works.
  World flat(make_box({0, 2}, {10, 2}), {}, {make_box({4, 0}, {5, 3})});
  const double p[2] = {1, 2}, q[2] = {3, 2}, r[2] = {6, 2};
  EXPECT_TRUE(flat.segment_free(p, q));
  EXPECT_FALSE(flat.segment_free(p, r));
  EXPECT_THROW(World(make_box({-1e308, 0}, {1e308, 1}), {}, {}), InputError);  // infinite extent
}

// ---------------------------------------------------------------------------------------------
// The grid must agree with the brute-force (no-grid) reference, free regions included.

void check_grid_against_reference(const World& w, std::uint64_t seed, int trials,
                                  double max_length) {
  std::mt19937_64 rng(seed);
  const int d = w.dim();
  const double extent = w.bounds().hi[0];
  int free_points = 0, free_segments = 0;
  for (int t = 0; t < trials; ++t) {
    double a[3], b[3];
    random_segment(rng, d, extent, max_length, a, b);
    const bool ref_point = ref_is_free(w, a);
    ASSERT_EQ(w.is_free(a), ref_point) << "trial " << t;
    free_points += ref_point;
    const bool ref_seg = ref_segment_free(w, a, b);
    ASSERT_EQ(w.segment_free(a, b), ref_seg)
        << "trial " << t << " a = " << a[0] << " " << a[1] << " " << (d > 2 ? a[2] : 0.0)
        << " b = " << b[0] << " " << b[1] << " " << (d > 2 ? b[2] : 0.0);
    ASSERT_EQ(w.segment_free(b, a), ref_seg) << "trial " << t << " (reversed)";
    free_segments += ref_seg;
  }
  EXPECT_GT(free_points, trials / 10);
  EXPECT_GT(free_segments, trials / 20);
  EXPECT_LT(free_segments, trials - trials / 20);
}

TEST(WorldGrid, AgreesWithBruteForceBoxesPolygonsFreeRegions) {
  RandomWorldSpec s;
  s.extent = 40.0;
  s.boxes = 300;
  s.polygons = 100;
  s.free_regions = 150;
  s.max_size = 3.0;
  check_grid_against_reference(random_world(21, s), 201, 10000, 4.0);
}

TEST(WorldGrid, AgreesWithBruteForce3D) {
  RandomWorldSpec s;
  s.dim = 3;
  s.extent = 20.0;
  s.boxes = 400;
  s.free_regions = 200;
  s.max_size = 4.0;
  check_grid_against_reference(random_world(22, s), 202, 10000, 5.0);
}

TEST(WorldGrid, FreeRegionsSharingAFaceCoverASegment) {
  // Two free regions that touch at x = 1: a segment across the shared face is covered.
  World w(make_box({0, 0}, {2, 1}), {make_box({0, 0}, {1, 1}), make_box({1, 0.25}, {2, 0.75})}, {});
  const double a[2] = {0.2, 0.5}, b[2] = {1.8, 0.5}, c[2] = {1.8, 0.9};
  EXPECT_TRUE(w.segment_free(a, b));
  EXPECT_FALSE(w.segment_free(a, c));  // ends outside the union
  EXPECT_FALSE(w.is_free(c));
}

// ---------------------------------------------------------------------------------------------

TEST(WorldClearance, ExactWithoutFreeRegions) {
  RandomWorldSpec s;
  s.extent = 20.0;
  s.boxes = 80;
  s.polygons = 40;
  const World w = random_world(31, s);
  std::mt19937_64 rng(301);
  std::uniform_real_distribution<double> u(0.0, s.extent);
  int tested = 0;
  for (int t = 0; t < 3000; ++t) {
    const double x[2] = {u(rng), u(rng)};
    const double c = w.clearance(x);
    if (!ref_is_free(w, x)) {
      EXPECT_EQ(c, 0.0);
      continue;
    }
    double ref = std::min({x[0], x[1], s.extent - x[0], s.extent - x[1]});
    for (const Box& b : w.box_obstacles()) ref = std::min(ref, ref_box_distance(b, x));
    for (const ConvexPolygon& p : w.polygon_obstacles())
      ref = std::min(ref, ref_polygon_distance(p, x));
    EXPECT_NEAR(c, ref, 64 * kEps * s.extent) << "x = (" << x[0] << ", " << x[1] << ")";
    ++tested;
  }
  EXPECT_GT(tested, 1000);
}

TEST(WorldClearance, LowerBoundWithFreeRegions) {
  RandomWorldSpec s;
  s.extent = 20.0;
  s.boxes = 60;
  s.free_regions = 40;
  s.max_size = 3.0;
  const World w = random_world(32, s);
  std::mt19937_64 rng(302);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  int tested = 0;
  for (int t = 0; t < 20000 && tested < 500; ++t) {
    const double x[2] = {u(rng) * s.extent, u(rng) * s.extent};
    if (!w.is_free(x)) continue;
    const double c = w.clearance(x);
    ASSERT_GT(c, 0.0);
    // Every point of the open ball of radius c is free.
    for (int k = 0; k < 50; ++k) {
      const double angle = u(rng) * 2 * M_PI, r = c * std::sqrt(u(rng)) * (1 - 1e-9);
      const double y[2] = {x[0] + r * std::cos(angle), x[1] + r * std::sin(angle)};
      ASSERT_TRUE(ref_is_free(w, y)) << "clearance " << c << " at (" << x[0] << ", " << x[1] << ")";
    }
    ++tested;
  }
  EXPECT_EQ(tested, 500);
}

// ---------------------------------------------------------------------------------------------

TEST(WorldConstruction, RejectsBadInput) {
  const Box b2 = make_box({0, 0}, {1, 1});
  EXPECT_THROW(World(make_box({0, 0}, {1}), {}, {}), InputError);
  EXPECT_THROW(World(make_box({0, 2}, {1, 1}), {}, {}), InputError);  // inverted bounds
  EXPECT_THROW(World(b2, {make_box({0, 0, 0}, {1, 1, 1})}, {}), InputError);
  EXPECT_THROW(World(b2, {}, {make_box({0.5, 0.5}, {0.4, 0.6})}), InputError);
  EXPECT_THROW(World(make_box(std::vector<double>(13, 0.0), std::vector<double>(13, 1.0)), {}, {}),
               InputError);
  ConvexPolygon dart;  // non-convex
  dart.vertices = {{0, 0}, {1, 0.5}, {0, 1}, {0.3, 0.5}};
  try {
    World(b2, {}, {}, {dart});
    FAIL() << "non-convex polygon accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("polygon obstacle 0"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("not convex"), std::string::npos) << e.what();
  }
  ConvexPolygon star;  // pentagram: every turn is a left turn, but it winds twice
  for (int k = 0; k < 5; ++k) {
    const double a = 2 * M_PI * (2 * k) / 5;
    star.vertices.emplace_back(0.5 + 0.4 * std::cos(a), 0.5 + 0.4 * std::sin(a));
  }
  EXPECT_THROW(World(b2, {}, {}, {star}), InputError);
  ConvexPolygon tri;
  tri.vertices = {{0.1, 0.1}, {0.9, 0.1}, {0.5, 0.9}};
  EXPECT_THROW(World(make_box({0, 0, 0}, {1, 1, 1}), {}, {}, {tri}), InputError);
  ConvexPolygon flat;
  flat.vertices = {{0, 0}, {1, 1}, {2, 2}};
  EXPECT_THROW(World(b2, {}, {}, {flat}), InputError);
}

TEST(WorldConstruction, ClockwisePolygonIsReordered) {
  ConvexPolygon cw;
  cw.vertices = {{0.2, 0.2}, {0.2, 0.8}, {0.8, 0.8}, {0.8, 0.2}};
  World w(make_box({0, 0}, {1, 1}), {}, {}, {cw});
  const auto& v = w.polygon_obstacles()[0].vertices;
  double area2 = 0.0;
  for (std::size_t k = 0; k < v.size(); ++k) area2 += cross(v[k], v[(k + 1) % v.size()]);
  EXPECT_GT(area2, 0.0);
  const double inside[2] = {0.5, 0.5}, outside[2] = {0.1, 0.5};
  EXPECT_FALSE(w.is_free(inside));
  EXPECT_TRUE(w.is_free(outside));
}

// ---------------------------------------------------------------------------------------------

TEST(WorldSampler, SeededFreeAndUniform) {
  // [0, 4] × [0, 2] minus the box [0, 2] × [0, 1]: free area 6, made of [0, 2] × [1, 2]
  // (area 2, mean (1, 1.5)) and [2, 4] × [0, 2] (area 4, mean (3, 1)); the uniform mean is the
  // area-weighted mean of the pieces.
  World w(make_box({0, 0}, {4, 2}), {}, {make_box({0, 0}, {2, 1})});
  const std::int64_t n = 60000;
  const StateSet s1 = sample_free_states(w, n, 7);
  const StateSet s2 = sample_free_states(w, n, 7);
  const StateSet s3 = sample_free_states(w, n, 8);
  EXPECT_TRUE((s1.array() == s2.array()).all());
  EXPECT_FALSE((s1.array() == s3.array()).all());
  ASSERT_EQ(s1.rows(), n);
  ASSERT_EQ(s1.cols(), 2);
  for (std::int64_t k = 0; k < n; ++k) ASSERT_TRUE(w.is_free(&s1(k, 0)));
  const Eigen::Vector2d mean = s1.colwise().mean().transpose();
  const Eigen::Vector2d expected((2 * 1.0 + 4 * 3.0) / 6, (2 * 1.5 + 4 * 1.0) / 6);
  // Standard error of the mean < 1.2 / sqrt(n) ≈ 0.005 per axis; allow 5 standard errors.
  EXPECT_NEAR(mean.x(), expected.x(), 0.025);
  EXPECT_NEAR(mean.y(), expected.y(), 0.025);
  // A prefix of a longer run: the stream of draws depends only on the seed.
  const StateSet again = sample_free_states(w, 1, 7);
  EXPECT_EQ(again(0, 0), s1(0, 0));
  EXPECT_EQ(again(0, 1), s1(0, 1));
  std::printf("first sample for seed 7: %.17g %.17g\n", s1(0, 0), s1(0, 1));
}

TEST(WorldSampler, RegionAndErrors) {
  World w(make_box({0, 0}, {4, 2}), {}, {make_box({0, 0}, {2, 1})});
  const Box region = make_box({2.5, 0.5}, {3.0, 1.0});
  const StateSet s = sample_free_states(w, 500, 3, &region);
  for (Eigen::Index k = 0; k < s.rows(); ++k) ASSERT_TRUE(region.contains(&s(k, 0)));
  EXPECT_THROW(sample_free_states(w, 0, 1), InputError);
  const Box outside = make_box({3, 1}, {5, 2});
  EXPECT_THROW(sample_free_states(w, 10, 1, &outside), InputError);
  const Box blocked = make_box({0.5, 0.2}, {1.5, 0.8});  // inside the obstacle
  EXPECT_THROW(sample_free_states(w, 10, 1, &blocked), InputError);
}

// ---------------------------------------------------------------------------------------------
// JSON.

const std::string kTwoRooms = std::string(DWPLAN_SOURCE_DIR) + "/datasets/worlds/two_rooms.json";

TEST(WorldJson, LoadsTwoRooms) {
  const World w = load_world(kTwoRooms);
  EXPECT_EQ(w.dim(), 2);
  EXPECT_EQ(w.box_obstacles().size(), 2u);
  EXPECT_EQ(w.polygon_obstacles().size(), 1u);
  const double left[2] = {1.0, 1.0}, right[2] = {3.0, 1.6}, wall[2] = {2.0, 0.4},
               door[2] = {2.0, 1.0}, triangle[2] = {3.2, 0.6};
  EXPECT_TRUE(w.is_free(left));
  EXPECT_TRUE(w.is_free(right));
  EXPECT_TRUE(w.is_free(door));
  EXPECT_FALSE(w.is_free(wall));
  EXPECT_FALSE(w.is_free(triangle));
  const double right_mid[2] = {3.0, 1.0};
  EXPECT_TRUE(w.segment_free(left, right_mid));  // through the doorway
  EXPECT_FALSE(w.segment_free(left, right));     // crosses the wall above the doorway
  const double low_left[2] = {1.0, 0.3}, low_right[2] = {2.5, 0.3};
  EXPECT_FALSE(w.segment_free(low_left, low_right));  // through the wall
}

TEST(WorldJson, RoundTripIsExact) {
  RandomWorldSpec s;
  s.boxes = 30;
  s.polygons = 10;
  s.free_regions = 8;
  const World w = random_world(41, s);  // random doubles, all 17 digits
  const std::string text = world_to_json(w);
  const World back = parse_world(text, "round-trip");
  EXPECT_EQ(world_to_json(back), text);
  ASSERT_EQ(back.box_obstacles().size(), w.box_obstacles().size());
  for (std::size_t k = 0; k < w.box_obstacles().size(); ++k) {
    EXPECT_TRUE((back.box_obstacles()[k].lo.array() == w.box_obstacles()[k].lo.array()).all());
    EXPECT_TRUE((back.box_obstacles()[k].hi.array() == w.box_obstacles()[k].hi.array()).all());
  }
  for (std::size_t k = 0; k < w.polygon_obstacles().size(); ++k) {
    const auto& a = w.polygon_obstacles()[k].vertices;
    const auto& b = back.polygon_obstacles()[k].vertices;
    ASSERT_EQ(a.size(), b.size());
    for (std::size_t v = 0; v < a.size(); ++v) EXPECT_TRUE(a[v] == b[v]);
  }
  ASSERT_EQ(back.free_regions().size(), w.free_regions().size());
  const World two = load_world(kTwoRooms);
  EXPECT_EQ(world_to_json(parse_world(world_to_json(two), "again")), world_to_json(two));
}

// Each malformed input must fail with a message naming the key path and the offending value.
struct BadJson {
  const char* name;
  const char* text;
  std::vector<const char*> expected;  // substrings of the message
};

TEST(WorldJson, ErrorsNameKeyPathAndValue) {
  const std::vector<BadJson> cases = {
      {"missing bounds", R"({"obstacles": []})", {"src.json", "bounds", "missing"}},
      {"bounds lo > hi",
       R"({"bounds": {"lo": [0, 5], "hi": [1, 2]}})",
       {"bounds.hi", "hi[1] = 2", "lo[1] = 5"}},
      {"obstacle lo > hi",
       R"({"bounds": {"lo": [0, 0], "hi": [4, 4]}, "obstacles": [
          {"type": "box", "lo": [0, 0], "hi": [1, 1]},
          {"type": "box", "lo": [3, 0], "hi": [2, 1]}]})",
       {"obstacles[1].hi", "hi[0] = 2", "lo[0] = 3"}},
      {"non-convex polygon",
       R"({"bounds": {"lo": [0, 0], "hi": [4, 4]}, "obstacles": [
          {"type": "box", "lo": [0, 0], "hi": [1, 1]},
          {"type": "box", "lo": [2, 0], "hi": [3, 1]},
          {"type": "box", "lo": [0, 2], "hi": [1, 3]},
          {"type": "polygon", "vertices": [[0, 0], [2, 1], [0, 2], [0.6, 1]]}]})",
       {"obstacles[3].vertices", "not convex", "[0.6,1]"}},
      {"wrong dimension",
       R"({"bounds": {"lo": [0, 0], "hi": [4, 4]}, "free_regions": [
          {"lo": [0, 0, 0], "hi": [1, 1, 1]}]})",
       {"free_regions[0].lo", "expected 2 numbers", "[0,0,0]"}},
      {"non-number",
       R"({"bounds": {"lo": [0, 0], "hi": [4, "four"]}})",
       {"bounds.hi[1]", "expected a number", "\"four\""}},
      {"polygon in 3-D",
       R"({"bounds": {"lo": [0, 0, 0], "hi": [4, 4, 4]}, "obstacles": [
          {"type": "polygon", "vertices": [[0, 0], [1, 0], [0, 1]]}]})",
       {"obstacles[0].type", "2-D"}},
      {"unknown type",
       R"({"bounds": {"lo": [0, 0], "hi": [4, 4]}, "obstacles": [{"type": "sphere"}]})",
       {"obstacles[0].type", "\"sphere\""}},
      {"unknown key",
       R"({"bounds": {"lo": [0, 0], "hi": [4, 4]}, "free_region": []})",
       {"free_region", "unknown key"}},
      {"bad vertex",
       R"({"bounds": {"lo": [0, 0], "hi": [4, 4]}, "obstacles": [
          {"type": "polygon", "vertices": [[0, 0], [1, 0, 3], [0, 1]]}]})",
       {"obstacles[0].vertices[1]", "expected 2 numbers", "[1,0,3]"}},
      {"obstacles not an array",
       R"({"bounds": {"lo": [0, 0], "hi": [4, 4]}, "obstacles": {"type": "box"}})",
       {"obstacles", "expected an array"}},
      {"number overflow", R"({"bounds": {"lo": [0, 0], "hi": [1e400, 1]}})", {"src.json", "1e400"}},
      {"missing hi",
       R"({"bounds": {"lo": [0, 0], "hi": [1, 1]}, "obstacles": [
          {"type": "box", "lo": [0, 0]}]})",
       {"obstacles[0].hi", "missing", "{\"lo\":[0,0],\"type\":\"box\"}"}},
      {"syntax error",
       "{\"bounds\": {\"lo\": [0, 0],\n  \"hi\": [4 4]}}",
       {"src.json:2:", "invalid JSON"}},
  };
  for (const BadJson& c : cases) {
    try {
      parse_world(c.text, "src.json");
      ADD_FAILURE() << c.name << ": accepted";
    } catch (const InputError& e) {
      const std::string message = e.what();
      for (const char* part : c.expected) {
        EXPECT_NE(message.find(part), std::string::npos)
            << c.name << ": '" << part << "' not in: " << message;
      }
    }
  }
}

TEST(WorldJson, MissingFileNamesIt) {
  try {
    load_world("/nonexistent/world.json");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/world.json"), std::string::npos);
  }
}

}  // namespace
}  // namespace dwplan
