#pragma once
// Making an approximate desirability usable: ẑ_l = Φ_l w_l (Algorithm 2 line 10) is a projection
// and can have entries ≤ 0, where v̂ = −log ẑ is undefined. Far from the goal the true z is tiny
// (z ∝ e^{−v}; on the 2,500-state fractal task z spans 1 … 1.6e-5), so the projection error there
// easily exceeds z itself and changes its sign.
//
// Two policies, both after fixing the sign (Σ ẑ > 0) and scaling to max ẑ = 1:
//
//  - constant floor (floor_desirability): every entry below z_floor is raised to z_floor. Cheap,
//    but a region of floored states gets the constant value −log z_floor and no policy gradient
//    (e.g. v̂ = 27.6 where v ≤ 11).
//
//  - Bellman completion (complete_desirability, the planner's default): the set F of entries
//    below z_floor is re-solved from the linear Bellman equation (eq. lin_Bellman) with the other
//    entries K held fixed as boundary values:
//        λ̂ z_F = Q_F (P_FF z_F + P_FK ẑ_K)   ⇔   (λ̂ I − Q_F P_FF) z_F = Q_F P_FK ẑ_K,
//    one sparse factorization of size |F| (MMatrixSolver, planning/mmatrix_solver.hpp: the
//    Cholesky of the symmetrized matrix when a detailed-balance measure of P is given, else LU).
//    When λ̂ exceeds the Perron root of Q_F P_FF (always the case for λ̂ = λ, since a principal
//    submatrix of an irreducible nonnegative matrix has a smaller Perron root) the matrix is a
//    nonsingular M-matrix and z_F > 0 wherever F is connected to K. Entries the solve leaves ≤
//    z_floor or non-finite (a component of F with no path to K, or λ̂ below that Perron root) fall
//    back to the constant floor and are counted. Measured on the 2,500-state fractal task (see the
//    closing note of issue 4): RMS v error at level 4 (820 bases, 770 nonpositive entries) 9.05
//    → 1.75, level 5 3.44 → 0.48, level 9 3.76 → 0.62; levels without nonpositive entries are
//    unchanged; ≤ 35 ms per call.
//
// Either way v̂ = −log ẑ is finite and ≥ 0; never NaN or Inf.
#include <Eigen/Core>

#include <cstdint>
#include <vector>

#include "dwplan/chain/markov_chain.hpp"

namespace dwplan {

/// How entries of ẑ below the floor are treated (see the top of this header).
enum class NonpositivePolicy { constant_floor, bellman_completion };
const char* to_string(NonpositivePolicy policy);  ///< "constant_floor" or "bellman_completion"
/// Parses the names above; InputError listing them otherwise.
NonpositivePolicy parse_nonpositive_policy(const char* name);

/// A desirability made safe for logs by one of the policies above.
struct FlooredDesirability {
  Eigen::VectorXd z;             ///< max z = 1, min z ≥ floor
  Eigen::VectorXd v;             ///< −log z, finite, ≥ 0
  std::int64_t nonpositive = 0;  ///< entries of the raw vector that were ≤ 0
  std::int64_t floored = 0;      ///< entries left at the constant floor
  std::int64_t completed = 0;    ///< entries re-solved by the Bellman completion
  const char* method = "";       ///< the completion's factorization (MMatrixSolver::method)
};

/// The common first step: the sign fix (Σ ẑ > 0) and scaling to max ẑ = 1. InputError unless
/// z_floor is in (0, 1), z_raw is non-empty and finite and has a positive entry after the fix.
Eigen::VectorXd normalize_desirability(const Eigen::VectorXd& z_raw, double z_floor);

/// The common last step: entries of out.z below z_floor (or NaN) are raised to z_floor and
/// counted in out.floored; out.v = −log out.z.
void finish_floored(FlooredDesirability& out, double z_floor);

/// Constant floor. z_raw finite and not all ≤ 0 after the sign fix, z_floor in (0, 1), else
/// InputError.
FlooredDesirability floor_desirability(const Eigen::VectorXd& z_raw, double z_floor);

/// Bellman completion on the chain P with Q = diag(q_weights) (Task::weights()) and the
/// approximate eigenvalue lambda_hat (> 0). Same requirements as floor_desirability, plus sizes
/// matching P. `log_r`: log of a detailed-balance measure of P (r_n P_nm = r_m P_mn, |X|
/// entries; detect_reversibility), or empty: with it the solve is a Cholesky (same values to
/// round-off, ~3× faster at 62,500 states). Deterministic (serial assembly and factorization).
FlooredDesirability complete_desirability(const TransitionMatrix& P,
                                          const Eigen::VectorXd& q_weights, double lambda_hat,
                                          const Eigen::VectorXd& z_raw, double z_floor,
                                          const Eigen::VectorXd& log_r = Eigen::VectorXd());

/// Bellman completion on F = `region` ∪ {entries below z_floor}: the entries of the region are
/// re-solved from the linear Bellman equation with every other entry fixed, even where ẑ was
/// fine — a local full-resolution refinement of ẑ with the rest of the plan as boundary values
/// (LocalMethod::bellman_region of dwplan/local/local_planner.hpp). `region` has |X| entries
/// (nonzero = in the region) or is empty. The result is rescaled to max z = 1 after the solve.
FlooredDesirability complete_desirability_on(const TransitionMatrix& P,
                                             const Eigen::VectorXd& q_weights, double lambda_hat,
                                             const Eigen::VectorXd& z_raw,
                                             const std::vector<char>& region, double z_floor,
                                             const Eigen::VectorXd& log_r = Eigen::VectorXd());

/// Dispatches on `policy`.
FlooredDesirability apply_nonpositive_policy(NonpositivePolicy policy, const TransitionMatrix& P,
                                             const Eigen::VectorXd& q_weights, double lambda_hat,
                                             const Eigen::VectorXd& z_raw, double z_floor,
                                             const Eigen::VectorXd& log_r = Eigen::VectorXd());

}  // namespace dwplan
