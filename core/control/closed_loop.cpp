// The closed loop: receding-horizon control of the SDE by seeded Euler–Maruyama (Section V).
#include "dwplan/control/closed_loop.hpp"

#include <chrono>
#include <cmath>
#include <exception>
#include <memory>
#include <optional>
#include <random>
#include <tuple>
#include <utility>

#include "dwplan/error.hpp"
#include "dwplan/kernels/parallel.hpp"

namespace dwplan {

namespace {

// Standard normal variates from mt19937_64 by the Box–Muller transform on 53-bit uniforms
// (independent of the standard library's distribution implementations).
class NormalSource {
 public:
  explicit NormalSource(std::uint64_t seed) : rng_(seed) {}
  double next() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    constexpr double kTwoPi = 6.283185307179586476925286766559;
    const double u1 = (static_cast<double>(rng_() >> 11) + 1.0) * 0x1.0p-53;  // (0, 1]
    const double u2 = static_cast<double>(rng_() >> 11) * 0x1.0p-53;          // [0, 1)
    const double r = std::sqrt(-2.0 * std::log(u1));
    spare_ = r * std::sin(kTwoPi * u2);
    has_spare_ = true;
    return r * std::cos(kTwoPi * u2);
  }

 private:
  std::mt19937_64 rng_;
  double spare_ = 0;
  bool has_spare_ = false;
};

bool same_values(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  if (a.size() != b.size()) return false;
  for (Eigen::Index i = 0; i < a.size(); ++i)
    if (!(a[i] == b[i])) return false;
  return true;
}

}  // namespace

const char* to_string(ClosedLoopOutcome outcome) {
  switch (outcome) {
    case ClosedLoopOutcome::goal:
      return "goal";
    case ClosedLoopOutcome::collision:
      return "collision";
    case ClosedLoopOutcome::timeout:
      return "timeout";
    case ClosedLoopOutcome::planning_failed:
      return "planning_failed";
  }
  return "unknown";
}

std::ostream& operator<<(std::ostream& out, ClosedLoopOutcome outcome) {
  return out << to_string(outcome);
}

const char* to_string(CollisionPolicy policy) {
  return policy == CollisionPolicy::fail ? "fail" : "stay";
}

void ClosedLoopOptions::validate(double h) const {
  rhc.validate();
  DWPLAN_REQUIRE(std::isfinite(h) && h > 0, "closed loop: h = " << h << " must be finite and > 0");
  DWPLAN_REQUIRE(substeps >= 1 && substeps <= 100000,
                 "ClosedLoopOptions.substeps = " << substeps << " must be in 1..100000");
  const double tau = h * rhc.k_rhc;
  const double dt = h / substeps;
  DWPLAN_REQUIRE(std::isfinite(replan_interval) && replan_interval >= 0 &&
                     replan_interval <= tau * (1 + 1e-12),
                 "ClosedLoopOptions.replan_interval = " << replan_interval
                                                        << " must be in [0, tau = h k_rhc = " << tau
                                                        << "] (0 = h)");
  if (replan_interval > 0) {
    const double ratio = replan_interval / dt;
    DWPLAN_REQUIRE(ratio >= 1 - 1e-9 && std::abs(ratio - std::round(ratio)) <= 1e-9 * ratio,
                   "ClosedLoopOptions.replan_interval = " << replan_interval
                                                          << " must be a positive multiple of "
                                                             "the substep dt = h / substeps = "
                                                          << dt);
  }
  DWPLAN_REQUIRE(std::isfinite(time_limit) && time_limit > 0,
                 "ClosedLoopOptions.time_limit = " << time_limit << " must be finite and > 0");
  DWPLAN_REQUIRE(
      time_limit / dt <= 1e12,
      "ClosedLoopOptions.time_limit = " << time_limit << " is more than 1e12 substeps of " << dt);
  DWPLAN_REQUIRE(record_every >= 1,
                 "ClosedLoopOptions.record_every = " << record_every << " must be >= 1");
  DWPLAN_REQUIRE(std::isfinite(noise_scale) && noise_scale >= 0,
                 "ClosedLoopOptions.noise_scale = " << noise_scale << " must be finite and >= 0");
  DWPLAN_REQUIRE(collision == CollisionPolicy::fail || collision == CollisionPolicy::stay,
                 "ClosedLoopOptions.collision = " << static_cast<int>(collision)
                                                  << " is not a CollisionPolicy");
  DWPLAN_REQUIRE(threads >= 0,
                 "ClosedLoopOptions.threads = " << threads << " must be >= 0 (0 = all cores)");
}

PolicyFactory fixed_policy(Eigen::VectorXd z) {
  auto shared = std::make_shared<const Eigen::VectorXd>(std::move(z));
  return [shared](int) -> DesirabilityHook {
    return [shared](const Eigen::VectorXd&, int) -> const Eigen::VectorXd& { return *shared; };
  };
}

