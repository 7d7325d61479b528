#pragma once
// The memory guard of every subcommand (issue 16): before the long, memory-hungry stages a
// command estimates its peak resident memory from the sizes it already knows and refuses — an
// InputError (exit status 2) naming the estimate, the limit and what to change — when the estimate
// exceeds the limit, instead of being killed by the kernel hours later.
//
// The limit: `--max-memory SIZE` (every subcommand) and the machine's MemAvailable
// (/proc/meminfo), whichever is smaller; `--max-memory none` turns the guard off.
//
// The model (one place: memory_estimate.cpp's constants, each with the runs it was fitted to).
// With n states, k nonzeros per row of P (measured on a saved chain; estimated from the world's
// states by estimate_nnz_per_row before a chain is built), the estimated peak in bytes is
//   base            the process itself (libraries, thread pools)
//   chain           n (c_state + k c_nnz): sampling, the density, P and its assembly
//   tree localized  n k c_localized (the nested interpolative bases and their operators)
//   tree orthonormal n² c_dense (its first compressing level is dense: n × dim V_1, dim V_1 ∝ n)
//   solve           n k c_lu (the sparse LU of shift-invert and the balanced rounds' vectors)
//   plan            chain + orthonormal tree + solve (all alive at once)
//   fractal         chain + the tree of its basis + solve (+ the closed loop's copies: c_fractal)
//   quadrotor       a fixed figure: the command's sizes are fixed (2 axes of 200 states)
// Each run writes its estimate beside its measured peak (getrusage) in summary.json's "memory"
// entry, and tests/memory_guard_test.cmake checks that they agree within a factor of 2.
#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include <cstdint>
#include <string>

#include "dwplan/chain/dynamics.hpp"
#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/world/state_set.hpp"

namespace dwplan::cli {

/// A memory size as `--max-memory` takes it: a number (fractions allowed) and an optional unit,
/// B, KiB/MiB/GiB/TiB or K/M/G/T (powers of 1024), kB/MB/GB/TB (powers of 1000), case-insensitive
/// except that "b" alone is not accepted. InputError naming --max-memory and the text otherwise
/// (and for values ≤ 0, not finite, or beyond 2^60 bytes).
std::uint64_t parse_memory_size(const std::string& text);

/// "95.0 MiB", "4.80 GiB", "512 B": binary units, 3 significant digits.
std::string format_bytes(double bytes);

/// MemAvailable of /proc/meminfo in bytes; 0 when it cannot be read (the guard then uses
/// --max-memory alone).
std::uint64_t available_memory();

/// What a command is about to build.
struct ChainShape {
  std::int64_t states = 0;
  double nnz_per_row = 0;  ///< of P: exact for a saved chain, estimated before a build
  bool built = true;       ///< the chain is built by this run (false: read from --chain DIR)
};

/// Mean number of states within the chain's truncation ellipsoid (ChainOptions::
/// mahalanobis_radius around the one-step mean, covariance of one_step_moments) over up to 64
/// evenly spaced states: P's nonzeros per row before walls remove some (so an upper bound). A brute
/// force count, 64 · n distance evaluations, deterministic; ≥ 1.
double estimate_nnz_per_row(const StateSet& states, const Dynamics& dynamics,
                            const ChainOptions& options);

struct MemoryEstimate {
  double bytes = 0;    ///< the estimated peak resident set
  std::string detail;  ///< the model's terms, e.g. "chain 12.3 MiB + localized tree 80.1 MiB"
  std::string advice;  ///< what to change to need less (names the options)
};

MemoryEstimate chain_memory(const ChainShape& shape);
MemoryEstimate tree_memory(const ChainShape& shape, bool localized);
/// `dwplan solve`; `factorizes`: the solver runs a sparse LU (shift-invert; lanczos balances
/// with shift-invert).
MemoryEstimate solve_memory(const ChainShape& shape, bool factorizes);
/// `dwplan plan` with an orthonormal tree built (tree_loaded = false) or read from --tree.
MemoryEstimate plan_memory(const ChainShape& shape, bool tree_loaded);
/// `dwplan plan --tree` with a saved localized tree: the chain, the tree (counted as built, which
/// errs on the large side), its level's operators, and with `reference` the full solve.
MemoryEstimate galerkin_plan_memory(const ChainShape& shape, bool reference);
/// `dwplan fractal`: `states` = 5^depth × samples per room, the fractal chain's k.
MemoryEstimate fractal_memory(std::int64_t states, bool localized, bool tree_loaded);
MemoryEstimate quadrotor_memory();

/// The limit in force: min(--max-memory, MemAvailable), 0 = none (guard off). `max_memory` is the
/// option's text ("" = not given, "none" = off).
struct MemoryLimit {
  std::uint64_t bytes = 0;
  std::string source;  ///< "--max-memory 2GiB", "MemAvailable", or "" when off
};
MemoryLimit memory_limit(const std::string& max_memory);

/// Throws InputError "`command` needs an estimated X (detail), more than the limit Y (source);
/// advice" when estimate.bytes > limit.bytes (limit.bytes > 0). Otherwise returns.
void require_memory(const MemoryEstimate& estimate, const MemoryLimit& limit,
                    const std::string& command);

/// One command run's guard: parses --max-memory at construction (InputError for a bad value, so
/// the run is refused before any work), checks each estimate, and gives summary.json's "memory"
/// entry: the last estimate checked, the limit and this process's peak resident set so far
/// (getrusage ru_maxrss), so every run records how good the model was.
class MemoryGuard {
 public:
  MemoryGuard(std::string command, const std::string& max_memory);
  void check(const MemoryEstimate& estimate);  ///< require_memory; remembers the estimate
  nlohmann::json json() const;

 private:
  std::string command_;
  MemoryLimit limit_;
  MemoryEstimate estimate_;
};

/// Peak resident set of this process so far, in bytes (getrusage).
double peak_rss_bytes();

}  // namespace dwplan::cli
