#pragma once
// Parameters of `dwplan fractal` (paper Section VI-A) with the paper's values as defaults.
//
// Every parameter is a command-line option and a key of the optional `--config FILE.json` (one
// JSON object; the key is the option's name without "--" and with '_' for '-', e.g.
// "samples_per_room" for --samples-per-room). Options given on the command line override the
// file, which overrides the defaults. Unknown keys, values of the wrong JSON type and
// out-of-range values are rejected with an InputError naming the file, the key, the value and
// the bound.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace dwplan::cli {

struct FractalConfig {
  // Phase (i): the world, its samples and the Markov chain.
  /// Fractal depth L, 5^L rooms; 1 … 4 (paper: 2). Depth 4 (62,500 states) was measured at
  /// 5.0 GiB peak RSS (localized tree 164 s, its file 1.6 GB); depth 5 is not offered (its
  /// localized tree alone takes 481 s and 12 GiB, bench/localized_tree_benchmark).
  int depth = 2;
  int samples_per_room = 100;  ///< 4 … 2000 (paper: 100, so 2,500 states)
  std::uint64_t seed = 1;      ///< sampling seed
  double h = 0.01;             ///< time step, (0, 1] (paper: 0.01)
  double sigma = 1.0;          ///< noise level σ, (0, 100] (paper: 1)
  double radius = 3.0;         ///< Gaussian truncation radius (Mahalanobis), [1, 10]
  // Phase (ii): the diffusion wavelet tree.
  double eps = 1e-6;                    ///< QR precision ε, [1e-12, 0.5] (paper: 1e-6)
  std::string engine = "gram-schmidt";  ///< "gram-schmidt" or "spqr"
  /// The tree's basis: "orthonormal" (DiffusionWaveletTree, eps and engine above), "localized"
  /// (LocalizedTree with LocalizedTreeOptions' defaults; eps and engine do not apply) or "auto":
  /// orthonormal at depth ≤ 2, localized at depth ≥ 3 (the orthonormal tree's first compressing
  /// level is dense, so it cannot be built above ≈ 2,500 states).
  std::string basis = "auto";
  // Phase (iii): the full-resolution reference.
  /// Balanced solve of the reference (balanced_solve.hpp): "on", "off" or "auto" (balance when the
  /// plain solution spans more than double precision resolves, needs_balancing: depth ≥ 3).
  std::string balanced = "auto";
  // Phase (iii): global planning.
  /// Output level l of the global plan, 0 … 40 (paper: 8). On the orthonormal tree it is used as
  /// given (default 8). On the localized tree the Galerkin planner runs at the room level (the
  /// first level with |X_j| ≤ 2 × rooms, paper Fig. 2) unless `level` was set explicitly (option
  /// or config file, level_given); the level the run planned at is what summary.json reports.
  int level = 8;
  /// Whether `level` came from the command line or the config file (not a key of its own).
  bool level_given = false;
  std::string solver = "power";  ///< level solver: "power" or "arnoldi"
  double tolerance = 1e-8;       ///< residual per level, (0, 1e-2]
  int dense_max_size = 400;      ///< levels with |X_j| ≤ this are solved densely, 0 … 3000
  /// Levels of v̂ drawn beside v (Fig. 3); 1 … 4 levels, each 0 … 40 (paper: 8 and 12).
  std::vector<int> figure_levels = {8, 12};
  // Phase (iv): local planning (Algorithm 3).
  /// Occupancy horizon k_LP in steps, 1 … 2^20: a multiple of 2^l. Default 256 = 2^8, one
  /// compressed step at the paper's l = 8 (2.56 s at h = 0.01): measured on the depth-2 task, the
  /// Bellman-region local plan cuts the occupancy-weighted error 58 % at 256, 8 % at 1024.
  int k_lp = 256;
  /// Stationary refinement (LocalPlanOptions::stationary_share), [0, 0.5]: the share of the states
  /// re-solved at full resolution where the optimal chain settles (the goal room), once per global
  /// plan, before the robot's region. Default 0.04 (100 states): measured on the depth-2 task, it
  /// takes the global + local closed-loop cost ratio from 1.25 to ≤ 1.10 (issue 5's closing note).
  double stationary_share = 0.04;
  /// The robot's Bellman region holds at most this share of the states, (0, 1]
  /// (LocalPlanOptions::max_region_share; on the localized tree BellmanRegionOptions::
  /// max_region_share). 0.06 so that with stationary_share the local plan adds at most 10 % of
  /// |X|.
  double region_share = 0.06;
  // Phase (v): receding-horizon control and the closed loop.
  int k_rhc = 10;              ///< horizon k_RHC in steps, 1 … 10000 (τ = h k_RHC; default 10)
  double tau_r = 0.05;         ///< re-planning period τ_r, (0, h k_RHC] (default 0.05)
  int runs = 100;              ///< closed-loop runs per policy, 1 … 100000 (default 100)
  std::uint64_t run_seed = 1;  ///< seed of the closed-loop noise
  /// Simulated seconds a run may take, [0, 1e5]; 0 = auto: max(120, 8 s × the door hops from the
  /// start room to the goal room), so 120 s at depths 1–2 (8 hops at depth 2), 208 s at depth 3
  /// (26 hops), 640 s at depth 4 (80 hops). Measured with the certified v: at depth 3 a 120 s
  /// limit timed out 34 of 100 runs; at depth 4 the time to goal was 361 ± 61 s (4.5 s per hop).
  double time_limit = 0;
  /// What a substep crossing a wall does in the closed loop (ClosedLoopOptions::collision):
  /// "stay" (default: the substep is discarded and counted as a wall contact — the chain's own
  /// wall model, whose transitions across walls are removed) or "fail" (the run ends as a
  /// collision). With σ = 1 in rooms 0.9 wide the noise alone reaches a wall within 0.2 s on
  /// average, so under "fail" no policy succeeds (measured 0/100, full resolution included).
  std::string collision = "stay";
  /// The simulated noise is noise_scale · σ, [0, 10] (ClosedLoopOptions::noise_scale); the
  /// planner and the controller keep σ. Default 1: the model's SDE.
  double noise_scale = 1.0;
  /// A second closed-loop experiment in which a wall contact ends the run (collision = fail) for
  /// all three policies, at simulated noise strict_noise_scale · σ, [0, 10]; 0 = skipped.
  double strict_noise_scale = 0.25;
  // Output.
  std::string format = "png";  ///< figure format: "png", "svg" or "pdf"

