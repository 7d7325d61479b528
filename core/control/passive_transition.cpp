// The passive transition from a continuous state to the samples (eq. approx_Gaussian), with the
// chain's exact rule: the row pieces of dwplan/kernels/truncated_gaussian.hpp, as the assembly.
#include "dwplan/control/passive_transition.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <vector>

#include "dwplan/error.hpp"
#include "dwplan/kernels/transition_assembly.hpp"
#include "dwplan/kernels/truncated_gaussian.hpp"

namespace dwplan {

namespace {

std::string format_state(const Eigen::VectorXd& x) {
  std::ostringstream out;
  out.precision(17);
  out << '(';
  for (Eigen::Index i = 0; i < x.size(); ++i) out << (i ? ", " : "") << x[i];
  out << ')';
  return out.str();
}

void check_setup(const MarkovChain& chain, const kernels::NeighbourIndex& index,
                 const Dynamics& dynamics, const World* world, const ChainOptions& options) {
  options.validate();
  const Eigen::Index n = chain.states.rows();
  const Eigen::Index d = chain.states.cols();
  DWPLAN_REQUIRE(n >= 1 && d >= 1 && d <= kMaxStateDim,
                 "passive transition: the chain has " << n << " states of dimension " << d);
  DWPLAN_REQUIRE(chain.P.rows() == n && chain.P.cols() == n,
                 "passive transition: P is " << chain.P.rows() << " x " << chain.P.cols() << " for "
                                             << n << " states");
  DWPLAN_REQUIRE(index.size() == n && index.dim() == d,
                 "passive transition: the neighbour index holds "
                     << index.size() << " points of dimension " << index.dim() << ", the chain "
                     << n << " of dimension " << d);
  DWPLAN_REQUIRE(dynamics.state_dim() == d, "passive transition: the dynamics' state_dim is "
                                                << dynamics.state_dim()
                                                << ", the states' dimension " << d);
  DWPLAN_REQUIRE(world == nullptr || world->dim() == d,
                 "passive transition: the world's dimension is "
                     << world->dim() << ", the states' dimension " << d);
  DWPLAN_REQUIRE(!options.importance_weights || chain.density.size() == n,
                 "passive transition: importance weights are on but chain.density has "
                     << chain.density.size() << " values for " << n << " states");
}

Eigen::SparseVector<double> transition_unchecked(const MarkovChain& chain,
                                                 const kernels::NeighbourIndex& index,
                                                 const Dynamics& dynamics, const World* world,
                                                 const ChainOptions& options,
                                                 const Eigen::VectorXd& x_cur) {
  const StateSet& x = index.points();
  const int d = static_cast<int>(x.cols());
  const Eigen::Index n = x.rows();
  DWPLAN_REQUIRE(x_cur.size() == d,
                 "passive transition: x_cur has " << x_cur.size() << " entries, expected " << d);
  DWPLAN_REQUIRE(x_cur.allFinite(),
                 "passive transition: x_cur = " << format_state(x_cur) << " is not finite");
  const Moments m = one_step_moments(dynamics, x_cur, options.h);
  double l[kMaxStateDim * kMaxStateDim];
  double cov[kMaxStateDim * kMaxStateDim];
  for (int r = 0; r < d; ++r)
    for (int c = 0; c < d; ++c) cov[r * d + c] = m.cov(r, c);
  std::copy(cov, cov + d * d, l);
  DWPLAN_REQUIRE(m.mean.allFinite() && kernels::cholesky_lower(l, d),
                 "passive transition: the one-step covariance at x_cur = "
                     << format_state(x_cur)
                     << " is not positive definite or its mean is not finite");

  const double r = options.mahalanobis_radius;
  const double r2 = r * r;
  std::vector<kernels::Neighbour> nb;
  index.radius_search(m.mean.data(), kernels::search_radius(cov, d, r), nb,
                      kernels::NeighbourIndex::Order::by_index);

  std::vector<int> cols;
  std::vector<double> vals;
  cols.reserve(nb.size());
  vals.reserve(nb.size());
  double qmin = std::numeric_limits<double>::infinity();
  for (const kernels::Neighbour& cand : nb) {
    const double* xm = x.row(cand.index).data();
    const double q = kernels::mahalanobis2(l, d, xm, m.mean.data());
    if (!(q <= r2)) continue;
    if (world != nullptr && !world->segment_free(x_cur.data(), xm)) continue;
    cols.push_back(cand.index);
    vals.push_back(q);
    qmin = std::min(qmin, q);
  }
  DWPLAN_REQUIRE(!cols.empty(), "passive transition: x_cur = "
                                    << format_state(x_cur)
                                    << " has no admissible sample (none within Mahalanobis radius "
                                    << r << " of its one-step mean with a collision-free segment; "
                                    << "is x_cur inside an obstacle or far from every sample?)");
  const double* dens = options.importance_weights ? chain.density.data() : nullptr;
  const kernels::GaussianRow g =
      kernels::normalize_gaussian_row(cols.data(), vals.data(), 0, cols.size(), qmin, dens);
  DWPLAN_REQUIRE(g.sum > 0 && std::isfinite(g.sum),
                 "passive transition: weight sum " << g.sum << " at x_cur = " << format_state(x_cur)
                                                   << " (density values must be positive)");
  Eigen::SparseVector<double> p(n);
  p.reserve(static_cast<Eigen::Index>(g.end));
  for (std::size_t k = 0; k < g.end; ++k) p.insertBack(cols[k]) = vals[k];
  return p;
}

}  // namespace

Eigen::SparseVector<double> passive_transition_from(const MarkovChain& chain,
                                                    const kernels::NeighbourIndex& index,
                                                    const Dynamics& dynamics, const World* world,
                                                    const ChainOptions& options,
                                                    const Eigen::VectorXd& x_cur) {
  check_setup(chain, index, dynamics, world, options);
  return transition_unchecked(chain, index, dynamics, world, options, x_cur);
}

PassiveTransitionModel::PassiveTransitionModel(const MarkovChain& chain, const Dynamics& dynamics,
                                               const World* world, const ChainOptions& options)
    : chain_(chain),
      dynamics_(dynamics),
      world_(world),
      options_(options),
      index_((validate_states(chain.states, "passive transition: chain states"), chain.states)) {
  check_setup(chain_, index_, dynamics_, world_, options_);
}

Eigen::SparseVector<double> PassiveTransitionModel::operator()(const Eigen::VectorXd& x_cur) const {
  return transition_unchecked(chain_, index_, dynamics_, world_, options_, x_cur);
}

}  // namespace dwplan
