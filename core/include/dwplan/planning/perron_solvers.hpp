#pragma once
// Phase (iii): full-resolution solvers for the top eigenpair of Q P (paper eq. lin_Bellman2),
//   λ z = Q P z,   z > 0 (the Perron vector of a nonnegative matrix),
// the baselines a user would otherwise pick (MATLAB/SciPy `eigs`, power iteration), and the exact
// shift-invert reference.
//
// Every solver returns an EigenResult whose residual ‖A z − λ z‖₂ / ‖z‖₂ is recomputed by dwplan
// from the returned (λ, z) — never copied from a library's own estimate — and whose status says
// whether that residual met the tolerance. A solver never hands back a vector that is silently
// wrong: a non-converged run says so, and a vector that is not (numerically) a Perron vector is
// reported as numerical_issue.
//
// Perron post-processing (EigenOptions::perron, on by default; off for compressed operators whose
// eigenvectors need not be positive): the sign is chosen so that Σ z > 0; entries below
// −positivity_tolerance · max z mean "not a Perron vector" (numerical_issue); entries in
// [−positivity_tolerance · max z, 0] are roundoff in states where z is tiny and are raised to the
// smallest positive entry (their count is `nonpositive`, and the residual is then recomputed for
// the modified vector). Finally z is scaled so that max z = 1, i.e. min v = 0 for v = −log z.
#include <Eigen/Core>

#include <cstdint>
#include <optional>
#include <ostream>
#include <string>

#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/planning/linear_operator.hpp"

