// The passive transition from a continuous state to the samples (eq. approx_Gaussian), with the
// chain's exact rule (see kernels/src/transition_assembly.cpp).
#include "dwplan/control/passive_transition.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <vector>

#include "dwplan/error.hpp"
#include "dwplan/kernels/transition_assembly.hpp"

namespace dwplan {

namespace {

// The same in-place row-major Cholesky as the assembly kernel (so a row is reproduced bit for bit).
bool cholesky_lower(double* a, int d) {
  for (int j = 0; j < d; ++j) {
    double diag = a[j * d + j];
    for (int k = 0; k < j; ++k) diag -= a[j * d + k] * a[j * d + k];
    if (!(diag > 0) || !std::isfinite(diag)) return false;
    const double ljj = std::sqrt(diag);
    a[j * d + j] = ljj;
    for (int i = j + 1; i < d; ++i) {
      double s = a[i * d + j];
      for (int k = 0; k < j; ++k) s -= a[i * d + k] * a[j * d + k];
      a[i * d + j] = s / ljj;
    }
  }
  return true;
}

double whitened_norm2(const double* l, int d, double* v) {
  double q = 0;
  for (int i = 0; i < d; ++i) {
    double s = v[i];
    for (int k = 0; k < i; ++k) s -= l[i * d + k] * v[k];
    v[i] = s / l[i * d + i];
    q += v[i] * v[i];
  }
  return q;
}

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
  DWPLAN_REQUIRE(m.mean.allFinite() && cholesky_lower(l, d),
                 "passive transition: the one-step covariance at x_cur = "
                     << format_state(x_cur)
                     << " is not positive definite or its mean is not finite");

  const double r = options.mahalanobis_radius;
  const double r2 = r * r;
  const double radius =
      r * std::sqrt(kernels::max_eigenvalue_symmetric(cov, d)) * (1.0 + 1e-12);  // as the kernel
  std::vector<kernels::Neighbour> nb;
  index.radius_search(m.mean.data(), radius, nb, kernels::NeighbourIndex::Order::by_index);

  std::vector<int> cols;
  std::vector<double> vals;
  cols.reserve(nb.size());
  vals.reserve(nb.size());
  double qmin = std::numeric_limits<double>::infinity();
  double v[kMaxStateDim];
  for (const kernels::Neighbour& cand : nb) {
    const double* xm = x.row(cand.index).data();
    for (int i = 0; i < d; ++i) v[i] = xm[i] - m.mean[i];
    const double q = whitened_norm2(l, d, v);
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
  std::size_t k_out = 0;
  double sum = 0;
  for (std::size_t k = 0; k < cols.size(); ++k) {
    double weight = std::exp(-0.5 * (vals[k] - qmin));
    if (dens) weight /= dens[cols[k]];
    if (weight == 0) continue;
    cols[k_out] = cols[k];
    vals[k_out] = weight;
    sum += weight;
    ++k_out;
  }
  DWPLAN_REQUIRE(sum > 0 && std::isfinite(sum), "passive transition: weight sum "
                                                    << sum << " at x_cur = " << format_state(x_cur)
                                                    << " (density values must be positive)");
  Eigen::SparseVector<double> p(n);
  p.reserve(static_cast<Eigen::Index>(k_out));
  for (std::size_t k = 0; k < k_out; ++k) p.insertBack(cols[k]) = vals[k] / sum;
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