  /// Throws InputError naming the key, its value and the bound (`source` prefixes the message,
  /// e.g. the config file's name or "option").
  void validate(const std::string& source = "option") const;

  /// All parameters as a JSON object (the same keys as the config file; apply_json round-trips).
  nlohmann::json to_json() const;

  /// Sets the keys present in `object` (a JSON object); unknown keys and wrong types throw
  /// InputError naming `source` and the key. Does not check ranges (validate() does).
  void apply_json(const nlohmann::json& object, const std::string& source);
};

/// Reads a config file: a JSON object of FractalConfig keys. Syntax errors name the file, line
/// and column; the result is validated.
FractalConfig read_fractal_config(const std::string& path, FractalConfig base = {});

/// The keys a config file may hold, in documentation order.
std::vector<std::string> fractal_config_keys();

/// Binds every parameter to a command-line option of `command` and adds --config FILE. After
/// parsing, call resolve() for the final configuration.
class FractalOptionBinding {
 public:
  explicit FractalOptionBinding(CLI::App& command);
  /// Defaults ← config file (if --config was given) ← options given on the command line; then
  /// validated. InputError names the key (and file), value and bound.
  FractalConfig resolve() const;

 private:
  CLI::App* command_;
  std::shared_ptr<FractalConfig> cli_;  // values as parsed from the command line
  std::shared_ptr<std::string> config_path_;
};

}  // namespace dwplan::cli