namespace dwplan {

/// Numerical outcome of an eigensolve (never thrown; bad input throws InputError instead).
enum class EigenStatus {
  converged,        ///< the verified residual is ≤ EigenOptions::tolerance
  not_converged,    ///< the iteration budget ran out first; z is the last iterate or empty
  numerical_issue,  ///< NaN/Inf, a failed factorization, a complex top eigenvalue, a vector
                    ///< that is not a Perron vector, or a library that claimed convergence
                    ///< whose result fails dwplan's residual check (see EigenResult::message)
};

/// "converged", "not_converged" or "numerical_issue".
const char* to_string(EigenStatus status);
std::ostream& operator<<(std::ostream& out, EigenStatus status);

/// Which full-resolution solver (for benchmarks, the CLI and solve_perron()).
enum class PerronSolver { power, arnoldi_spectra, arnoldi_arpack, lanczos, shift_invert, dense };
/// "power", "arnoldi_spectra", "arnoldi_arpack", "lanczos", "shift_invert", "dense".
const char* to_string(PerronSolver solver);
/// Parses the names above; throws InputError listing them otherwise.
PerronSolver parse_perron_solver(const std::string& name);

struct EigenOptions {
  /// Target residual ‖A z − λ z‖₂ / ‖z‖₂ (> 0). Krylov libraries get this value as their own
  /// (relative) tolerance; dwplan then verifies the true residual against it.
  double tolerance = 1e-10;
  /// Iteration budget (≥ 1): power steps (power), restarts (Spectra Arnoldi/Lanczos), Arnoldi
  /// update iterations (ARPACK), inverse-iteration solves (shift_invert). Unused by dense.
  int max_iterations = 100000;
  /// Start vector (size rows(), finite, nonzero); empty = all ones. Arnoldi/ARPACK/Lanczos use it
  /// as the initial residual vector; shift_invert uses it for its first shift estimate.
  Eigen::VectorXd start;
  /// Krylov subspace dimension ncv for Arnoldi/Lanczos: 0 = min(n, 20); else 3 ≤ ncv ≤ n.
  int krylov_dimension = 0;
  /// Apply the Perron post-processing described at the top of this header.
  bool perron = true;
  /// Relative size of negative entries tolerated as roundoff (≥ 0) when perron is on.
  double positivity_tolerance = 1e-6;
  /// shift_invert: the first shift is σ = λ_up · (1 + shift_margin), λ_up ≥ λ an upper bound
  /// (Collatz–Wielandt); later shifts move towards λ from above (> 0).
  double shift_margin = 1e-3;
  /// shift_invert: how many times the LU factorization may be redone with a closer shift (≥ 0).
  int max_refactorizations = 4;
  /// shift_invert: an estimate of λ known to far better than shift_margin (≥ 0; 0 = none), e.g.
  /// the previous balanced round's λ (the same λ: B is similar to Q P). The first shift is then
  /// σ = eigenvalue_hint · (1 + 1e-8) when that is below the Collatz–Wielandt bound σ would
  /// otherwise start from. Inverse iteration contracts by (σ − λ)/(σ − λ₂) per solve, so with a
  /// tiny spectral gap (1.5 M states: λ − λ₂ ≪ shift_margin · λ) a σ from the bound barely moves
  /// and σ = λ (1 + 1e-8) converges in a few solves. A σ at or below the start vector's
  /// Collatz–Wielandt lower bound (≤ λ), or with a start vector that is not positive, is not
  /// used; a σ just below λ would break positivity,
  /// which the Perron post-processing reports (numerical_issue), so pass only converged λ's.
  double eigenvalue_hint = 0;
  /// Throws InputError naming the field, its value and the bound (n = operator size).
  void validate(std::int64_t n) const;
};

struct EigenResult {
  EigenStatus status = EigenStatus::not_converged;
  double lambda = 0;    ///< the top eigenvalue estimate (Rayleigh quotient zᵀAz / zᵀz)
  Eigen::VectorXd z;    ///< eigenvector; perron: positive with max z = 1
  double residual = 0;  ///< ‖A z − λ z‖₂ / ‖z‖₂ of the returned (λ, z); +inf if empty
  std::int64_t iterations = 0;      ///< in the solver's unit (EigenOptions::max_iterations)
  std::int64_t matvecs = 0;         ///< products with A (Lanczos: with the symmetrized operator)
  std::int64_t factorizations = 0;  ///< LU factorizations (shift_invert only)
  std::int64_t nonpositive = 0;     ///< roundoff-level entries raised by the Perron post-processing
  double seconds = 0;               ///< wall time of the whole call
  std::string message;              ///< a human-readable detail for a status other than converged
  bool ok() const { return status == EigenStatus::converged; }
};

/// Power iteration with per-step 2-norm rescaling (the paper's method at level 0):
///   x_{k+1} = A x_k / ‖A x_k‖; stops when ‖A x_k − λ_k x_k‖/‖x_k‖ ≤ tolerance, λ_k = x_kᵀAx_k.
/// One mat-vec per iteration; the residual of each iterate comes for free from that mat-vec.
/// Converges to the eigenvalue of largest magnitude; for Q P (nonnegative) that is λ.
EigenResult power_iteration(const LinearOperator& A, const EigenOptions& options);

/// Implicitly restarted Arnoldi through Spectra (GenEigsSolver, nev = 1, the eigenvalue with the
/// largest real part), started from options.start. Requires n ≥ 3.
EigenResult arnoldi_spectra(const LinearOperator& A, const EigenOptions& options);

/// Implicitly restarted Arnoldi through ARPACK (dnaupd/dneupd, reverse communication, which = "LR",
/// nev = 1), started from options.start. Requires n ≥ 3. ARPACK keeps internal state: calls are
/// serialized by a process-wide mutex.
EigenResult arnoldi_arpack(const LinearOperator& A, const EigenOptions& options);

/// A reversibility measure of P: r > 0 with r_n P_nm = r_m P_mn for all n, m (detailed balance).
/// Then Q P is similar to the symmetric B = diag(√(r Q)) P diag(√(Q / r)).
/// For P = D⁻¹ K W⁻¹ (K symmetric, D and W diagonal, the isotropic single-integrator chain of
/// eq. approx_Gaussian) r = D / W.
struct ReversibilityCheck {
  bool reversible = false;
  Eigen::VectorXd r;         ///< the measure (each connected component scaled to max 1)
  double max_asymmetry = 0;  ///< max over edges |r_n P_nm − r_m P_mn| / max(r_n P_nm, r_m P_mn)
  std::int64_t worst_row = -1, worst_col = -1;  ///< where max_asymmetry occurs
  std::string message;  ///< why not reversible (pattern not symmetric, tolerance, ...)
};

/// Detects whether P satisfies detailed balance: propagates r along a spanning forest
/// (log domain), then checks every edge; reversible iff max_asymmetry ≤ tolerance (> 0).
ReversibilityCheck detect_reversibility(const TransitionMatrix& P, double tolerance = 1e-10);

/// Checks a declared measure r (size n, positive, finite) against every edge of P. Throws
/// InputError for a malformed r; returns the check (reversible iff max_asymmetry ≤ tolerance).
ReversibilityCheck check_reversibility(const TransitionMatrix& P, const Eigen::VectorXd& r,
                                       double tolerance = 1e-10);

/// Symmetric Lanczos (Spectra SymEigsSolver, largest algebraic eigenvalue) on
/// B = diag(√(r Q)) P diag(√(Q / r)), then z = diag(√(Q / r)) u. The symmetry of B is verified
/// numerically first (check_reversibility with symmetry_tolerance); if it fails this throws
/// InputError giving the asymmetry and where it occurs — it is never assumed. The residual is
/// verified on Q P itself (one extra mat-vec). Requires n ≥ 3.
EigenResult lanczos_reversible(const QPOperator& A, const Eigen::VectorXd& r,
                               const EigenOptions& options, double symmetry_tolerance = 1e-10);

/// Shift-invert inverse iteration with a sparse LU of (σ I − Q P) (UMFPACK through
/// Eigen::UmfPackLU), σ above λ: (σ I − Q P)⁻¹ is then nonnegative and λ is the eigenvalue nearest
/// σ, so the iterates stay positive. σ starts at a Collatz–Wielandt upper bound times
/// (1 + shift_margin) and is moved closer (refactorizing) while that shortens the distance to λ
/// by half or more. The exact baseline: use tolerance 1e-12 or below for reference values.
EigenResult shift_invert(const QPOperator& A, const EigenOptions& options);

/// Dense reference: Eigen::EigenSolver on A (n ≤ a few thousand), the eigenvalue of largest real
/// part. numerical_issue if it is complex (|Im| > 1e-8 |λ|). Converged if the residual is
/// ≤ max(tolerance, 1000 · n · ε · ‖A‖_F) (dense results are exact to working precision).
EigenResult dense_eigen(const Eigen::MatrixXd& A, const EigenOptions& options);

/// Runs the named solver on Q P. lanczos detects reversibility first and throws InputError when
/// P is not reversible; dense forms Q P densely (throws InputError above 5000 states).
EigenResult solve_perron(PerronSolver solver, const QPOperator& A, const EigenOptions& options);

}  // namespace dwplan
