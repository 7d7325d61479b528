#include "memory_estimate.hpp"

#include <sys/resource.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "dwplan/error.hpp"

namespace dwplan::cli {
namespace {

constexpr double kKiB = 1024.0, kMiB = kKiB * 1024, kGiB = kMiB * 1024;

// --- The model's constants (see the header), fitted to the peak RSS (/usr/bin/time -v, Release,
// 2 threads, default options) of the fractal chains (h = 0.01, σ = 1, radius 3: k = 26.2 nonzeros
// per row; the estimate before the build counts 27-28, walls not yet removed), MiB:
//   states                     500     2,500    12,500    62,500   312,500
//   dwplan chain                 —      14.8      20.6      46.5     183
//   dwplan tree (localized)      —      99.5       485      2,387   12,111
//   dwplan tree (orthonormal)  49.5     702         —         —        —
//   dwplan solve (--chain)       —      21.4      61.0     241        —
//   dwplan plan (--chain)      33.6        —         —         —        —
//   dwplan fractal             46.4        —         —     5,120 (depth 4, fractal_config.hpp)
// (the localized tree row since the labels' stationary LU runs before the build, not beside the
// built tree: 206 / 1,009 / 5,148 MiB at 2,500 / 12,500 / 62,500 states before), so, above the
// process's 13 MiB (`dwplan chain --help`: 11.7 MiB): chain ≈ 590 B per state (22 B per
// nonzero), localized tree ≈ 38 KiB per state (1.45 KiB per nonzero of P; `dwplan fractal` holds
// it beside the stationary LU, the reference and the local planner: 3.1 KiB), orthonormal tree ≈
// 115-160 B × n², solve ≈ 3.3 KiB per state (125 B per nonzero; the balanced full solve of bench/
// at 1,562,500 states, 4.8 GiB, is 3.2 KiB per state). The localized tree's figure holds for its
// default ε = 1e-3 (a smaller ε keeps more columns per level).
constexpr double kBase = 13 * kMiB;               // the process: OpenBLAS, TBB, CLI11, libstdc++
constexpr double kChainPerState = 64;             // states, density, moments, the KDE's index
constexpr double kChainPerNnz = 20;               // P (12 B) and its assembly
constexpr double kReadPerNnz = 16;                // a saved P.mtx read back (CSR + parse buffers)
constexpr double kLocalizedPerNnz = 1450;         // the nested bases, their operators and Gram
constexpr double kFractalLocalizedPerNnz = 3100;  // the same within `dwplan fractal` (above)
constexpr double kTreeFilePerNnz = 950;  // a saved localized tree read whole (1.58 GB at 62,500)
constexpr double kOrthonormalPerState2 = 120;  // n × dim V_1 doubles + QR workspace, dim V_1 ∝ n
constexpr double kSolvePerNnz = 125;           // UMFPACK's LU of Q P − σ I, balanced rounds' B
constexpr double kKrylovPerState = 60 * 8;     // ~60 vectors of doubles (an Arnoldi basis)
constexpr double kFractalNnzPerRow = 27;       // the fractal chain's k (h = 0.01, σ = 1, radius 3)
constexpr double kFractalExtraPerState = 4 * kKiB;  // figures, closed loop, value copies
constexpr double kQuadrotor = 64 * kMiB;            // fixed sizes: 49.3 MiB measured (defaults)

double chain_bytes(const ChainShape& s) {
  const double n = static_cast<double>(s.states);
  // A saved chain is read, not assembled: P and the states only.
  if (!s.built) return n * (s.nnz_per_row * kReadPerNnz + kChainPerState);
  return n * (kChainPerState + s.nnz_per_row * kChainPerNnz);
}
double localized_bytes(double n, double k) { return n * k * kLocalizedPerNnz; }
double orthonormal_bytes(double n) { return n * n * kOrthonormalPerState2; }
double solve_bytes(double n, double k) { return n * k * kSolvePerNnz; }

std::string term(const char* name, double bytes) {
  return std::string(name) + " " + format_bytes(bytes);
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

}  // namespace

std::uint64_t parse_memory_size(const std::string& text) {
  const auto bad = [&](const std::string& why) {
    DWPLAN_REQUIRE(false, "--max-memory '" << text << "': " << why
                                           << " (expected a size like 2GiB, 512MiB, 1.5G or "
                                              "1000000000, or 'none')");
  };
  std::size_t used = 0;
  double value = 0;
  try {
    value = std::stod(text, &used);
  } catch (const std::exception&) {
    bad("not a number");
  }
  std::string unit = text.substr(used);
  unit.erase(0, unit.find_first_not_of(' '));
  const std::string u = lower(unit);
  double scale = 0;
  if (u.empty() || unit == "B")
    scale = 1;
  else if (u == "k" || u == "kib")
    scale = kKiB;
  else if (u == "m" || u == "mib")
    scale = kMiB;
  else if (u == "g" || u == "gib")
    scale = kGiB;
  else if (u == "t" || u == "tib")
    scale = kGiB * 1024;
  else if (u == "kb")
    scale = 1e3;
  else if (u == "mb")
    scale = 1e6;
  else if (u == "gb")
    scale = 1e9;
  else if (u == "tb")
    scale = 1e12;
  else
    bad("unknown unit '" + unit + "'");
  const double bytes = value * scale;
  if (!(std::isfinite(bytes) && bytes >= 1)) bad("must be at least 1 byte");
  if (bytes > std::ldexp(1.0, 60)) bad("more than 2^60 bytes");
  return static_cast<std::uint64_t>(bytes);
}

std::string format_bytes(double bytes) {
  const char* units[] = {"B", "KiB", "MiB", "GiB", "TiB"};
  int u = 0;
  while (bytes >= 1024 && u < 4) {
    bytes /= 1024;
    ++u;
  }
  char text[64];
  if (u == 0)
    std::snprintf(text, sizeof text, "%.0f B", bytes);
  else
    std::snprintf(text, sizeof text,
                  bytes < 10    ? "%.2f %s"
                  : bytes < 100 ? "%.1f %s"
                                : "%.0f %s",
                  bytes, units[u]);
  return text;
}

std::uint64_t available_memory() {
  std::ifstream in("/proc/meminfo");
  std::string key;
  std::uint64_t kib = 0;
  std::string unit;
  while (in >> key >> kib >> unit)
    if (key == "MemAvailable:") return kib * 1024;
  return 0;
}

double estimate_nnz_per_row(const StateSet& states, const Dynamics& dynamics,
                            const ChainOptions& options) {
  const Eigen::Index n = states.rows();
  if (n == 0) return 1;
  const Eigen::Index samples = std::min<Eigen::Index>(n, 64);
  const double r2 = options.mahalanobis_radius * options.mahalanobis_radius;
  double total = 0;
  Eigen::Index counted = 0;
  for (Eigen::Index s = 0; s < samples; ++s) {
    const Eigen::Index i = (2 * s + 1) * n / (2 * samples);  // evenly spaced, deterministic
    const Eigen::VectorXd x = states.row(i).transpose();
    const Moments m = one_step_moments(dynamics, x, options.h);
    const Eigen::LLT<Eigen::MatrixXd> llt(m.cov);
    if (llt.info() != Eigen::Success) continue;
    const Eigen::MatrixXd L = llt.matrixL();
    std::int64_t inside = 0;
    Eigen::VectorXd y(x.size());
    for (Eigen::Index j = 0; j < n; ++j) {
      y = states.row(j).transpose() - m.mean;
      L.triangularView<Eigen::Lower>().solveInPlace(y);
      if (y.squaredNorm() <= r2) ++inside;
    }
    total += static_cast<double>(inside);
    ++counted;
  }
  return counted == 0 ? 1.0 : std::max(1.0, total / static_cast<double>(counted));
}

MemoryEstimate chain_memory(const ChainShape& s) {
  const double chain = chain_bytes(s);
  return {kBase + chain, term("process", kBase) + " + " + term("chain", chain),
          "fewer states (--samples, --samples-per-room, --depth) or a smaller --radius or --h "
          "(fewer nonzeros per row)"};
}

MemoryEstimate tree_memory(const ChainShape& s, bool localized) {
  const double n = static_cast<double>(s.states);
  const double chain = chain_bytes(s);
  const double tree = localized ? localized_bytes(n, s.nnz_per_row) : orthonormal_bytes(n);
  return {kBase + chain + tree,
          term("process", kBase) + " + " + term("chain", chain) + " + " +
              term(localized ? "localized tree" : "orthonormal tree", tree),
          localized ? "fewer states (--depth, --samples-per-room, --samples) or a larger --eps"
                    : "--basis localized (the orthonormal tree's first level is dense, n^2) or "
                      "fewer states"};
}

MemoryEstimate solve_memory(const ChainShape& s, bool factorizes) {
  const double n = static_cast<double>(s.states);
  const double chain = chain_bytes(s);
  // Without a factorization: the Krylov basis or power iterates, a few dozen vectors.
  const double solve = factorizes ? solve_bytes(n, s.nnz_per_row) : n * kKrylovPerState;
  return {kBase + chain + solve,
          term("process", kBase) + " + " + term("chain", chain) + " + " + term("solve", solve),
          "fewer states, or --solver arnoldi or power (no LU factorization)"};
}

MemoryEstimate plan_memory(const ChainShape& s, bool tree_loaded) {
  const double n = static_cast<double>(s.states);
  const double chain = chain_bytes(s);
  // A loaded tree counts as a built one (the constant was fitted to built trees; loading skips
  // the QR workspace, so this errs on the large side).
  (void)tree_loaded;
  const double tree = orthonormal_bytes(n);
  const double solve = solve_bytes(n, s.nnz_per_row);
  return {kBase + chain + tree + solve,
          term("process", kBase) + " + " + term("chain", chain) + " + " +
              term("orthonormal tree", tree) + " + " + term("reference solve", solve),
          "fewer states (`dwplan solve` needs no tree)"};
}

MemoryEstimate galerkin_plan_memory(const ChainShape& s, bool reference) {
  const double n = static_cast<double>(s.states);
  const double chain = chain_bytes(s);
  // Measured at 62,500 states (depth 4, with the reference): 3.85 GB; this model 4.3 GB.
  const double tree = localized_bytes(n, s.nnz_per_row);
  const double file = n * s.nnz_per_row * kTreeFilePerNnz;
  const double solve = reference ? solve_bytes(n, s.nnz_per_row) : 0.0;
  std::string detail = term("process", kBase) + " + " + term("chain", chain) + " + " +
                       term("localized tree", tree) + " + " + term("its file read", file);
  if (reference) detail += " + " + term("reference solve", solve);
  return {kBase + chain + tree + file + solve, detail,
          "--reference none (no full-resolution solve) or fewer states"};
}

MemoryEstimate fractal_memory(std::int64_t states, bool localized, bool tree_loaded) {
  const ChainShape s{states, kFractalNnzPerRow, true};
  const double n = static_cast<double>(states);
  const double chain = chain_bytes(s);
  (void)tree_loaded;  // counted as built, as in plan_memory
  const double tree =
      localized ? n * s.nnz_per_row * kFractalLocalizedPerNnz : orthonormal_bytes(n);
  const double solve = solve_bytes(n, s.nnz_per_row);
  const double extra = n * kFractalExtraPerState;
  return {kBase + chain + tree + solve + extra,
          term("process", kBase) + " + " + term("chain", chain) + " + " +
              term(localized ? "localized tree" : "orthonormal tree", tree) + " + " +
              term("reference solve", solve) + " + " + term("closed loop and figures", extra),
          "a smaller --depth or --samples-per-room"};
}

MemoryEstimate quadrotor_memory() {
  return {kQuadrotor, term("fixed sizes (2 axes of 200 states)", kQuadrotor), "fewer --levels"};
}

MemoryLimit memory_limit(const std::string& max_memory) {
  MemoryLimit limit;
  if (lower(max_memory) == "none") return limit;
  const std::uint64_t available = available_memory();
  if (available > 0) {
    limit.bytes = available;
    limit.source = "MemAvailable";
  }
  if (!max_memory.empty()) {
    const std::uint64_t given = parse_memory_size(max_memory);
    if (limit.bytes == 0 || given <= limit.bytes) {
      limit.bytes = given;
      limit.source = "--max-memory " + max_memory;
    }
  }
  return limit;
}

void require_memory(const MemoryEstimate& estimate, const MemoryLimit& limit,
                    const std::string& command) {
  if (limit.bytes == 0) return;
  DWPLAN_REQUIRE(
      estimate.bytes <= static_cast<double>(limit.bytes),
      command << " needs an estimated " << format_bytes(estimate.bytes) << " (" << estimate.detail
              << "), more than the limit " << format_bytes(static_cast<double>(limit.bytes)) << " ("
              << limit.source
              << "); nothing was built or written. To need less: " << estimate.advice
              << " (the model: apps/memory_estimate.hpp; `--max-memory none` skips this check)");
}

double peak_rss_bytes() {
  rusage usage{};
  if (getrusage(RUSAGE_SELF, &usage) != 0) return 0;
  return static_cast<double>(usage.ru_maxrss) * 1024.0;  // Linux: KiB
}

MemoryGuard::MemoryGuard(std::string command, const std::string& max_memory)
    : command_(std::move(command)), limit_(memory_limit(max_memory)) {}

void MemoryGuard::check(const MemoryEstimate& estimate) {
  estimate_ = estimate;
  require_memory(estimate, limit_, command_);
}

nlohmann::json MemoryGuard::json() const {
  const double peak = peak_rss_bytes();
  return {
      {"estimate_bytes", estimate_.bytes},
      {"estimate", estimate_.detail},
      {"limit_bytes", limit_.bytes},
      {"limit", limit_.source.empty() ? nlohmann::json(nullptr) : nlohmann::json(limit_.source)},
      {"peak_rss_bytes", peak},
      {"peak_over_estimate", estimate_.bytes > 0 ? peak / estimate_.bytes : 0.0}};
}

}  // namespace dwplan::cli
