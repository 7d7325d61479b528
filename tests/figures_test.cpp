// Figures (plot/, fractal_figures), the fractal command's configuration and progress:
// files are written atomically and decode, the colour map is perceptually ordered, and bad
// configuration is rejected by name.
#include <cairo.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>
#include <sstream>

#include "dwplan/error.hpp"
#include "dwplan/world/fractal_world.hpp"
#include "fractal_config.hpp"
#include "fractal_figures.hpp"
#include "plot/plot.hpp"
#include "progress.hpp"

namespace dwplan::cli {
namespace {

namespace fs = std::filesystem;

// A fresh scratch directory per test under the build tree, named by the running test as well:
// ctest runs the tests of this binary in parallel, and two tests sharing a directory would
// remove each other's files.
fs::path scratch(const std::string& name) {
  const auto* test = ::testing::UnitTest::GetInstance()->current_test_info();
  const fs::path dir = fs::path(DWPLAN_BINARY_DIR) / "figures_test_work" /
                       (std::string(test->test_suite_name()) + "." + test->name()) / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

// Decodes a PNG with Cairo; returns width, height and the number of distinct pixel values.
struct DecodedPng {
  int width = 0, height = 0;
  std::size_t distinct = 0;
  bool ok = false;
};

DecodedPng decode_png(const fs::path& path) {
  DecodedPng d;
  cairo_surface_t* s = cairo_image_surface_create_from_png(path.c_str());
  if (cairo_surface_status(s) == CAIRO_STATUS_SUCCESS) {
    d.ok = true;
    d.width = cairo_image_surface_get_width(s);
    d.height = cairo_image_surface_get_height(s);
    const int stride = cairo_image_surface_get_stride(s);
    const unsigned char* data = cairo_image_surface_get_data(s);
    std::set<std::uint32_t> values;
    for (int y = 0; y < d.height && values.size() < 1000; ++y)
      for (int x = 0; x < d.width; ++x) {
        std::uint32_t v;
        std::memcpy(&v, data + y * stride + 4 * x, 4);
        values.insert(v);
      }
    d.distinct = values.size();
  }
  cairo_surface_destroy(s);
  return d;
}

std::string read_prefix(const fs::path& path, std::size_t n) {
  std::ifstream in(path, std::ios::binary);
  std::string s(n, '\0');
  in.read(s.data(), static_cast<std::streamsize>(n));
  s.resize(static_cast<std::size_t>(in.gcount()));
  return s;
}

// A synthetic world: the depth-1 fractal (5 rooms) with few samples, and smooth values.
const FractalWorld& small_world() {
  static const FractalWorld w = [] {
    FractalOptions o;
    o.depth = 1;
    o.samples_per_room = 36;
    return make_fractal_world(o);
  }();
  return w;
}

Eigen::VectorXd distance_to_goal(const FractalWorld& w) {
  Eigen::VectorXd v(w.states.rows());
  for (Eigen::Index n = 0; n < v.size(); ++n)
    v[n] = (w.states.row(n).transpose() - w.goal_center).norm();
  return v;
}

plot::Figure chart_figure() {
  plot::Figure f;
  f.title = "chart";
  f.width = 400;
  f.height = 300;
  plot::Panel& p = f.add_panel();
  p.log_y = true;
  p.x_label = "level";
  p.y_label = "error";
  p.add_series({0, 1, 2, 3}, {1, 0.1, 0.01, 0.02}, "rms", plot::palette(0));
  p.add_series({0, 1, 2, 3}, {5, 50, 500, 0}, "iterations", plot::palette(1), true);
  return f;
}

// ---------------------------------------------------------------------------------------------
TEST(ColorMap, EndpointsAreViridis) {
  const plot::Color lo = plot::viridis(0), hi = plot::viridis(1);
  constexpr double kTol = 1e-6;  // table entries are given to 6 decimals
  EXPECT_NEAR(lo.r, 0.267004, kTol);
  EXPECT_NEAR(lo.g, 0.004874, kTol);
  EXPECT_NEAR(lo.b, 0.329415, kTol);
  EXPECT_NEAR(hi.r, 0.993248, kTol);
  EXPECT_NEAR(hi.g, 0.906157, kTol);
  EXPECT_NEAR(hi.b, 0.143936, kTol);
  // Clamped outside [0, 1]; NaN is grey.
  EXPECT_EQ(plot::viridis(-3).r, lo.r);
  EXPECT_EQ(plot::viridis(7).g, hi.g);
  const plot::Color nan = plot::viridis(std::nan(""));
  EXPECT_EQ(nan.r, nan.g);
  EXPECT_EQ(nan.g, nan.b);
}

TEST(ColorMap, LuminanceStrictlyIncreases) {
  double previous = -1;
  for (int k = 0; k <= 1000; ++k) {
    const double y = plot::relative_luminance(plot::viridis(k / 1000.0));
    EXPECT_GT(y, previous) << "at t = " << k / 1000.0;
    previous = y;
  }
  EXPECT_LT(plot::relative_luminance(plot::viridis(0)), 0.05);  // dark end
  EXPECT_GT(plot::relative_luminance(plot::viridis(1)), 0.7);   // light end
}

TEST(ColorMap, StopsAscendFromZeroToOne) {
  const auto& s = plot::viridis_stops();
  ASSERT_GE(s.size(), 2u);
  EXPECT_EQ(s.front().first, 0.0);
  EXPECT_EQ(s.back().first, 1.0);
  for (std::size_t k = 1; k < s.size(); ++k) EXPECT_GT(s[k].first, s[k - 1].first);
}

TEST(ImageFormat, ByNameAndExtension) {
  EXPECT_EQ(plot::image_format_of("a/b.PNG"), plot::ImageFormat::png);
  EXPECT_EQ(plot::image_format_of("x.svg"), plot::ImageFormat::svg);
  EXPECT_EQ(plot::image_format_of("x.pdf"), plot::ImageFormat::pdf);
  EXPECT_THROW(plot::image_format_of("x.jpg"), InputError);
  EXPECT_THROW(plot::parse_image_format("gif"), InputError);
}

// ---------------------------------------------------------------------------------------------
TEST(PlotCanvas, PngDecodesWithSizeAndContent) {
  const fs::path dir = scratch("png");
  const plot::Figure f = chart_figure();
  plot::save_figure(f, (dir / "chart.png").string());
  const DecodedPng d = decode_png(dir / "chart.png");
  ASSERT_TRUE(d.ok);
  EXPECT_EQ(d.width, 400);
  EXPECT_EQ(d.height, 300);
  EXPECT_GT(d.distinct, 10u);  // text, lines, markers: not a blank image
}

TEST(PlotCanvas, SvgAndPdfByExtension) {
  const fs::path dir = scratch("vector");
  const plot::Figure f = chart_figure();
  plot::save_figure(f, (dir / "chart.svg").string());
  plot::save_figure(f, (dir / "chart.pdf").string());
  EXPECT_NE(read_prefix(dir / "chart.svg", 200).find("<svg"), std::string::npos);
  EXPECT_EQ(read_prefix(dir / "chart.pdf", 5), "%PDF-");
  EXPECT_GT(fs::file_size(dir / "chart.pdf"), 500u);
}

TEST(PlotCanvas, ScatterColoursFollowTheScale) {
  // One panel, a 2 × 1 scatter at values lo and hi with a fixed scale: the pixels at the two
  // markers are the colour map's ends.
  plot::Figure f;
  f.width = 300;
  f.height = 200;
  plot::Panel& p = f.add_panel();
  p.x_range = std::make_pair(0.0, 2.0);
  p.y_range = std::make_pair(0.0, 1.0);
  p.color_scale.automatic = false;
  p.color_scale.lo = 0;
  p.color_scale.hi = 10;
  p.color_scale.show_bar = false;
  p.add_scatter({0.5, 1.5}, {0.5, 0.5}, {0, 10}, plot::Marker::square, 0.5);
  int stride = 0;
  const std::vector<unsigned char> px = plot::render_pixels(f, stride);
  // Find pixels matching each end colour (ARGB32 little-endian: B, G, R, A bytes).
  const auto count = [&](const plot::Color& c) {
    int n = 0;
    for (int y = 0; y < f.height; ++y)
      for (int x = 0; x < f.width; ++x) {
        const unsigned char* q = px.data() + y * stride + 4 * x;
        if (std::abs(q[2] - c.r * 255) < 2 && std::abs(q[1] - c.g * 255) < 2 &&
            std::abs(q[0] - c.b * 255) < 2)
          ++n;
      }
    return n;
  };
  EXPECT_GT(count(plot::viridis(0)), 100);
  EXPECT_GT(count(plot::viridis(1)), 100);
}

TEST(PlotCanvas, InvalidFiguresAreRejected) {
  plot::Figure empty;
  int stride = 0;
  EXPECT_THROW(plot::render_pixels(empty, stride), InputError);
  plot::Figure f = chart_figure();
  f.panels[0].add_scatter({0, 1}, {0}, {1, 2}, plot::Marker::disc, 0.1);
  try {
    plot::render_pixels(f, stride);
    FAIL() << "mismatched sizes accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("layer 2"), std::string::npos) << e.what();
  }
}

TEST(PlotCanvas, FailedWritesLeaveNoFile) {
  const fs::path dir = scratch("fail");
  // (a) The directory cannot be created: its parent is a regular file.
  { std::ofstream(dir / "not_a_dir") << "x"; }
  EXPECT_THROW(plot::save_figure(chart_figure(), (dir / "not_a_dir" / "sub" / "f.png").string()),
               InputError);
  EXPECT_FALSE(fs::exists(dir / "not_a_dir" / "sub"));
  // (b) A figure that fails while rendering: no file under the final name, no temporary.
  plot::Figure bad = chart_figure();
  bad.panels[0].add_points({0, std::nan("")}, {1, 2}, plot::palette(0), plot::Marker::disc, 3);
  EXPECT_THROW(plot::save_figure(bad, (dir / "bad.png").string()), InputError);
  EXPECT_FALSE(fs::exists(dir / "bad.png"));
  // (c) An unknown extension is refused before anything is created.
  EXPECT_THROW(plot::save_figure(chart_figure(), (dir / "new" / "f.bmp").string()), InputError);
  EXPECT_FALSE(fs::exists(dir / "new"));
  // (d) A read-only directory (only meaningful when not running as root, who may write there).
  const fs::path ro = dir / "read_only";
  fs::create_directories(ro);
  fs::permissions(ro, fs::perms::owner_read | fs::perms::owner_exec);
  if (::geteuid() != 0) {
    EXPECT_THROW(plot::save_figure(chart_figure(), (ro / "f.png").string()), InputError);
    EXPECT_FALSE(fs::exists(ro / "f.png"));
  }
  fs::permissions(ro, fs::perms::owner_all);
  // Nothing but the one file we made and the two directories: no temporaries anywhere.
  std::size_t entries = 0;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
    ++entries;
  }
  EXPECT_LE(entries, 3u + (::geteuid() == 0 ? 1u : 0u));
}

// ---------------------------------------------------------------------------------------------
// Every fractal figure, on synthetic data, written as PNG and decoded.
class FractalFigures : public ::testing::Test {
 protected:
  void expect_png(const plot::Figure& f, const std::string& name) {
    const fs::path dir = scratch("fractal_" + name);
    plot::save_figure(f, (dir / (name + ".png")).string());
    const DecodedPng d = decode_png(dir / (name + ".png"));
    ASSERT_TRUE(d.ok) << name;
    EXPECT_EQ(d.width, f.width) << name;
    EXPECT_EQ(d.height, f.height) << name;
    EXPECT_GT(d.distinct, 50u) << name << ": too few colours for a map or chart";
  }
  const FractalWorld& w = small_world();
  const WorldView view = make_world_view(w);
};

TEST_F(FractalFigures, WorldView) {
  EXPECT_EQ(view.states(), static_cast<std::size_t>(w.states.rows()));
  EXPECT_EQ(view.walls.size(), w.world.box_obstacles().size());
  EXPECT_NEAR(view.marker_size, 0.9 / 6, 1e-12);  // inner width / sqrt(36)
  EXPECT_TRUE(view.has_start);
}

TEST_F(FractalFigures, AllMapsAndCharts) {
  const Eigen::VectorXd d = distance_to_goal(w);
  const Eigen::VectorXd q = w.cost(w.states);
  expect_png(plot_world(view), "world");
  expect_png(plot_state_map(view, q, "cost", "q"), "cost");
  expect_png(plot_cost_and_values(view, q, d, {{"v_hat_a", d * 1.1}, {"v_hat_b", d.array() + 3}}),
             "values");
  expect_png(plot_scaling_functions(view, {{"phi a", (-d).array().exp()},
                                           {"phi b", (-2 * d).array().exp()},
                                           {"phi c", d},
                                           {"phi d", -d}}),
             "scaling");
  std::vector<LevelPoint> levels;
  for (int j = 0; j < 10; ++j)
    levels.push_back({j, 500 >> (j / 2), 0.5 / (1 + j), j < 4 ? 10 + j : -1, j < 4 ? 1000 : -1});
  expect_png(plot_level_accuracy(levels), "levels");
}

TEST_F(FractalFigures, ErrorBeforeAfterSharesOneScale) {
  const Eigen::VectorXd before = distance_to_goal(w);
  const Eigen::VectorXd after = 0.3 * before;
  const plot::Figure f = plot_error_before_after(
      view, before, after,
      {{w.rooms[0].lo[0], w.rooms[0].lo[1], w.rooms[0].hi[0], w.rooms[0].hi[1]}});
  ASSERT_EQ(f.panels.size(), 2u);
  for (const plot::Panel& p : f.panels) {
    EXPECT_FALSE(p.color_scale.automatic);
    EXPECT_EQ(p.color_scale.lo, 0.0);
    EXPECT_DOUBLE_EQ(p.color_scale.hi, before.maxCoeff());
  }
  expect_png(f, "before_after");
  EXPECT_THROW(plot_error_before_after(view, before, Eigen::VectorXd(3)), InputError);
}

// Maps grow with the world and the sample discs shrink with the sampling density, so that
// walls and rooms stay legible at depth 4 (81 cells across); depths 1–2 keep their sizes.
TEST_F(FractalFigures, MapsGrowWithTheWorld) {
  const auto world_at = [](int depth, int samples) {
    FractalOptions o;
    o.depth = depth;
    o.samples_per_room = samples;
    return make_fractal_world(o);
  };
  const auto sample_disc = [](const plot::Figure& f) {
    for (const plot::Layer& l : f.panels[0].layers())
      if (l.kind == plot::Layer::Kind::points && l.label.empty() && l.x.size() > 1) return l.size;
    return -1.0;
  };
  const WorldView v2 = make_world_view(world_at(2, 100));
  EXPECT_EQ(v2.figure_scale, 1.0);
  EXPECT_EQ(plot_world(v2).width, 760);
  EXPECT_EQ(sample_disc(plot_world(v2)), 3.0);
  const FractalWorld w4 = world_at(4, 100);
  const WorldView v4 = make_world_view(w4);
  EXPECT_GT(v4.figure_scale, 2.0);  // 81 cells at >= 20 px each
  const plot::Figure f4 = plot_world(v4);
  EXPECT_GE(f4.width, 81 * 20);
  // 0.8 of the sample spacing (0.09 at 100 samples per room): below 3 px, above 0.5 px.
  const double disc = sample_disc(f4);
  EXPECT_LT(disc, 3.0);
  EXPECT_GT(disc, 0.5);
  expect_png(f4, "world_depth4");
  EXPECT_EQ(plot_state_map(v4, distance_to_goal(w4), "d", "d").width,
            static_cast<int>(std::lround(800 * v4.figure_scale)));
}

TEST_F(FractalFigures, Trajectories) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> step(0, 0.05);
  std::vector<TrajectoryPath> runs;
  for (int r = 0; r < 6; ++r) {
    TrajectoryPath t;
    t.policy = r < 3 ? "global" : "global + local";
    Eigen::Vector2d x = w.start;
    for (int k = 0; k < 80; ++k) {
      t.points.push_back(x);
      x += 0.02 * (w.goal_center - x) + Eigen::Vector2d(step(rng), step(rng));
    }
    t.reached_goal = r % 2 == 0;
    t.collided = r == 1;
    runs.push_back(t);
  }
  const plot::Figure f = plot_trajectories(view, runs, w.start, w.goal_center, 0.3);
  // Legend: one entry per policy with its success count, plus collision, goal and start.
  std::vector<std::string> labels;
  for (const plot::Layer& l : f.panels[0].layers())
    if (!l.label.empty()) labels.push_back(l.label);
  EXPECT_NE(std::find(labels.begin(), labels.end(), "global (2/3 reached goal)"), labels.end());
  EXPECT_NE(std::find(labels.begin(), labels.end(), "global + local (1/3 reached goal)"),
            labels.end());
  EXPECT_NE(std::find(labels.begin(), labels.end(), "collision"), labels.end());
  expect_png(f, "trajectories");
}

// ---------------------------------------------------------------------------------------------
fs::path write_config(const std::string& name, const std::string& text) {
  const fs::path path = scratch("config_" + name) / "config.json";
  std::ofstream(path) << text;
  return path;
}

std::string config_error(const std::string& text) {
  try {
    read_fractal_config(write_config("err", text).string());
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(FractalConfig, DefaultsAreThePapers) {
  const FractalConfig c;
  EXPECT_EQ(c.h, 0.01);
  EXPECT_EQ(c.sigma, 1.0);
  EXPECT_EQ(c.eps, 1e-6);
  EXPECT_EQ(c.level, 8);
  EXPECT_EQ(c.depth, 2);
  EXPECT_EQ(c.samples_per_room, 100);
  EXPECT_EQ(c.k_lp, 256);
  EXPECT_EQ(c.k_rhc, 10);
  EXPECT_EQ(c.tau_r, 0.05);
  EXPECT_EQ(c.runs, 100);
  EXPECT_EQ(c.collision, "stay");  // the chain's wall model (fractal_config.hpp)
  EXPECT_EQ(c.noise_scale, 1.0);
  EXPECT_NO_THROW(c.validate());
}

TEST(FractalConfig, FileRoundTripsEveryKey) {
  FractalConfig c;
  c.h = 0.02;
  c.level = 5;
  c.figure_levels = {3, 4, 6};
  c.engine = "spqr";
  c.seed = 1234567890123ull;
  const FractalConfig back = read_fractal_config(write_config("rt", c.to_json().dump()).string());
  EXPECT_EQ(back.to_json(), c.to_json());
  EXPECT_EQ(c.to_json().size(), fractal_config_keys().size());
}

TEST(FractalConfig, RejectsUnknownKeysByName) {
  const std::string e = config_error(R"({"h": 0.01, "sigmaa": 2})");
  EXPECT_NE(e.find("sigmaa"), std::string::npos) << e;
  EXPECT_NE(e.find("unknown key"), std::string::npos) << e;
  EXPECT_NE(e.find("config.json"), std::string::npos) << e;
}

TEST(FractalConfig, RejectsOutOfRangeWithKeyValueAndBound) {
  struct Case {
    std::string json, key, value, bound;
  };
  for (const Case& c :
       std::vector<Case>{{R"({"h": -1})", "h", "-1", "(0, 1]"},
                         {R"({"depth": 9})", "depth", "9", "[1, 4]"},
                         {R"({"level": 41})", "level", "41", "[0, 40]"},
                         {R"({"runs": 0})", "runs", "0", "[1, 100000]"},
                         {R"({"eps": 0.7})", "eps", "0.7", "0.5"},
                         {R"({"figure_levels": [8, 99]})", "figure_levels", "99", "[0, 40]"},
                         {R"({"format": "gif"})", "format", "gif", "png"},
                         {R"({"tau_r": 0.5})", "tau_r", "0.5", "h * k_rhc"},
                         {R"({"collision": "bounce"})", "collision", "bounce", "stay"},
                         {R"({"noise_scale": 11})", "noise_scale", "11", "[0, 10]"}}) {
    const std::string e = config_error(c.json);
    EXPECT_NE(e.find(c.key), std::string::npos) << c.json << " -> " << e;
    EXPECT_NE(e.find(c.value), std::string::npos) << c.json << " -> " << e;
    EXPECT_NE(e.find(c.bound), std::string::npos) << c.json << " -> " << e;
  }
}

TEST(FractalConfig, RejectsWrongTypesAndSyntax) {
  EXPECT_NE(config_error(R"({"depth": 2.5})").find("expected an integer"), std::string::npos);
  EXPECT_NE(config_error(R"({"h": "small"})").find("expected a number"), std::string::npos);
  EXPECT_NE(config_error(R"({"seed": -3})").find("seed"), std::string::npos);
  EXPECT_NE(config_error("[1, 2]").find("JSON object"), std::string::npos);
  const std::string syntax = config_error("{\n  \"h\": 0.01,\n  oops\n}");
  EXPECT_NE(syntax.find("config.json:3:"), std::string::npos) << syntax;
}

TEST(FractalConfig, CommandLineOverridesTheFile) {
  const fs::path path = write_config("cli", R"({"h": 0.02, "level": 6, "runs": 7})");
  CLI::App app;
  FractalOptionBinding binding(app);
  const std::string p = path.string();
  std::vector<std::string> args = {"--level", "9", "--config", p};
  std::reverse(args.begin(), args.end());  // CLI11 parses a reversed vector
  app.parse(args);
  const FractalConfig c = binding.resolve();
  EXPECT_EQ(c.h, 0.02);     // from the file
  EXPECT_EQ(c.level, 9);    // the command line wins
  EXPECT_EQ(c.runs, 7);     // from the file
  EXPECT_EQ(c.sigma, 1.0);  // default
}

TEST(FractalConfig, CommandLineValuesAreValidated) {
  CLI::App app;
  FractalOptionBinding binding(app);
  app.parse(std::vector<std::string>{"-0.5", "--sigma"});
  try {
    binding.resolve();
    FAIL() << "negative sigma accepted";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("sigma = -0.5"), std::string::npos) << m;
    EXPECT_NE(m.find("(0, 100]"), std::string::npos) << m;
  }
}

// ---------------------------------------------------------------------------------------------
TEST(Progress, SilentWhenDisabled) {
  std::ostringstream sink;
  {
    Progress p({{"a", 1}, {"b", 3}}, sink, /*enabled=*/false, 0);
    p.begin("a");
    p.end();
    p.begin("b");
    EXPECT_DOUBLE_EQ(p.percent(), 25.0);
    p.end();
    EXPECT_DOUBLE_EQ(p.percent(), 100.0);
  }
  EXPECT_TRUE(sink.str().empty());
}

TEST(Progress, ShowsStagePercentAndElapsed) {
  std::ostringstream sink;
  {
    Progress p({{"world", 1}, {"tree", 3}}, sink, /*enabled=*/true, 0);
    p.begin("world", "depth 2");
    p.begin("tree");  // ends "world"
    p.set_fraction(0.5);
    EXPECT_DOUBLE_EQ(p.percent(), 62.5);
    p.end();
    EXPECT_THROW(p.begin("nope"), InputError);
  }
  const std::string s = sink.str();
  EXPECT_NE(s.find("world: depth 2"), std::string::npos) << s;
  EXPECT_NE(s.find("[ 25%] world done in"), std::string::npos) << s;
  EXPECT_NE(s.find("[100%] tree done in"), std::string::npos) << s;
  EXPECT_NE(s.find(" s (elapsed "), std::string::npos) << s;
}

}  // namespace
}  // namespace dwplan::cli
