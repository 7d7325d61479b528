#pragma once
// Phase (iii): balanced full-resolution solves, for values whose desirability z = e^{−v} spans
// more than double precision resolves (issue 14).
//
// An eigensolver resolves the Perron vector z of Q P (eq. lin_Bellman2) only to about 1e-13 of
// its largest entry, so v = −log z is noise beyond v ≈ 28 (and z underflows altogether beyond
// v ≈ 745). With a guess v₀ and D = diag(e^{−v₀}), the similar matrix
//   B = D⁻¹ Q P D,   B_nm = Q_n P_nm e^{v₀_n − v₀_m},
// has the same eigenvalue λ and the Perron vector s = D⁻¹ z = e^{−(v − v₀)}, whose range is small
// when v₀ ≈ v; then v = v₀ − log s. B is formed entry by entry in the log domain (it has P's
// pattern), so no e^{−v} over v's whole range is ever evaluated: an entry is P_nm times
// e^{−h q_n + v₀_n − v₀_m}, which involves neighbours only (at the solution the row sums of B
// are λ). Round 0 without initial_value is the plain solve, whose z itself may hold tiny noise;
// no later round has a number below ~1e-250 unless P does.
//
// balanced_solve() runs rounds: round 0 solves B for v₀ = BalancedOptions::initial_value (empty =
// 0, i.e. the plain solve of Q P), each later round takes the previous round's v as v₀. With s
// normalised by max s, in every round (each v in this round's gauge, where v = v₀ at max s):
//   - resolved: s_n ≥ resolve_threshold (τ); v = v₀ − log s. The stopping rules count these.
//   - measured: s_n ≥ guess_factor · τ (τ_g, default 1e-11); also v = v₀ − log s. Below τ this
//     is noisier, but it is only the next round's v₀, where an error of a few units costs
//     nothing (s then spans e^{±few}); throwing it away is what cost depth 6 its rounds.
//   - known: measured in an earlier round but not now (another region's s rose above theirs).
//     They keep their shape: v = v₀ + c, one offset c per connected group of them, never the
//     hop path below (which bends values known to be right). c ≥ −log τ_g (rule (a)); it ties
//     the group to this round's measured states through the hop path (b) in its outward
//     direction (away from the states of least q): from the group into the measured states if
//     the group reaches nearer the least-cost states than any measured state, else from the
//     measured states into the group, matched where the two meet.
//   - every other state gets the designed guess, the larger of
//     (a) v₀_n − log τ_g  — s_n below τ_g means v − v₀ is at least that much above its
//         minimum, and
//     (b) min over measured and known states m of v_m + α · hops(m → n)  — a multi-source
//         shortest path through the other states, one step per edge of P's pattern, with the
//         rate α the least-squares slope of v against the hop distance from the goal (the
//         minimum of v) over the outer half (in v) of the measured states. In a corridor v grows
//         linearly with the distance (z decays geometrically), and for a diffusion it grows
//         with the geodesic distance (the eikonal limit of the LMDP), so (b) is exact in the
//         limit and the next round only corrects the curvature.
// Why: an over-estimate by Δ in a region puts max s there and every state whose v₀ was right at
// e^{−Δ}. With Δ ≤ −log τ_g (25.3) they stay measured and the next round is exact; the old rule
// (only s ≥ τ counted, (a)/(b) for all others) lost the whole region for Δ > 20.7, and (b) from
// the small overshooting region then bent it, so the rounds alternated (depth 6: unresolved
// 1,557,447 → 154,686 → 1,559,983 → 453,839 → 1,559,681 → 0, 7 rounds; a corridor whose cost
// drops from 1.5 to 0.8 never settled). With the rules above no measured value is dropped and
// an under-estimate by Δ < 25.3 is measured in the next round (depth 6 now: unresolved
// 1,557,447 → 48,021, all measured → 0, 3 rounds; the corridor: 5 rounds, never rising).
// BalancedRound::overshoot marks a round whose measured states miss every known one. Rounds stop
// when the log-form Bellman certificate (bellman_certificate.hpp) of v has max |r| ≤
// certificate_tolerance, when every state was resolved and the range of log s is below
// range_tolerance (another round cannot improve on the solver's accuracy), or after max_rounds.
#include <Eigen/Core>

#include <cstdint>
#include <string>
#include <vector>

#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/planning/bellman_certificate.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "dwplan/planning/task.hpp"

