// The quadrotor's outer loop: receding-horizon control on the Kronecker chain P̄ ⊗ P̃ driving the
// 12-D quadrotor's inner loop (paper Section VI-B).
#include "dwplan/quadrotor/quadrotor_outer_loop.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <optional>
#include <sstream>
#include <tuple>
#include <utility>

#include "dwplan/control/closed_loop.hpp"
#include "dwplan/error.hpp"
#include "dwplan/kernels/parallel.hpp"

namespace dwplan {

// ---- KroneckerOptimalPropagator -------------------------------------------------------------

KroneckerOptimalPropagator::KroneckerOptimalPropagator(const TransitionMatrix& P_bar,
                                                       const TransitionMatrix& P_tilde,
                                                       Eigen::VectorXd z, int threads)
    : z_(std::move(z)), threads_(threads) {
  DWPLAN_REQUIRE(threads >= 0,
                 "Kronecker optimal policy: threads = " << threads << " must be >= 0");
  DWPLAN_REQUIRE(P_bar.rows() == P_bar.cols() && P_tilde.rows() == P_tilde.cols(),
                 "Kronecker optimal policy: the factors must be square (P_bar is "
                     << P_bar.rows() << " x " << P_bar.cols() << ", P_tilde " << P_tilde.rows()
                     << " x " << P_tilde.cols() << ")");
  DWPLAN_REQUIRE(z_.size() == P_bar.rows() * P_tilde.rows(),
                 "Kronecker optimal policy: z has " << z_.size() << " entries, P_bar ⊗ P_tilde "
                                                    << P_bar.rows() * P_tilde.rows() << " states");
  for (Eigen::Index n = 0; n < z_.size(); ++n)
    DWPLAN_REQUIRE(std::isfinite(z_[n]) && z_[n] > 0, "Kronecker optimal policy: z["
                                                          << n << "] = " << z_[n]
                                                          << " must be finite and > 0 (floor the "
                                                             "desirability)");
  forward_ = {KroneckerFactor(P_bar), KroneckerFactor(P_tilde)};
  transposed_ = {forward_[0].transposed(), forward_[1].transposed()};
  pz_ = kronecker_apply(forward_, z_, threads_);
  for (Eigen::Index n = 0; n < pz_.size(); ++n)
    DWPLAN_REQUIRE(std::isfinite(pz_[n]) && pz_[n] > 0, "Kronecker optimal policy: (P z)["
                                                            << n << "] = " << pz_[n]
                                                            << " must be finite and > 0");
}

Eigen::VectorXd KroneckerOptimalPropagator::first_step(const Eigen::VectorXd& passive) const {
  DWPLAN_REQUIRE(passive.size() == z_.size(), "Kronecker optimal first step: the passive law has "
                                                  << passive.size() << " entries, z has "
                                                  << z_.size());
  for (Eigen::Index n = 0; n < passive.size(); ++n)
    DWPLAN_REQUIRE(std::isfinite(passive[n]) && passive[n] >= 0,
                   "Kronecker optimal first step: passive law entry "
                       << n << " = " << passive[n] << " must be finite and >= 0");
  Eigen::VectorXd out = passive.cwiseProduct(z_);
  double sum = 0;
  for (Eigen::Index n = 0; n < out.size(); ++n) sum += out[n];  // fixed order
  DWPLAN_REQUIRE(sum > 0 && std::isfinite(sum),
                 "Kronecker optimal first step: Σ p z = " << sum << " must be finite and > 0");
  out /= sum;
  return out;
}

Eigen::VectorXd KroneckerOptimalPropagator::step(const Eigen::VectorXd& p) const {
  DWPLAN_REQUIRE(p.size() == z_.size(), "Kronecker optimal step: the law has "
                                            << p.size() << " entries, z has " << z_.size());
  const Eigen::VectorXd scaled = p.cwiseQuotient(pz_);
  Eigen::VectorXd out = kronecker_apply(transposed_, scaled, threads_);
  out.array() *= z_.array();
  return out;
}

Eigen::VectorXd KroneckerOptimalPropagator::law_after(const Eigen::VectorXd& passive, int k) const {
  DWPLAN_REQUIRE(k >= 1, "Kronecker optimal law: k = " << k << " steps must be >= 1");
  Eigen::VectorXd p = first_step(passive);
  for (int i = 1; i < k; ++i) p = step(p);
  return p;
}

Eigen::VectorXd kronecker_passive_law(const PassiveTransitionModel& bar,
                                      const PassiveTransitionModel& tilde,
                                      const Eigen::Vector4d& planar) {
  DWPLAN_REQUIRE(planar.allFinite(), "Kronecker passive law: the planar state ("
                                         << planar.transpose() << ") must be finite");
  const auto axis_law = [](const PassiveTransitionModel& model, double r, double v,
                           const char* axis) {
    try {
      return model(Eigen::Vector2d(r, v));
    } catch (const InputError& e) {
      throw InputError(std::string("passive law of the ") + axis + " axis: " + e.what());
    }
  };
  const Eigen::SparseVector<double> pb = axis_law(bar, planar[0], planar[1], "x");
  const Eigen::SparseVector<double> pt = axis_law(tilde, planar[2], planar[3], "y");
  const Eigen::Index nt = tilde.chain().P.rows();
  Eigen::VectorXd out = Eigen::VectorXd::Zero(bar.chain().P.rows() * nt);
  for (Eigen::SparseVector<double>::InnerIterator a(pb); a; ++a)
    for (Eigen::SparseVector<double>::InnerIterator b(pt); b; ++b)
      out[a.index() * nt + b.index()] = a.value() * b.value();
  return out;
}

// ---- PlanarRegion, scenario -----------------------------------------------------------------

PlanarRegion PlanarRegion::box(Eigen::Vector2d lo, Eigen::Vector2d hi) {
  PlanarRegion r;
  r.shape = Shape::box;
  r.lo = lo;
  r.hi = hi;
  r.validate("box");
  return r;
}

PlanarRegion PlanarRegion::disk(Eigen::Vector2d center, double radius) {
  PlanarRegion r;
  r.shape = Shape::disk;
  r.center = center;
  r.radius = radius;
  r.validate("disk");
  return r;
}

void PlanarRegion::validate(const std::string& what) const {
  if (shape == Shape::box) {
    DWPLAN_REQUIRE(lo.allFinite() && hi.allFinite() && (lo.array() <= hi.array()).all(),
                   what << ": box lo = (" << lo.transpose() << "), hi = (" << hi.transpose()
                        << ") must be finite with lo <= hi");
  } else {
    DWPLAN_REQUIRE(shape == Shape::disk, what << ": unknown shape " << static_cast<int>(shape));
    DWPLAN_REQUIRE(center.allFinite() && std::isfinite(radius) && radius >= 0,
                   what << ": disk centre (" << center.transpose() << "), radius " << radius
                        << " must be finite with radius >= 0");
  }
}

bool PlanarRegion::contains(const Eigen::Vector2d& p) const {
  if (shape == Shape::box)
    return (p.array() >= lo.array()).all() && (p.array() <= hi.array()).all();
  return (p - center).squaredNorm() <= radius * radius;
}

double PlanarRegion::distance(const Eigen::Vector2d& p) const {
  if (shape == Shape::box) {
    const Eigen::Vector2d d = (lo - p).cwiseMax(p - hi).cwiseMax(0.0);
    return d.norm();
  }
  return std::max(0.0, (p - center).norm() - radius);
}

bool PlanarRegion::segment_meets(const Eigen::Vector2d& a, const Eigen::Vector2d& b) const {
  const Eigen::Vector2d d = b - a;
  if (shape == Shape::disk) {
    const double len2 = d.squaredNorm();
    const double t = len2 > 0 ? std::clamp((center - a).dot(d) / len2, 0.0, 1.0) : 0.0;
    return (a + t * d - center).squaredNorm() <= radius * radius;
  }
  // Slab test: the parameter interval [t0, t1] ⊂ [0, 1] inside both slabs.
  double t0 = 0, t1 = 1;
  for (int k = 0; k < 2; ++k) {
    if (d[k] == 0) {
      if (a[k] < lo[k] || a[k] > hi[k]) return false;
      continue;
    }
    double ta = (lo[k] - a[k]) / d[k], tb = (hi[k] - a[k]) / d[k];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
    if (t0 > t1) return false;
  }
  return true;
}

void QuadrotorScenario::validate(double arena_half_width) const {
  for (std::size_t i = 0; i < obstacles.size(); ++i)
    obstacles[i].validate("scenario '" + name + "': obstacle " + std::to_string(i));
  goal.validate("scenario '" + name + "': goal");
  DWPLAN_REQUIRE(start.allFinite() && start.cwiseAbs().maxCoeff() <= arena_half_width,
                 "scenario '" << name << "': start (" << start.transpose()
                              << ") must lie in the arena [-" << arena_half_width << ", "
                              << arena_half_width << "]^2");
  for (std::size_t i = 0; i < obstacles.size(); ++i)
    DWPLAN_REQUIRE(!obstacles[i].contains(start), "scenario '" << name << "': start ("
                                                               << start.transpose()
                                                               << ") is inside obstacle " << i);
  DWPLAN_REQUIRE(!goal.contains(start), "scenario '" << name << "': start (" << start.transpose()
                                                     << ") is already in the goal region");
}

const char* to_string(QuadrotorOutcome outcome) {
  switch (outcome) {
    case QuadrotorOutcome::goal:
      return "goal";
    case QuadrotorOutcome::obstacle:
      return "obstacle";
    case QuadrotorOutcome::left_arena:
      return "left_arena";
    case QuadrotorOutcome::timeout:
      return "timeout";
    case QuadrotorOutcome::planning_failed:
      return "planning_failed";
  }
  return "unknown";
}

std::ostream& operator<<(std::ostream& out, QuadrotorOutcome outcome) {
  return out << to_string(outcome);
}

// ---- Options ---------------------------------------------------------------------------------

namespace {

// n with |ratio − n| ≤ 1e-9 n, or −1.
long long whole_multiple(double value, double step) {
  const double ratio = value / step;
  const double n = std::round(ratio);
  if (n < 1 || std::abs(ratio - n) > 1e-9 * n) return -1;
  return static_cast<long long>(n);
}

}  // namespace

void QuadrotorLoopOptions::validate(double h) const {
  rhc.validate();
  DWPLAN_REQUIRE(std::isfinite(h) && h > 0, "quadrotor loop: h = " << h << " must be > 0");
  params.validate();
  gains.validate();
  sim.validate();
  const double tau = h * rhc.k_rhc;
  DWPLAN_REQUIRE(
      std::isfinite(replan_interval) && replan_interval > 0 && replan_interval <= tau * (1 + 1e-12),
      "QuadrotorLoopOptions.replan_interval = "
          << replan_interval << " must be in (0, tau = h k_rhc = " << tau << "]");
  DWPLAN_REQUIRE(whole_multiple(replan_interval, sim.dt) > 0,
                 "QuadrotorLoopOptions.replan_interval = "
                     << replan_interval << " must be a positive multiple of sim.dt = " << sim.dt);
  DWPLAN_REQUIRE(std::isfinite(command_step) && command_step > 0 &&
                     command_step <= replan_interval * (1 + 1e-12),
                 "QuadrotorLoopOptions.command_step = "
                     << command_step << " must be in (0, replan_interval = " << replan_interval
                     << "]");
  DWPLAN_REQUIRE(whole_multiple(command_step, sim.dt) > 0,
                 "QuadrotorLoopOptions.command_step = "
                     << command_step << " must be a positive multiple of sim.dt = " << sim.dt);
  DWPLAN_REQUIRE(std::isfinite(max_tilt) && max_tilt > 0 && max_tilt <= 1.2,
                 "QuadrotorLoopOptions.max_tilt = " << max_tilt << " must be in (0, 1.2] rad");
  DWPLAN_REQUIRE(std::isfinite(time_limit) && time_limit > 0 && time_limit / sim.dt <= 1e10,
                 "QuadrotorLoopOptions.time_limit = "
                     << time_limit << " must be > 0 and at most 1e10 steps of sim.dt = " << sim.dt);
  DWPLAN_REQUIRE(std::isfinite(altitude),
                 "QuadrotorLoopOptions.altitude = " << altitude << " must be finite");
  DWPLAN_REQUIRE(
      std::isfinite(noise_scale) && noise_scale >= 0,
      "QuadrotorLoopOptions.noise_scale = " << noise_scale << " must be finite and >= 0");
  DWPLAN_REQUIRE(record_every >= 1,
                 "QuadrotorLoopOptions.record_every = " << record_every << " must be >= 1");
  DWPLAN_REQUIRE(threads >= 0,
                 "QuadrotorLoopOptions.threads = " << threads << " must be >= 0 (0 = all cores)");
}

// ---- Plans, stats ----------------------------------------------------------------------------

Eigen::Vector2d QuadrotorPlan::control(double t) const {
  return Eigen::Vector2d(x_plan.control(t)[0], y_plan.control(t)[0]);
}

QuadrotorLoopStats quadrotor_loop_stats(const std::vector<QuadrotorRun>& runs) {
  QuadrotorLoopStats s;
  s.runs = static_cast<int>(runs.size());
  double sr = 0;
  for (const QuadrotorRun& r : runs) {
    sr += r.replans;
    switch (r.outcome) {
      case QuadrotorOutcome::goal:
        ++s.successes;
        break;
      case QuadrotorOutcome::obstacle:
        ++s.obstacles;
        break;
      case QuadrotorOutcome::left_arena:
        ++s.left_arena;
        break;
      case QuadrotorOutcome::timeout:
        ++s.timeouts;
        break;
      case QuadrotorOutcome::planning_failed:
        ++s.planning_failures;
        break;
    }
  }
  if (s.runs > 0) {
    s.success_rate = static_cast<double>(s.successes) / s.runs;
    s.mean_replans = sr / s.runs;
  }
  const auto goal = [](const QuadrotorRun& r) { return r.outcome == QuadrotorOutcome::goal; };
  std::tie(s.mean_time, s.std_time) = success_mean_std(runs, goal, &QuadrotorRun::time);
  std::tie(s.mean_path_length, s.std_path_length) =
      success_mean_std(runs, goal, &QuadrotorRun::path_length);
  return s;
}

// ---- QuadrotorOuterLoop ----------------------------------------------------------------------

QuadrotorOuterLoop::QuadrotorOuterLoop(const ReducedAxis& x_axis, const ReducedAxis& y_axis,
                                       const ReducedAxisOptions& axis_options,
                                       QuadrotorLoopOptions options)
    : x_axis_(x_axis), y_axis_(y_axis), axis_options_(axis_options), options_(std::move(options)) {
  axis_options_.validate();
  h_ = axis_options_.chain.h;
  options_.validate(h_);
  DWPLAN_REQUIRE(x_axis_.axis == QuadrotorAxis::x && y_axis_.axis == QuadrotorAxis::y,
                 "quadrotor outer loop: the axes must be x then y (got "
                     << to_string(x_axis_.axis) << ", " << to_string(y_axis_.axis) << ")");
  const Eigen::Index n_axis =
      static_cast<Eigen::Index>(axis_options_.positions) * axis_options_.velocities;
  for (const ReducedAxis* a : {&x_axis_, &y_axis_})
    DWPLAN_REQUIRE(a->chain.P.rows() == n_axis && a->chain.states.rows() == n_axis &&
                       a->chain.states.cols() == 2,
                   "quadrotor outer loop: the " << to_string(a->axis) << " axis has "
                                                << a->chain.P.rows()
                                                << " states, the options' grid " << n_axis);
  dyn_x_ = std::make_unique<DoubleIntegrator>(axis_gain(QuadrotorAxis::x, axis_options_.g),
                                              axis_options_.sigma);
  dyn_y_ = std::make_unique<DoubleIntegrator>(axis_gain(QuadrotorAxis::y, axis_options_.g),
                                              axis_options_.sigma);
  passive_x_ = std::make_unique<PassiveTransitionModel>(x_axis_.chain, *dyn_x_, nullptr,
                                                        axis_options_.chain);
  passive_y_ = std::make_unique<PassiveTransitionModel>(y_axis_.chain, *dyn_y_, nullptr,
                                                        axis_options_.chain);
  states_ = kronecker_states({x_axis_.chain.states, y_axis_.chain.states});
  replan_steps_ = static_cast<int>(whole_multiple(options_.replan_interval, options_.sim.dt));
  command_steps_ = static_cast<int>(whole_multiple(options_.command_step, options_.sim.dt));
}

double QuadrotorOuterLoop::sigma_velocity() const {
  return options_.noise_scale * axis_options_.g * axis_options_.sigma;
}

KroneckerOptimalPropagator QuadrotorOuterLoop::propagator(Eigen::VectorXd z) const {
  return KroneckerOptimalPropagator(x_axis_.chain.P, y_axis_.chain.P, std::move(z), 1);
}

QuadrotorPlan QuadrotorOuterLoop::plan(const KroneckerOptimalPropagator& policy,
                                       const Eigen::Vector4d& planar) const {
  DWPLAN_REQUIRE(policy.size() == states_.rows(), "quadrotor outer loop: the policy has "
                                                      << policy.size() << " states, the chain "
                                                      << states_.rows());
  const Eigen::VectorXd p0 = kronecker_passive_law(*passive_x_, *passive_y_, planar);
  Eigen::VectorXd law = policy.law_after(p0, options_.rhc.k_rhc);
  Eigen::Vector4d y_new = Eigen::Vector4d::Zero();
  for (Eigen::Index n = 0; n < law.size(); ++n)  // fixed order
    if (law[n] != 0) y_new += law[n] * states_.row(n).transpose();
  const double t = tau();
  ControlPlan px(*dyn_x_, Eigen::Vector2d(planar[0], planar[1]),
                 Eigen::Vector2d(y_new[0], y_new[1]), t);
  ControlPlan py(*dyn_y_, Eigen::Vector2d(planar[2], planar[3]),
                 Eigen::Vector2d(y_new[2], y_new[3]), t);
  return QuadrotorPlan{std::move(law), y_new, std::move(px), std::move(py)};
}

QuadrotorRun QuadrotorOuterLoop::run(const KroneckerOptimalPropagator& policy,
                                     const QuadrotorScenario& scenario, std::uint64_t seed) const {
  const double w = arena_half_width();
  scenario.validate(w);
  QuadrotorSimOptions so = options_.sim;
  so.sigma_velocity = sigma_velocity();
  so.seed = seed;
  QuadrotorState x0 = QuadrotorState::Zero();
  x0[QuadrotorIndex::x] = scenario.start.x();
  x0[QuadrotorIndex::y] = scenario.start.y();
  x0[QuadrotorIndex::z] = options_.altitude;
  QuadrotorSimulator sim(options_.params, options_.gains, so, x0);

  QuadrotorRun out;
  out.seed = seed;
  std::vector<double> rec;
  const auto record = [&](double t) {
    if (!options_.record_trajectory) return;
    const QuadrotorState& s = sim.state();
    rec.insert(rec.end(), {t, s[QuadrotorIndex::x], s[QuadrotorIndex::y], s[QuadrotorIndex::z],
                           s[QuadrotorIndex::vx], s[QuadrotorIndex::vy]});
  };
  const double dt = options_.sim.dt;
  const auto max_steps = static_cast<std::int64_t>(std::ceil(options_.time_limit / dt - 1e-9));
  std::optional<QuadrotorPlan> plan;
  std::int64_t plan_step = 0, i = 0;
  AttitudeCommand command;
  command.altitude = options_.altitude;
  Eigen::Vector2d pos = scenario.start;
  record(0.0);
  bool finished = false;
  while (!finished) {
    if (i >= max_steps) {
      out.outcome = QuadrotorOutcome::timeout;
      break;
    }
    if (i % replan_steps_ == 0) {
      try {
        const QuadrotorState& s = sim.state();
        const Eigen::Vector4d planar(s[QuadrotorIndex::x], s[QuadrotorIndex::vx],
                                     s[QuadrotorIndex::y], s[QuadrotorIndex::vy]);
        plan.emplace(this->plan(policy, planar));
      } catch (const InputError& e) {
        out.outcome = QuadrotorOutcome::planning_failed;
        out.message = e.what();
        break;
      }
      ++out.replans;
      plan_step = i;
    }
    if ((i - plan_step) % command_steps_ == 0) {
      const Eigen::Vector2d u = plan->control(static_cast<double>(i - plan_step) * dt);
      command.pitch = std::clamp(u[0], -options_.max_tilt, options_.max_tilt);
      command.roll = std::clamp(u[1], -options_.max_tilt, options_.max_tilt);
    }
    try {
      sim.advance(command, dt);
    } catch (const InputError& e) {  // left the model's domain (|φ| ≥ π/2, non-finite)
      out.outcome = QuadrotorOutcome::planning_failed;
      out.message = std::string("simulation: ") + e.what();
      ++i;
      break;
    }
    ++i;
    const QuadrotorState& s = sim.state();
    const Eigen::Vector2d next(s[QuadrotorIndex::x], s[QuadrotorIndex::y]);
    out.path_length += (next - pos).norm();
    for (std::size_t k = 0; k < scenario.obstacles.size() && !finished; ++k)
      if (scenario.obstacles[k].segment_meets(pos, next)) {
        out.outcome = QuadrotorOutcome::obstacle;
        out.message = "entered obstacle " + std::to_string(k);
        finished = true;
      }
    pos = next;
    if (finished) break;
    if (!(std::abs(pos.x()) <= w && std::abs(pos.y()) <= w)) {
      out.outcome = QuadrotorOutcome::left_arena;
      break;
    }
    if (scenario.goal.contains(pos)) {
      out.outcome = QuadrotorOutcome::goal;
      break;
    }
    if (i % options_.record_every == 0) record(static_cast<double>(i) * dt);
  }
  out.time = static_cast<double>(i) * dt;
  out.final_state = sim.state();
  if (options_.record_trajectory) {
    if (rec.empty() || rec[rec.size() - 6] != out.time) record(out.time);
    const auto rows = static_cast<Eigen::Index>(rec.size() / 6);
    out.trajectory = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 6, Eigen::RowMajor>>(
        rec.data(), rows, 6);
  }
  return out;
}

QuadrotorLoopResult QuadrotorOuterLoop::run_many(const KroneckerOptimalPropagator& policy,
                                                 const QuadrotorScenario& scenario, int n_runs,
                                                 std::uint64_t seed) const {
  DWPLAN_REQUIRE(n_runs >= 1, "quadrotor loop: n_runs = " << n_runs << " must be >= 1");
  scenario.validate(arena_half_width());
  const auto t0 = std::chrono::steady_clock::now();
  QuadrotorLoopResult result;
  result.runs.resize(static_cast<std::size_t>(n_runs));
  std::vector<std::exception_ptr> errors(static_cast<std::size_t>(n_runs));
  kernels::parallel_for_chunks(n_runs, 1, options_.threads, [&](std::int64_t b, std::int64_t e) {
    for (std::int64_t r = b; r < e; ++r) {
      try {
        result.runs[static_cast<std::size_t>(r)] =
            run(policy, scenario, run_seed(seed, static_cast<int>(r)));
      } catch (...) {
        errors[static_cast<std::size_t>(r)] = std::current_exception();
      }
    }
  });
  for (const std::exception_ptr& error : errors)
    if (error) std::rethrow_exception(error);
  result.stats = quadrotor_loop_stats(result.runs);
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return result;
}

}  // namespace dwplan