PolicyFactory periodic_policy(std::function<Eigen::VectorXd(const Eigen::VectorXd& x_cur)> replan,
                              int every) {
  DWPLAN_REQUIRE(static_cast<bool>(replan), "periodic policy: the replan function is empty");
  DWPLAN_REQUIRE(every >= 1, "periodic policy: every = " << every << " must be >= 1");
  auto shared = std::make_shared<const std::function<Eigen::VectorXd(const Eigen::VectorXd&)>>(
      std::move(replan));
  return [shared, every](int) -> DesirabilityHook {
    auto z = std::make_shared<Eigen::VectorXd>();
    return [shared, every, z](const Eigen::VectorXd& x, int index) -> const Eigen::VectorXd& {
      if (index % every == 0 || z->size() == 0) *z = (*shared)(x);
      return *z;
    };
  };
}

std::function<bool(const Eigen::VectorXd&)> goal_box(Box box) {
  DWPLAN_REQUIRE(box.lo.size() == box.hi.size() && box.lo.size() >= 1,
                 "goal box: lo has " << box.lo.size() << " values, hi " << box.hi.size());
  return [box = std::move(box)](const Eigen::VectorXd& x) {
    return x.size() == box.lo.size() && box.contains(x.data());
  };
}

std::function<bool(const Eigen::VectorXd&)> goal_ball(Eigen::VectorXd center, double radius) {
  DWPLAN_REQUIRE(center.size() >= 1 && center.allFinite(), "goal ball: the centre must be finite");
  DWPLAN_REQUIRE(std::isfinite(radius) && radius >= 0,
                 "goal ball: radius = " << radius << " must be finite and >= 0");
  return [center = std::move(center), r2 = radius * radius](const Eigen::VectorXd& x) {
    return x.size() == center.size() && (x - center).squaredNorm() <= r2;
  };
}

ClosedLoopStats closed_loop_stats(const std::vector<ClosedLoopRun>& runs) {
  ClosedLoopStats s;
  s.runs = static_cast<int>(runs.size());
  double contacts = 0;
  for (const ClosedLoopRun& r : runs) {
    contacts += static_cast<double>(r.contacts);
    switch (r.outcome) {
      case ClosedLoopOutcome::goal:
        ++s.successes;
        break;
      case ClosedLoopOutcome::collision:
        ++s.collisions;
        break;
      case ClosedLoopOutcome::timeout:
        ++s.timeouts;
        break;
      case ClosedLoopOutcome::planning_failed:
        ++s.planning_failures;
        break;
    }
  }
  if (s.runs > 0) {
    s.success_rate = static_cast<double>(s.successes) / s.runs;
    s.mean_contacts = contacts / s.runs;
  }
  const auto goal = [](const ClosedLoopRun& r) { return r.outcome == ClosedLoopOutcome::goal; };
  std::tie(s.mean_time, s.std_time) = success_mean_std(runs, goal, &ClosedLoopRun::time);
  std::tie(s.mean_cost, s.std_cost) = success_mean_std(runs, goal, &ClosedLoopRun::cost);
  s.mean_control_cost = success_mean_std(runs, goal, &ClosedLoopRun::control_cost).first;
  return s;
}

