// sample_free_states: seeded, platform-stable rejection sampling of states in a World's free
// space (the samples X the Markov chain is built on).
#include <algorithm>
#include <random>
#include <sstream>
#include <string>

#include <Eigen/Core>

#include "dwplan/error.hpp"
#include "dwplan/world/world.hpp"
#include "world_geometry.hpp"
#include "world_grid.hpp"

namespace dwplan {
namespace {

using detail::kMaxWorldDim;

std::string format_vector(const Eigen::VectorXd& v) {
  std::ostringstream out;
  out.precision(17);
  out << "[";
  for (Eigen::Index i = 0; i < v.size(); ++i) out << (i ? ", " : "") << v[i];
  out << "]";
  return out.str();
}

}  // namespace

StateSet sample_free_states(const World& world, std::int64_t n, std::uint64_t seed,
                            const Box* region) {
  const int d = world.dim();
  DWPLAN_REQUIRE(n >= 1, "sample_free_states: the number of states must be positive, got " << n);
  Box box = region ? *region : world.bounds();
  if (region) {
    const std::string problem = detail::box_problem(box, d);
    DWPLAN_REQUIRE(problem.empty(), "sample_free_states: sampling region: " << problem);
    for (int i = 0; i < d; ++i) {
      DWPLAN_REQUIRE(box.lo[i] >= world.bounds().lo[i] && box.hi[i] <= world.bounds().hi[i],
                     "sample_free_states: sampling region "
                         << format_vector(box.lo) << " … " << format_vector(box.hi)
                         << " is not inside the world bounds " << format_vector(world.bounds().lo)
                         << " … " << format_vector(world.bounds().hi));
    }
  }
  // Rejection sampling with a 53-bit uniform mapping of mt19937_64 (same bits on every
  // platform; std::uniform_real_distribution is not specified bit for bit).
  std::mt19937_64 rng(seed);
  StateSet states(n, d);
  const std::int64_t max_tries = std::max<std::int64_t>(1000000, 1000 * n);
  std::int64_t tries = 0, accepted = 0;
  double x[kMaxWorldDim];
  while (accepted < n) {
    DWPLAN_REQUIRE(tries < max_tries, "sample_free_states: only "
                                          << accepted << " of " << n << " states found free in "
                                          << tries
                                          << " draws; the free space is empty or too small");
    ++tries;
    for (int i = 0; i < d; ++i) {
      const double u = double(rng() >> 11) * 0x1.0p-53;
      x[i] = box.lo[i] + (box.hi[i] - box.lo[i]) * u;
    }
    if (!world.is_free(x)) continue;
    for (int i = 0; i < d; ++i) states(accepted, i) = x[i];
    ++accepted;
  }
  return states;
}

}  // namespace dwplan
