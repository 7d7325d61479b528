#pragma once
// Sparse solves with the nonsingular M-matrices of the linear Bellman equation (eq. lin_Bellman):
// M = λ I − A_FF with A = diag(e^{−h q}) P (or its balanced form D⁻¹ A D) on a set F of states,
// λ above A_FF's Perron root. The Bellman completion (desirability_policy.hpp) and the goal's
// Dirichlet problems (goal_eigenvalue.hpp) are such solves; at scale they are most of a plan.
//
// A chain in detailed balance (r_n P_nm = r_m P_mn: the isotropic single-integrator chain of
// eq. approx_Gaussian, detect_reversibility in perron_solvers.hpp) makes M symmetrizable: with
// μ = r / e^{−h q}, μ_n M_nm = μ_m M_mn, so S = diag(μ) M is a symmetric M-matrix, positive
// definite. S is then factorized by CHOLMOD's simplicial Cholesky (half of LU's work, no
// pivoting, no BLAS: the same bits on any thread count); anything else by UMFPACK's LU.
// Measured on the fractal chains (h = 0.01, F = all but the goal disk, one factorization and
// solve): 12,467 states UMFPACK 0.076 s / Cholesky 0.019 s; 62,468: 0.396 / 0.106 s;
// 312,463: 2.31 / 0.84 s; the two agree to 3e-13 in log z down to z = e^{−300}.
//
// Accuracy at any scale of x: the triangular factors of an M-matrix have off-diagonals of one
// sign, so for b ≥ 0 the substitutions add terms of one sign and each x_n keeps its relative
// accuracy however small it is (measured: z down to e^{−650} agrees with the LU's to 1e-10 in
// log z; 3e-13 at depth 5). μ is applied in log form, centred; its range may reach e^{±650}, but
// μ ⊙ b and x must stay inside double's range (a solve that leaves it fails the row check).
// Before factorizing, diag(μ) M is checked to be symmetric to 1e-12 per entry pair (a measure of
// a chain only nearly in detailed balance, or none at all, goes to the LU: next to the root, as
// the goal balls' shifts are, the row check below could not tell a slightly different matrix),
// and every symmetric solve is verified row by row against M itself (|M x − b|_n ≤ 1e-9 (|M| |x|
// + |b|)_n). An S that is not positive definite (λ below the Perron root of A_FF) goes to the
// LU too.
#include <Eigen/SparseCore>

#include <memory>
#include <vector>

namespace dwplan {

class MMatrixSolver {
 public:
  using RowMatrix = Eigen::SparseMatrix<double, Eigen::RowMajor>;  ///< M by rows, as assembled
  MMatrixSolver();
  ~MMatrixSolver();
  MMatrixSolver(const MMatrixSolver&) = delete;
  MMatrixSolver& operator=(const MMatrixSolver&) = delete;

  /// Factorizes M (square, stored by rows; moved in, or copied by the const overload).
  /// `log_measure`: log μ with μ_n M_nm = μ_m M_mn for every off-diagonal entry (M's size), or
  /// empty for none: the Cholesky of diag(μ) M is tried first. false when neither factorization
  /// succeeds.
  bool factorize(RowMatrix&& M, const Eigen::VectorXd& log_measure = {});
  bool factorize(const RowMatrix& M, const Eigen::VectorXd& log_measure = {});

  /// x = M⁻¹ b (after a successful factorize). A symmetric solve that fails its row check is
  /// redone by the LU (factorized then, once); an empty vector when that LU fails too.
  Eigen::VectorXd solve(const Eigen::VectorXd& b);

  /// "cholmod_cholesky" or "umfpack_lu": what the last solve used ("" before any).
  const char* method() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// log μ of the symmetrizable M = λ I − diag(q_weights) P restricted to the states `rows` (in
/// that order), for a chain with the detailed-balance measure r (log_r, |X| entries):
/// log μ_n = log r_n − log q_weights_n.
Eigen::VectorXd bellman_log_measure(const Eigen::VectorXd& log_r, const Eigen::VectorXd& q_weights,
                                    const std::vector<Eigen::Index>& rows);

}  // namespace dwplan
