#pragma once
// The Bellman completion of desirability_policy.hpp on a Kronecker chain P = F_0 ⊗ … ⊗ F_{K−1}
// (kronecker.hpp), without forming P: the same system
//     (λ̂ I − Q_F P_FF) z_F = Q_F P_FK ẑ_K,   F = region ∪ {entries of ẑ below z_floor}
// (optionally below a larger threshold, KroneckerCompletionOptions::resolve_below),
// solved matrix-free. A z_F is one Kronecker mat-vec of Q P (KroneckerOperator) on ẑ scattered to
// the |X| states with zeros off F, gathered back to F (the masking costs O(|X|) per product; the
// mat-vec costs 2 |X| · (nonzeros per factor row) for two sparse factors, ≈ 1 ms at 40,000
// states), and the right-hand side is one more mat-vec on ẑ with zeros on F.
//
// Solver: Eigen's BiCGSTAB (Eigen/IterativeLinearSolvers) on a matrix-free wrapper (Eigen's
// "matrix-free solvers" pattern), Jacobi-preconditioned with diag(A) = λ̂ − q_n P_nn (P_nn =
// Π_f F_f(i_f, i_f)), started from max(ẑ_F, 0) and restarted from its iterate (at most 3 passes,
// while each halves the verified residual: its recurrence residual drifts from the true one near
// 1e-12). If BiCGSTAB does not reach the tolerance (it can stall or break down on nonsymmetric
// systems), restarted GMRES (unsupported/Eigen/IterativeSolvers, restart 50) continues from its
// iterate with the remaining iteration budget. The residual
// ‖b − A z_F‖₂ / ‖b‖₂ is then verified with one more mat-vec: `status` is converged iff it is
// ≤ tolerance, never silently otherwise. When λ̂ exceeds the Perron root of Q_F P_FF (as for
// λ̂ = λ; see desirability_policy.hpp), A is a nonsingular M-matrix (its Jacobi splitting
// converges) and z_F > 0 where F is connected to K; the relative error of z_F is ≤ cond(A) ·
// tolerance. Below that root (e.g. a λ̂ that underestimates λ with F holding the goal) A is
// singular or indefinite: the solve may fail or return nonpositive entries, which are floored.
//
// The result follows complete_desirability_on exactly: sign fix and scaling to max ẑ = 1 first;
// solved entries that are non-finite or ≤ 0 are set to the constant floor (counted in
// `floored`), a result above 1 is rescaled to max z = 1, `completed` counts solved entries left
// ≥ z_floor. An unconverged solve keeps its (finite) iterate under the same rules and says so in
// `status` and `message`; a non-finite one floors all of F. Agrees with complete_desirability_on
// on the explicit kronecker_matrix norm-wise to the solver tolerance times cond(A) (tested with
// tolerance 1e-11 on small axis grids: |Δz| ≤ 1e-11 max z, |Δv| ≤ 1e-8 where z ≥ 1e-4). The
// residual is norm-wise, so entries within ~tolerance · ‖z_F‖ of z_floor may land on the other
// side of the floor than with the direct solve (measured on the 40,000-state benchmark task,
// |F| = 6,105: 598 vs 796 floored entries, the same v error where z ≥ 1e-3).
// Deterministic, bit-identical for any thread count (Eigen's vector reductions are serial; the
// mat-vecs follow kronecker.hpp). Cost at 40,000 states (bench/kronecker_benchmark.cpp,
// BM_Completion, loaded 2-core machine): 9–13 ms CPU for |F| = 2,183 … 6,105 (5 iterations),
// vs 7 ms … 380 ms CPU for UMFPACK on the explicit product (plus forming the product).
#include <Eigen/Core>

#include <cstdint>
#include <string>
#include <vector>

#include "dwplan/planning/desirability_policy.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "dwplan/quadrotor/kronecker.hpp"

namespace dwplan {

struct KroneckerCompletionOptions {
  /// Verified relative residual ‖b − A z_F‖₂ / ‖b‖₂ for `converged`, in (0, 1).
  double tolerance = 1e-10;
  /// Iterations in total (BiCGSTAB: two mat-vecs each; GMRES: one), ≥ 1.
  int max_iterations = 2000;
  double z_floor = 1e-12;  ///< floor of ẑ relative to max ẑ, in (0, 1)
  /// Also re-solve every entry below this share of max ẑ (after the sign fix), in [0, 1):
  /// F = region ∪ {ẑ < max(z_floor, resolve_below)}. 0 = only the entries below z_floor. A
  /// refinement that trusts ẑ only where it is large compared with the projection's error (see
  /// dwplan quadrotor --refine-below).
  double resolve_below = 0;
  int threads = 0;  ///< mat-vec threads, 0 = all cores; results do not depend on it
  /// Throws InputError naming the field, its value and the bound.
  void validate() const;
};

/// The completed desirability and how the solve went.
struct KroneckerCompletion {
  FlooredDesirability desirability;  ///< as complete_desirability_on
  /// converged: verified residual ≤ tolerance (also when there was nothing to solve);
  /// not_converged: the budget ran out (the iterate is used); numerical_issue: a non-finite
  /// iterate (F floored).
  EigenStatus status = EigenStatus::converged;
  std::string message;      ///< empty when converged
  std::string method;       ///< "none", "bicgstab/jacobi" or "bicgstab+gmres/jacobi"
  std::int64_t solved = 0;  ///< |F|
  std::int64_t iterations = 0;
  double residual = 0;  ///< verified relative residual (0 when |F| = 0)
  double seconds = 0;
};

/// Bellman completion on F = `region` ∪ {entries below max(z_floor, resolve_below)} for the chain P
/// = ⊗ chain_factors (square factors, e.g. {P̄, P̃}), Q = diag(q_weights), the approximate eigenvalue
/// lambda_hat
/// (> 0) and the raw projection z_raw (e.g. Φ_l w_l). `region` is empty or has one entry per
/// state (nonzero = re-solved even where ẑ is fine: a local full-resolution refinement with the
/// rest as boundary values). Throws InputError for sizes that do not match, a non-square
/// product, lambda_hat ≤ 0 or non-finite, weights < 0, and as floor_desirability for z_raw.
KroneckerCompletion complete_desirability_kronecker(
    const std::vector<KroneckerFactor>& chain_factors, const Eigen::VectorXd& q_weights,
    double lambda_hat, const Eigen::VectorXd& z_raw, const std::vector<char>& region,
    const KroneckerCompletionOptions& options);

}  // namespace dwplan