std::uint64_t run_seed(std::uint64_t seed, int index) {
  std::uint64_t z = seed + static_cast<std::uint64_t>(index) * 0x9E3779B97F4A7C15ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

ClosedLoopSimulator::ClosedLoopSimulator(const PassiveTransitionModel& passive,
                                         ClosedLoopOptions options)
    : passive_(passive), options_(std::move(options)) {
  const double h = passive_.options().h;
  options_.validate(h);
  dt_ = h / options_.substeps;
  if (options_.replan_interval == 0) {
    replan_every_ = options_.substeps;
  } else {
    replan_every_ = static_cast<int>(std::llround(options_.replan_interval / dt_));
  }
  tau_r_ = replan_every_ * dt_;
}

ClosedLoopRun ClosedLoopSimulator::run(const Eigen::VectorXd& x0, const DesirabilityHook& policy,
                                       const ClosedLoopTask& task, std::uint64_t seed) const {
  const Dynamics& dyn = passive_.dynamics();
  const World* world = passive_.world();
  const int d = dyn.state_dim();
  const int m = dyn.input_dim();
  DWPLAN_REQUIRE(x0.size() == d && x0.allFinite(),
                 "closed loop: x0 has " << x0.size() << " entries (expected " << d << ", finite)");
  DWPLAN_REQUIRE(world == nullptr || world->is_free(x0.data()),
                 "closed loop: the start state x0 is not collision-free");
  DWPLAN_REQUIRE(static_cast<bool>(policy), "closed loop: the policy hook is empty");
  DWPLAN_REQUIRE(static_cast<bool>(task.goal) && static_cast<bool>(task.q),
                 "closed loop: the task needs a goal predicate and a cost q");

  const double sigma = dyn.sigma();
  const double noise = options_.noise_scale * sigma * std::sqrt(dt_);
  const double inv_two_sigma2 = 1.0 / (2.0 * sigma * sigma);
  const auto max_substeps = static_cast<std::int64_t>(std::ceil(options_.time_limit / dt_ - 1e-9));

  ClosedLoopRun out;
  out.seed = seed;
  NormalSource normal(seed);
  std::vector<double> rec_x, rec_t;
  auto record = [&](const Eigen::VectorXd& x, double t) {
    if (!options_.record_trajectory) return;
    rec_x.insert(rec_x.end(), x.data(), x.data() + d);
    rec_t.push_back(t);
  };

  Eigen::VectorXd x = x0, x_new(d), u(m), xi(m);
  std::optional<OptimalPropagator> propagator;
  std::optional<RecedingHorizonPlan> plan;
  std::int64_t plan_step = 0;
  std::int64_t i = 0;
  double t = 0;
  record(x, t);
  bool finished = false;
  if (task.goal(x)) {
    out.outcome = ClosedLoopOutcome::goal;
    finished = true;
  }
  while (!finished) {
    if (i >= max_substeps) {
      out.outcome = ClosedLoopOutcome::timeout;
      break;
    }
    if (i % replan_every_ == 0) {
      // A bad z is the caller's error (thrown); a state the controller cannot plan from ends
      // the run.
      const Eigen::VectorXd& z = policy(x, out.replans);
      if (!propagator || !same_values(z, propagator->z()))
        propagator.emplace(passive_.chain().P, z);
      try {
        plan.emplace(plan_receding_horizon(passive_, *propagator, x, options_.rhc));
      } catch (const InputError& e) {
        out.outcome = ClosedLoopOutcome::planning_failed;
        out.message = e.what();
        break;
      }
      ++out.replans;
      plan_step = i;
    }
    plan->control.control(static_cast<double>(i - plan_step) * dt_, u);
    for (int k = 0; k < m; ++k) xi[k] = normal.next();
    const Eigen::VectorXd f = dyn.drift(x);
    const Eigen::MatrixXd g = dyn.input_matrix(x);
    x_new = x + f * dt_ + g * (u * dt_ + noise * xi);
    const double qx = task.q(x);
    const double uc = u.squaredNorm() * inv_two_sigma2 * dt_;
    out.cost += qx * dt_ + uc;
    out.control_cost += uc;
    ++i;
    t = static_cast<double>(i) * dt_;
    DWPLAN_REQUIRE(x_new.allFinite(), "closed loop: the state became non-finite at t = " << t);
    if (world != nullptr && !world->segment_free(x.data(), x_new.data())) {
      if (options_.collision == CollisionPolicy::fail) {
        out.outcome = ClosedLoopOutcome::collision;
        out.collisions = 1;
        out.collision_state = x_new;
        break;
      }
      ++out.contacts;  // stay: discard the substep
    } else {
      x.swap(x_new);
    }
    if (task.goal(x)) {
      out.outcome = ClosedLoopOutcome::goal;
      break;
    }
    if (i % options_.record_every == 0) record(x, t);
  }
  out.time = t;
  out.substeps = i;
  out.final_state = x;
  if (options_.record_trajectory) {
    if (rec_t.empty() || rec_t.back() != t) record(x, t);
    const auto rows = static_cast<Eigen::Index>(rec_t.size());
    out.trajectory = Eigen::Map<const StateSet>(rec_x.data(), rows, d);
    out.times = Eigen::Map<const Eigen::VectorXd>(rec_t.data(), rows);
  }
  return out;
}

ClosedLoopResult ClosedLoopSimulator::run_many(const Eigen::VectorXd& x0,
                                               const PolicyFactory& factory,
                                               const ClosedLoopTask& task, int n_runs,
                                               std::uint64_t seed) const {
  DWPLAN_REQUIRE(n_runs >= 1, "closed loop: n_runs = " << n_runs << " must be >= 1");
  DWPLAN_REQUIRE(static_cast<bool>(factory), "closed loop: the policy factory is empty");
  const auto t0 = std::chrono::steady_clock::now();
  ClosedLoopResult result;
  result.runs.resize(static_cast<std::size_t>(n_runs));
  std::vector<std::exception_ptr> errors(static_cast<std::size_t>(n_runs));
  kernels::parallel_for_chunks(n_runs, 1, options_.threads, [&](std::int64_t b, std::int64_t e) {
    for (std::int64_t r = b; r < e; ++r) {
      try {
        const int ri = static_cast<int>(r);
        const DesirabilityHook hook = factory(ri);
        result.runs[static_cast<std::size_t>(r)] = run(x0, hook, task, run_seed(seed, ri));
      } catch (...) {
        errors[static_cast<std::size_t>(r)] = std::current_exception();
      }
    }
  });
  for (const std::exception_ptr& error : errors)  // the lowest-index run's error, if any
    if (error) std::rethrow_exception(error);
  result.stats = closed_loop_stats(result.runs);
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return result;
}

}  // namespace dwplan