namespace dwplan {

struct BalancedOptions {
  /// The options of every round's eigensolve (tolerance, budget, ...). eigen.start is used in
  /// round 0 without initial_value only; every other round starts from all ones (s ≈ 1 when
  /// v₀ ≈ v) smoothed by up to 100 power steps on B, until the Collatz–Wielandt bounds
  /// min (B x)_n / x_n ≤ λ ≤ max (B x)_n / x_n are within 1 % (shift_invert's first shift is the
  /// upper bound).
  EigenOptions eigen;
  /// Stop when the certificate's max |r| is at or below this (> 0).
  double certificate_tolerance = 1e-10;
  /// Stop when every state is resolved and max log s − min log s is at or below this (≥ 0).
  double range_tolerance = 1e-6;
  /// Rounds after round 0 (≥ 0).
  int max_rounds = 8;
  /// s_n ≥ resolve_threshold · max s counts as resolved (in (0, 1)). Shift-invert at residual
  /// 1e-13 was measured to flatten out at s ≈ 2e-12 – 4e-12 on the fractal chains (v stops at
  /// 26.3 / 27.0 at depths 3 / 4, where the certified values reach 32 / 95): its noise floor, so
  /// the default keeps three digits above it.
  double resolve_threshold = 1e-9;
  /// s_n ≥ guess_factor · resolve_threshold · max s is measured (in (0, 1]): even when not
  /// resolved, v₀_n − log s_n is the next round's v₀_n (see the top). As a guess an error of a
  /// few units is harmless, and the plain z's floor sits 2.6 – 23 times below the default 1e-11
  /// (3.8e-12 at depth 3, 4.3e-13 at depth 6), so such an s is right to within tens of percent.
  double guess_factor = 1e-2;
  /// v₀ of round 0 (size n, finite); empty = all zeros (round 0 is the plain solve of Q P).
  /// A coarser level's values, for instance.
  Eigen::VectorXd initial_value;
  /// Threads for B, the operator, the guess and the certificate (0 = all cores).
  int threads = 0;
  /// Throws InputError naming the field, its value and the bound (n = number of states).
  void validate(std::int64_t n) const;
};

/// What one round did.
struct BalancedRound {
  EigenStatus status = EigenStatus::not_converged;  ///< the eigensolve's status on B
  double lambda = 0;                                ///< its eigenvalue (that of Q P)
  double residual = 0;              ///< its verified residual ‖B s − λ s‖ / ‖s‖
  std::int64_t iterations = 0;      ///< its iterations (EigenResult::iterations)
  std::int64_t factorizations = 0;  ///< its LU factorizations (shift_invert only)
  double log_s_range = 0;           ///< max − min of log s over the resolved states
  std::int64_t unresolved = 0;      ///< states below the resolve threshold in this round
  std::int64_t measured = 0;        ///< of them, states measured (s ≥ guess_factor · threshold)
  std::int64_t kept = 0;            ///< known states that kept their shape (see the top)
  bool overshoot = false;           ///< no known state was measured (see the top)
  double slope = 0;                 ///< the rate α of the guess (0 if nothing was unresolved)
  double certificate_max = 0;       ///< max |r| of the round's v
  double certificate_rms = 0;       ///< RMS of r
  double solver_seconds = 0;        ///< the eigensolve
  double seconds = 0;               ///< the whole round (B, solve, guess, certificate)
};

struct BalancedResult {
  bool converged = false;             ///< certificate.max_abs ≤ certificate_tolerance
  Eigen::VectorXd v;                  ///< the values, min v = 0 (never e^{−v}: it may underflow)
  double lambda = 0;                  ///< the last round's eigenvalue
  BellmanCertificate certificate;     ///< of v
  std::vector<BalancedRound> rounds;  ///< round 0 first
  double seconds = 0;                 ///< wall time of the whole call
  std::string message;                ///< why it stopped (always set)
};

/// B = D⁻¹ Q P D for D = diag(e^{−v0}): B_nm = exp(−h q_n + log P_nm + v0_n − v0_m), P's
/// pattern (explicit zeros of P stay zero), rows built in parallel (bit-identical for any thread
/// count). Throws InputError for mismatched sizes, a non-finite v0, or a v0 so steep between two
/// neighbours that an entry overflows.
TransitionMatrix balanced_matrix(const TransitionMatrix& P, const Task& task,
                                 const Eigen::VectorXd& v0, int threads = 0);

/// The balanced rounds described at the top of this header, with the named solver on B (its
/// weights folded into B: the operator's weights are ones). Every solver accepts B (it is
/// nonnegative) except lanczos: B's reversibility measure is r e^{−2 v₀} / Q, which underflows
/// exactly when balancing is needed, so lanczos throws InputError here. Throws InputError for bad
/// sizes, task or options; numerical trouble ends the rounds early with converged = false and the
/// message saying why.
BalancedResult balanced_solve(PerronSolver solver, const TransitionMatrix& P, const Task& task,
                              const BalancedOptions& options = {});

/// Whether a plain solution z (positive, e.g. EigenResult::z) needs balancing: true when
/// min z < resolve_threshold · max z, i.e. its v = −log z spans more than an eigensolver in
/// double resolves (see BalancedOptions::resolve_threshold; a plain z of the fractal chains at
/// depth ≥ 3 spans ~e^{−26}, noise below ~e^{−21}). bellman_certificate() of −log z says how
/// wrong such a z is.
bool needs_balancing(const Eigen::VectorXd& z, double resolve_threshold = 1e-9);

}  // namespace dwplan
