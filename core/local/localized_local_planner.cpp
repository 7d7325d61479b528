// Algorithm 3 on the localized tree (dwplan/local/localized_local_planner.hpp): scores and
// selection (lines 11–12), then line 13 either as the augmented Galerkin pencil on
// B = [Φ_l, Ψ_LP] (eigenpencil) or as the two known-λ linear solves on span B (known_lambda, the
// default; "Known λ" in the header), and ẑ unpacked with the nonpositive policy (line 14).
#include "dwplan/local/localized_local_planner.hpp"

#include <Eigen/Dense>
#include <Eigen/Eigenvalues>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <vector>

#include "dwplan/error.hpp"
#include "dwplan/kernels/parallel.hpp"
#include "dwplan/planning/goal_eigenvalue.hpp"

namespace dwplan {

const char* to_string(AugmentedSolve solve) {
  switch (solve) {
    case AugmentedSolve::eigenpencil:
      return "eigenpencil";
    case AugmentedSolve::known_lambda:
      return "known_lambda";
  }
  return "?";
}

namespace {

/// r's values from f; when the solution had no usable (positive) entry, a failed solve, the
/// global plan's v_global instead, with a numerical_issue status naming `what` solution it was.
void store_values(LocalizedLocalResult& r, FlooredDesirability f, bool usable,
                  const Eigen::VectorXd& v_global, const char* what) {
  if (!usable) {
    f = FlooredDesirability{};
    f.v = v_global;
    f.z = (-(v_global.array() - v_global.minCoeff())).exp().matrix();
    f.nonpositive = static_cast<std::int64_t>(v_global.size());
    if (r.status == EigenStatus::converged) r.status = EigenStatus::numerical_issue;
    r.message =
        std::string("the ") + what + " solution has no positive entry; the global plan is kept";
  }
  r.z = std::move(f.z);
  r.v = std::move(f.v);
  r.nonpositive = f.nonpositive;
  r.floored = f.floored;
  r.completed = f.completed;
}

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// Φᵀ Φ (n × n, dense) from Φ stored by rows: each row adds its outer product (lower triangle,
// then mirrored). Serial, in row order. Depth 3 (125 columns, 444k entries): 7 ms, where the
// sparse product Φ_lᵀ Φ_l took 32 ms.
Eigen::MatrixXd gram_from_rows(const Eigen::SparseMatrix<double, Eigen::RowMajor>& phi,
                               Eigen::Index n) {
  Eigen::MatrixXd G = Eigen::MatrixXd::Zero(n, n);
  std::vector<Eigen::Index> idx;
  std::vector<double> val;
  for (Eigen::Index r = 0; r < phi.outerSize(); ++r) {
    idx.clear();
    val.clear();
    for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(phi, r); it; ++it) {
      idx.push_back(it.col());
      val.push_back(it.value());
    }
    // The row's columns ascend: column idx[a] of the lower triangle, rows idx[b ≥ a] in order.
    for (std::size_t a = 0; a < idx.size(); ++a) {
      double* col = G.col(idx[a]).data();
      for (std::size_t b = a; b < idx.size(); ++b) col[idx[b]] += val[a] * val[b];
    }
  }
  G.triangularView<Eigen::StrictlyUpper>() = G.transpose();
  return G;
}

// [[A11, A12], [A21, A22]] from sparse blocks (A12 or A21 may be empty when n2 = 0).
SparseMatrixD blocks(const SparseMatrixD& A11, const SparseMatrixD& A12, const SparseMatrixD& A21,
                     const SparseMatrixD& A22) {
  const Eigen::Index n1 = A11.rows(), n2 = A22.rows();
  std::vector<Eigen::Triplet<double>> t;
  t.reserve(
      static_cast<std::size_t>(A11.nonZeros() + A12.nonZeros() + A21.nonZeros() + A22.nonZeros()));
  const auto add = [&](const SparseMatrixD& A, Eigen::Index r0, Eigen::Index c0) {
    for (Eigen::Index c = 0; c < A.outerSize(); ++c)
      for (SparseMatrixD::InnerIterator it(A, c); it; ++it)
        t.emplace_back(it.row() + r0, it.col() + c0, it.value());
  };
  add(A11, 0, 0);
  if (n2 > 0) {
    add(A12, 0, n1);
    add(A21, n1, 0);
    add(A22, n1, n1);
  }
  SparseMatrixD out(n1 + n2, n1 + n2);
  out.setFromTriplets(t.begin(), t.end());
  return out;
}

// A'_ab = A_ab e^{d_a − d_b}: the pencil D⁻¹ A D with D = diag(e^{−d}).
SparseMatrixD balance(const SparseMatrixD& A, const Eigen::VectorXd& d) {
  SparseMatrixD out = A;
  for (Eigen::Index c = 0; c < out.outerSize(); ++c)
    for (SparseMatrixD::InnerIterator it(out, c); it; ++it)
      it.valueRef() *= std::exp(d[it.row()] - d[c]);
  return out;
}

// The signed log-sum-exp of row n of B s e^{−d}: log |Σ_k B_nk s_k e^{−d_k}| and its sign.
struct SignedLog {
  double log_abs = -std::numeric_limits<double>::infinity();
  int sign = 0;
};

// The Galerkin solution on span B (Alg. 3 line 13) when B is numerically rank deficient: Φ_l and
// wavelets of several levels are independent in exact arithmetic (V_0 = V_l ⊕ W_{l−1} ⊕ … ⊕ W_0)
// but the conditioning of the levels multiplies (depth 2, 25 + 250 functions: the Cholesky
// reduction of solve_pencil_dense leaves a residual 8e-6 and a wrong eigenvalue; an eigen-
// decomposition of G squares cond B and drops needed directions). A column-pivoted Householder QR
// of B (dense, |X| × dim) gives an orthonormal basis U of span B to working precision, rank cut
// at R_kk ≤ rank_tol · R_00; the pencil becomes the standard problem A y = λ y, A = Uᵀ Q P U, and
// ẑ = U y directly. The top eigenvalue (largest real part) by EigenSolver, its vector by inverse
// iteration at σ just above it.
struct ReducedSolution {
  PencilSolution pencil;  // w unused
  Eigen::VectorXd z;      // U y, |X|
  std::int64_t rank = 0;
};
ReducedSolution solve_reduced_dense(const SparseMatrixD& B, const TransitionMatrix& P,
                                    const Eigen::VectorXd& weights, double rank_tol,
                                    double tolerance, int max_iterations) {
  ReducedSolution out;
  PencilSolution& ps = out.pencil;
  const auto t0 = Clock::now();
  const Eigen::MatrixXd dense_b(B);
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(dense_b);
  qr.setThreshold(rank_tol);
  out.rank = qr.rank();
  const Eigen::Index m = B.rows(), r = out.rank;
  if (r == 0) {
    ps.status = EigenStatus::numerical_issue;
    ps.message = "B = [Phi_l, Psi_LP] has numerical rank 0";
    return out;
  }
  const Eigen::MatrixXd U = qr.householderQ() * Eigen::MatrixXd::Identity(m, r);
  const Eigen::MatrixXd A = U.transpose() * (weights.asDiagonal() * (P * U));
  const Eigen::EigenSolver<Eigen::MatrixXd> es(A, /*computeEigenvectors=*/false);
  const Eigen::VectorXcd mu = es.eigenvalues();
  Eigen::Index top = 0;
  mu.real().maxCoeff(&top);
  const std::complex<double> top_mu = mu[top];
  const double sigma = top_mu.real() + 1e-10 * std::max(std::abs(top_mu.real()), 1e-300);
  const Eigen::PartialPivLU<Eigen::MatrixXd> lu(A - sigma * Eigen::MatrixXd::Identity(r, r));
  Eigen::VectorXd y = Eigen::VectorXd::Ones(r) / std::sqrt(static_cast<double>(r));
  double lambda = top_mu.real(), residual = std::numeric_limits<double>::infinity();
  for (int it = 0; it < max_iterations; ++it) {
    y = lu.solve(y);
    const double norm = y.norm();
    if (!(norm > 0) || !std::isfinite(norm)) break;
    y /= norm;
    const Eigen::VectorXd ay = A * y;
    lambda = y.dot(ay);
    residual = (ay - lambda * y).norm();
    ps.iterations = it + 1;
    if (residual <= tolerance) break;
  }
  out.z = U * y;
  ps.lambda = lambda;
  ps.residual = residual;
  ps.factorizations = 1;
  if (std::abs(top_mu.imag()) > 1e-8 * std::abs(top_mu)) {
    ps.status = EigenStatus::numerical_issue;
    ps.message = "complex top eigenvalue of the reduced problem";
  } else if (residual <= tolerance) {
    ps.status = EigenStatus::converged;
  } else {
    ps.status = EigenStatus::not_converged;
    ps.message = "reduced problem residual " + std::to_string(residual) + " above tolerance";
  }
  ps.seconds = since(t0);
  return out;
}

}  // namespace

LocalizedLocalPlanner::LocalizedLocalPlanner(const LocalizedTree& tree,
                                             const GalerkinOperators& ops,
                                             const TransitionMatrix& P, const Task& task,
                                             const PlanResult& plan,
                                             const LocalizedLocalOptions& options)
    : tree_(tree), ops_(ops), P_(P), task_(task), options_(options) {
  const auto t0 = Clock::now();
  options_.validate();
  level_ = plan.level;
  DWPLAN_REQUIRE(level_ >= 0 && level_ <= tree.levels() && level_ <= 20,
                 "plan.level = " << level_ << " is out of range: the tree has levels 0 … "
                                 << tree.levels() << " (and 2^l steps need l <= 20)");
  DWPLAN_REQUIRE(ops.level() == level_,
                 "ops were built for level " << ops.level() << ", the plan is at level " << level_);
  const std::int64_t n = tree.states();
  DWPLAN_REQUIRE(ops.states() == n && P.rows() == n && P.cols() == n,
                 "sizes differ: tree " << n << " states, ops " << ops.states() << ", P " << P.rows()
                                       << " x " << P.cols());
  DWPLAN_REQUIRE(task.q.size() == n,
                 "task.q has " << task.q.size() << " entries, the tree has " << n << " states");
  DWPLAN_REQUIRE(plan.v.size() == n && plan.v.allFinite(),
                 "plan.v must hold " << n << " finite values (it has " << plan.v.size() << ")");
  DWPLAN_REQUIRE(
      !plan.levels.empty() && plan.levels.front().w.size() == tree.dim(level_),
      "plan.levels[0].w must hold the " << tree.dim(level_) << " coordinates of level " << level_);
  k_lp_ = options_.k_lp > 0 ? options_.k_lp : 4 << level_;
  weights_ = task.weights();
  v_global_ = plan.v;
  w_l_ = plan.levels.front().w;
  lambda_global_ = plan.lambda;
  // Checked here, not in validate(): validate() lives with the occupancy code.
  DWPLAN_REQUIRE(options_.lambda == 0 || (options_.lambda > 0 && options_.lambda <= 1),
                 "lambda = " << options_.lambda << " must be 0 (the plan's) or in (0, 1]");
  options_.goal_eigenvalue_options.validate();
  // The Φ_l block: the global plan's M_l (region rows only) and Φ_lᵀΦ_l of the same unpacked Φ_l,
  // so B's pencil is exactly the Galerkin pencil of B (tree.gram(l) differs by the basis_drop).
  M_l_ = ops.galerkin_matrix(weights_, options_.threads);
  const Eigen::MatrixXd G_l = gram_from_rows(ops.scaling_rows(), tree.dim(level_));
  G_l_ = G_l.sparseView();
  if (options_.solve == AugmentedSolve::known_lambda) {
    if (options_.lambda > 0) {
      lambda_known_ = options_.lambda;
      lambda_source_ = "option";
    } else if (plan.lambda != plan.levels.front().lambda && plan.lambda > 0) {
      // plan_galerkin replaced λ̂_l by the goal's λ (GalerkinPlannerOptions::goal_eigenvalue).
      lambda_known_ = plan.lambda;
      lambda_source_ = "plan";
    } else {
      // The plan kept λ̂_l (its goal problem did not converge within its max_share, as at depth
      // 2 with the default 0.25): the goal's Dirichlet problems here, seeded at the least v̂.
      const Eigen::VectorXd z_start = (-(v_global_.array() - v_global_.minCoeff())).exp().matrix();
      const GoalEigenvalue g = goal_region_eigenvalue(P, weights_, least_value_states(v_global_),
                                                      options_.goal_eigenvalue_options, z_start);
      lambda_known_ = g.lambda;
      lambda_source_ = g.converged ? "goal" : "goal (not converged: " + g.message + ")";
      goal_eigenvalue_seconds_ = g.seconds;
    }
    DWPLAN_REQUIRE(std::isfinite(lambda_known_) && lambda_known_ > 0,
                   "lambda for known_lambda = " << lambda_known_ << " must be finite and > 0");
    // The goal's Φ_l function: anchored at the least v̂ (ties: the lower column).
    const std::vector<std::int64_t>& anchors = tree.anchors(level_);
    for (Eigen::Index j = 1; j < tree.dim(level_); ++j)
      if (v_global_[anchors[static_cast<std::size_t>(j)]] <
          v_global_[anchors[static_cast<std::size_t>(goal_function_)]])
        goal_function_ = j;
    solve_known_lambda_coarse(G_l);
  } else {
    lambda_known_ = plan.lambda;
    phi_t_ = tree.scaling_functions(level_).transpose();
    k_t_ = ops.propagated().transpose();
  }
  P_star_t_ = optimal_transition_transposed(P, v_global_);
  dictionary_ = localized_wavelet_dictionary(tree, level_, /*functions=*/false);
  setup_seconds_ = since(t0);
}

void LocalizedLocalPlanner::check_selection(const std::vector<std::int64_t>& selected) const {
  const std::int64_t candidates = dictionary_.size();
  std::vector<char> seen(static_cast<std::size_t>(candidates), 0);
  for (std::int64_t c : selected) {
    DWPLAN_REQUIRE(c >= 0 && c < candidates,
                   "selected wavelet " << c << " is out of range [0, " << candidates << ")");
    DWPLAN_REQUIRE(!seen[static_cast<std::size_t>(c)], "selected wavelet " << c << " repeats");
    seen[static_cast<std::size_t>(c)] = 1;
  }
}

// Ψ_LP: the selected dictionary columns, read from the tree's Φ_j (the dictionary holds no copy).
SparseMatrixD LocalizedLocalPlanner::wavelet_columns(
    const std::vector<std::int64_t>& selected) const {
  SparseMatrixD out(tree_.states(), static_cast<Eigen::Index>(selected.size()));
  std::int64_t nnz = 0;
  for (std::int64_t c : selected) {
    const WaveletId& id = dictionary_.ids[static_cast<std::size_t>(c)];
    nnz += tree_.scaling_functions(id.level).col(id.column).nonZeros();
  }
  out.reserve(nnz);
  for (Eigen::Index k = 0; k < out.cols(); ++k) {
    const WaveletId& id =
        dictionary_.ids[static_cast<std::size_t>(selected[static_cast<std::size_t>(k)])];
    out.startVec(k);
    for (SparseMatrixD::InnerIterator it(tree_.scaling_functions(id.level), id.column); it; ++it)
      out.insertBack(it.row(), k) = it.value();
  }
  out.finalize();
  return out;
}

AugmentedPencil LocalizedLocalPlanner::pencil(const std::vector<std::int64_t>& selected) const {
  check_selection(selected);
  const SparseMatrixD psi = wavelet_columns(selected);
  const SparseMatrixD p_psi = P_ * psi;
  const SparseMatrixD q_p_psi = weights_.asDiagonal() * p_psi;
  const SparseMatrixD q_psi = weights_.asDiagonal() * psi;
  const SparseMatrixD psi_t = psi.transpose();
  AugmentedPencil out;
  // M = [[M_l, Φ_lᵀ Q P Ψ], [Ψᵀ Q K_l, Ψᵀ Q P Ψ]], G = [[Φ_lᵀΦ_l, Φ_lᵀΨ], [ΨᵀΦ_l, ΨᵀΨ]]: every
  // product touches only the selected wavelets' supports (K_lᵀ and Φ_lᵀ are stored by rows).
  // Φ_lᵀ and K_lᵀ are kept by the eigenpencil planner only; known_lambda forms them here.
  SparseMatrixD phi_t_formed, k_t_formed;
  if (phi_t_.rows() == 0) {
    phi_t_formed = tree_.scaling_functions(level_).transpose();
    k_t_formed = ops_.propagated().transpose();
  }
  const SparseMatrixD& phi_t = phi_t_.rows() == 0 ? phi_t_formed : phi_t_;
  const SparseMatrixD& k_t = k_t_.rows() == 0 ? k_t_formed : k_t_;
  const SparseMatrixD m12 = phi_t * q_p_psi;
  const SparseMatrixD m21 = SparseMatrixD((k_t * q_psi).transpose());
  const SparseMatrixD m22 = psi_t * q_p_psi;
  const SparseMatrixD g12 = phi_t * psi;
  const SparseMatrixD g21 = g12.transpose();
  const SparseMatrixD g22 = psi_t * psi;
  out.M = blocks(M_l_, m12, m21, m22);
  out.G = blocks(G_l_, g12, g21, g22);
  const SparseMatrixD& phi = tree_.scaling_functions(level_);
  out.B.resize(phi.rows(), phi.cols() + psi.cols());
  out.B.reserve(phi.nonZeros() + psi.nonZeros());
  for (Eigen::Index c = 0; c < out.B.cols(); ++c) {
    out.B.startVec(c);
    const SparseMatrixD& src = c < phi.cols() ? phi : psi;
    const Eigen::Index sc = c < phi.cols() ? c : c - phi.cols();
    for (SparseMatrixD::InnerIterator it(src, sc); it; ++it)
      out.B.insertBack(it.row(), c) = it.value();
  }
  out.B.finalize();
  out.d = Eigen::VectorXd::Zero(out.B.cols());
  if (options_.balanced) {
    // d_k = v̂ (the global plan) at the anchor of function k: the guess of v there.
    const std::vector<std::int64_t>& anchors = tree_.anchors(level_);
    for (Eigen::Index k = 0; k < phi.cols(); ++k)
      out.d[k] = v_global_[anchors[static_cast<std::size_t>(k)]];
    for (std::size_t k = 0; k < selected.size(); ++k)
      out.d[phi.cols() + static_cast<Eigen::Index>(k)] =
          v_global_[dictionary_.anchors[static_cast<std::size_t>(selected[k])]];
    out.d.array() -= out.d.minCoeff();
  }
  return out;
}

namespace {

// y = A⁻¹ b by partial-pivot LU plus one refinement step; the relative residual in `residual`.
Eigen::VectorXd lu_solve(const Eigen::MatrixXd& A, const Eigen::VectorXd& b, double& residual) {
  const Eigen::PartialPivLU<Eigen::MatrixXd> lu(A);
  Eigen::VectorXd y = lu.solve(b);
  const Eigen::VectorXd defect = b - A * y;
  y += lu.solve(defect);
  residual = (A * y - b).norm() / std::max(b.norm(), 1e-300);
  return y;
}

// An orthonormal basis of span X (column-pivoted Householder QR, pivots ≤ tol · the largest
// dropped).
Eigen::MatrixXd orthonormal_basis(const Eigen::MatrixXd& X, double tol) {
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(X);
  qr.setThreshold(std::max(tol, 1e-300));
  return qr.householderQ() * Eigen::MatrixXd::Identity(X.rows(), qr.rank());
}

// A basis of span Ψ (psi: sparse, |X| × K; dense: its K columns on their rows R, |R| × K) that
// is well conditioned: U = Ψ_R L⁻ᵀ with Ψᵀ Ψ = L Lᵀ (the sparse Gram matrix, Cholesky), cond U ≈
// 1 up to ε cond(Ψ)² (depth 3, 125 wavelets: cond Ψ ~ 1e4, U ≈ orthonormal to 1e-8); the cost is
// one triangular solve with |R| right-hand sides instead of a pivoted Householder QR and
// forming its Q (depth 3, |R| = 2,883: 6 ms against 17 ms). When the Cholesky fails or its
// pivots span more than 1e-6 (Ψ numerically rank deficient), orthonormal_basis (pivoted QR,
// rank cut at tol).
Eigen::MatrixXd well_conditioned_basis(const SparseMatrixD& psi, Eigen::MatrixXd dense,
                                       double tol) {
  const Eigen::MatrixXd gram = Eigen::MatrixXd(SparseMatrixD(psi.transpose()) * psi);
  const Eigen::LLT<Eigen::MatrixXd> llt(gram);
  if (llt.info() == Eigen::Success) {
    const Eigen::VectorXd l = llt.matrixLLT().diagonal();
    if (l.minCoeff() > 1e-6 * l.maxCoeff()) {
      // U Lᵀ = Ψ_R: U = Ψ_R L⁻ᵀ.
      llt.matrixU().solveInPlace<Eigen::OnTheRight>(dense);
      return dense;
    }
  }
  return orthonormal_basis(dense, tol);
}

}  // namespace

// Stage 1 of "Known λ" (the header): z₀ = Φ_l w with the Galerkin equations of (λ I − Q P) z = 0
// on V_l, all but the goal's, and the goal's coefficient as the boundary. In Φ_l's own
// coordinates: the residual Φ_lᵀ (λ I − Q P) Φ_l w = (λ G_l − M_l) w must be parallel to
// G_l e_g (the test functions ⊥ φ_g see none of it) and φ_gᵀ z₀ = (G_l w)_g = 1 fixes the scale:
//   [λ G_l − M_l, −G_l e_g; (G_l e_g)ᵀ, 0] [w; μ] = [0; 1],
// an (n_l + 1)-square dense system, nonsingular also at λ = λ̂_l (where μ = 0 and w = w_l). It is
// the same solution as an orthonormal basis of span Φ_l ⊖ φ_g (the first version: a pivoted QR
// of the dense |X| × n_l matrix Φ_l, 0.24 s at depth 3) at (n_l + 1)³ cost. Unbalanced.
void LocalizedLocalPlanner::solve_known_lambda_coarse(const Eigen::MatrixXd& G_l) {
  const Eigen::Index n_l = G_l.rows(), g = goal_function_;
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(n_l + 1, n_l + 1);
  A.topLeftCorner(n_l, n_l) = lambda_known_ * G_l - Eigen::MatrixXd(M_l_);
  A.col(n_l).head(n_l) = -G_l.col(g);
  A.row(n_l).head(n_l) = G_l.col(g).transpose();
  Eigen::VectorXd b = Eigen::VectorXd::Zero(n_l + 1);
  b[n_l] = 1;
  const Eigen::VectorXd y = lu_solve(A, b, coarse_residual_);
  z_coarse_ = ops_.scaling_rows() * y.head(n_l);
  if (z_coarse_.sum() < 0) z_coarse_ = -z_coarse_;
  coarse_rank_ = n_l;
}

namespace {

// Stage 2 of "Known λ": U₂ = an orthonormal basis of span Ψ_LP (psi: |X| × K), which lives on
// the rows R of the selected wavelets' supports, and U₂ᵀ (λ I − Q P)(z₀ + U₂ c) = 0 with z₀
// fixed: only (Q P)_RR enters. Returns z₀ + U₂ c; rank and residual through the pointers.
Eigen::VectorXd known_lambda_wavelets(const SparseMatrixD& psi, const Eigen::VectorXd& z0,
                                      double lam, const TransitionMatrix& P,
                                      const Eigen::VectorXd& weights, double rank_tol,
                                      std::int64_t* rank, double* residual) {
  Eigen::VectorXd z = z0;
  const Eigen::Index states = psi.rows(), k = psi.cols();
  *rank = 0;
  *residual = 0;
  if (k == 0) return z;
  std::vector<Eigen::Index> rows;
  std::vector<Eigen::Index> map(static_cast<std::size_t>(states), -1);
  for (Eigen::Index c = 0; c < k; ++c)
    for (SparseMatrixD::InnerIterator it(psi, c); it; ++it)
      if (map[static_cast<std::size_t>(it.row())] < 0) {
        map[static_cast<std::size_t>(it.row())] = 0;
        rows.push_back(it.row());
      }
  std::sort(rows.begin(), rows.end());
  const Eigen::Index nr = static_cast<Eigen::Index>(rows.size());
  for (Eigen::Index i = 0; i < nr; ++i) map[static_cast<std::size_t>(rows[i])] = i;
  Eigen::MatrixXd dense = Eigen::MatrixXd::Zero(nr, k);
  for (Eigen::Index c = 0; c < k; ++c)
    for (SparseMatrixD::InnerIterator it(psi, c); it; ++it)
      dense(map[static_cast<std::size_t>(it.row())], c) = it.value();
  const Eigen::MatrixXd U2 = well_conditioned_basis(psi, std::move(dense), rank_tol);
  std::vector<Eigen::Triplet<double>> t;
  Eigen::VectorXd r0(nr);  // ((λ I − Q P) z₀)_R
  for (Eigen::Index i = 0; i < nr; ++i) {
    const Eigen::Index n = rows[static_cast<std::size_t>(i)];
    double qpz = 0;
    for (TransitionMatrix::InnerIterator it(P, n); it; ++it) {
      qpz += it.value() * z0[it.col()];
      const Eigen::Index m = map[static_cast<std::size_t>(it.col())];
      if (m >= 0) t.emplace_back(i, m, weights[n] * it.value());
    }
    r0[i] = lam * z0[n] - weights[n] * qpz;
  }
  SparseMatrixD qp_rr(nr, nr);
  qp_rr.setFromTriplets(t.begin(), t.end());
  // U₂ᵀ (λ U₂ − (Q P)_RR U₂), not λ I − …: U₂ᵀU₂ = I only to ~1e-8 when U₂ comes from the
  // Cholesky route, and with U₂'s own Gram matrix these are the exact Galerkin equations on
  // span U₂ = span Ψ_LP.
  const Eigen::MatrixXd A2 = U2.transpose() * (lam * U2 - qp_rr * U2);
  const Eigen::VectorXd c = lu_solve(A2, -(U2.transpose() * r0), *residual);
  const Eigen::VectorXd dz = U2 * c;
  for (Eigen::Index i = 0; i < nr; ++i) z[rows[static_cast<std::size_t>(i)]] += dz[i];
  *rank = U2.cols();
  return z;
}

}  // namespace

LocalizedLocalResult LocalizedLocalPlanner::solve_known(const std::vector<std::int64_t>& selected,
                                                        std::chrono::steady_clock::time_point t0,
                                                        LocalizedLocalResult& r) const {
  check_selection(selected);
  for (std::int64_t c : selected)
    r.selected_ids.push_back(dictionary_.ids[static_cast<std::size_t>(c)]);
  const Eigen::Index n_l = tree_.dim(level_);
  const SparseMatrixD psi = wavelet_columns(selected);
  r.dim = n_l + psi.cols();
  r.wavelets = psi.cols();
  r.nnz = 0;
  r.method = "known_lambda";
  r.lambda = lambda_known_;
  r.form_seconds = since(t0);
  const auto t1 = Clock::now();
  std::int64_t rank = 0;
  double residual = 0;
  Eigen::VectorXd z_raw = known_lambda_wavelets(psi, z_coarse_, lambda_known_, P_, weights_,
                                                options_.rank_tolerance, &rank, &residual);
  r.rank = coarse_rank_ + rank;
  r.residual = std::max(coarse_residual_, residual);
  r.iterations = 1;
  if (!z_raw.allFinite()) {
    r.status = EigenStatus::numerical_issue;
    r.message = "the known-lambda solution is not finite; the global plan is kept";
  } else if (r.residual <= options_.tolerance) {
    r.status = EigenStatus::converged;
  } else {
    r.status = EigenStatus::not_converged;
    r.message = "known-lambda system residual " + std::to_string(r.residual) + " above tolerance";
  }
  r.solve_seconds = since(t1);
  const auto t2 = Clock::now();
  FlooredDesirability f;
  const double top = z_raw.allFinite() ? z_raw.maxCoeff() : 0.0;
  if (top > 0) {
    z_raw /= top;
    f = apply_nonpositive_policy(options_.nonpositive_policy, P_, weights_, lambda_known_, z_raw,
                                 options_.z_floor);
  }
  store_values(r, std::move(f), top > 0, v_global_, "known-lambda");
  r.unpack_seconds = since(t2);
  r.seconds = since(t0);
  return r;
}

LocalizedLocalResult LocalizedLocalPlanner::solve(const std::vector<std::int64_t>& selected) const {
  const auto t0 = Clock::now();
  LocalizedLocalResult r;
  r.level = level_;
  r.k_lp = k_lp_;
  r.candidate_wavelets = dictionary_.size();
  r.selected = selected;
  if (options_.solve == AugmentedSolve::known_lambda) return solve_known(selected, t0, r);
  const AugmentedPencil pen = pencil(selected);  // validates `selected` (InputError) first
  for (std::int64_t c : selected)
    r.selected_ids.push_back(dictionary_.ids[static_cast<std::size_t>(c)]);
  const Eigen::Index n_l = tree_.dim(level_), dim = pen.M.rows();
  r.dim = dim;
  r.wavelets = static_cast<std::int64_t>(selected.size());
  r.nnz = pen.M.nonZeros();
  r.form_seconds = since(t0);

  // Warm start [w_l; 0] in balanced coordinates s = D⁻¹ w (s_k = w_k e^{d_k}), formed in logs.
  const auto t1 = Clock::now();
  Eigen::VectorXd start = Eigen::VectorXd::Zero(dim);
  double top = -std::numeric_limits<double>::infinity();
  for (Eigen::Index k = 0; k < n_l; ++k)
    if (w_l_[k] != 0) top = std::max(top, std::log(std::abs(w_l_[k])) + pen.d[k]);
  for (Eigen::Index k = 0; k < n_l && std::isfinite(top); ++k)
    if (w_l_[k] != 0)
      start[k] = std::copysign(std::exp(std::log(std::abs(w_l_[k])) + pen.d[k] - top), w_l_[k]);
  if (!std::isfinite(top)) start.head(n_l).setOnes();
  const bool dense = dim <= options_.dense_max_size;
  const double tol = options_.tolerance;
  PencilSolution s;
  Eigen::VectorXd z_dense;
  if (dense) {
    ReducedSolution red = solve_reduced_dense(pen.B, P_, weights_, options_.rank_tolerance, tol,
                                              options_.max_iterations);
    s = std::move(red.pencil);
    z_dense = std::move(red.z);
    r.rank = red.rank;
    r.method = "dense_qr";
  } else {
    s = solve_pencil_shift_invert(options_.balanced ? balance(pen.M, pen.d) : pen.M,
                                  options_.balanced ? balance(pen.G, pen.d) : pen.G, start, tol,
                                  options_.max_iterations, options_.max_refactorizations);
    r.rank = dim;
    r.method = "shift_invert";
  }
  // The dense path works in the coordinates w of B, the iterative one in s = D⁻¹ w.
  r.status = s.status;
  r.message = s.message;
  r.lambda = s.lambda;
  r.residual = s.residual;
  r.iterations = s.iterations;
  r.solve_seconds = since(t1);

  // ẑ_n = Σ_k B_nk s_k e^{−d_k} (Alg. 3 line 14), per row in the log domain (the iterative path);
  // the sign is the one that makes most rows positive.
  const auto t2 = Clock::now();
  const Eigen::SparseMatrix<double, Eigen::RowMajor> rows = pen.B;
  const Eigen::Index states = rows.rows();
  std::vector<SignedLog> u(static_cast<std::size_t>(states));
  const Eigen::VectorXd& d = pen.d;
  Eigen::VectorXd sw = s.w.size() == dim ? s.w : start;
  if (dense) {  // ẑ = U y already (unbalanced)
    for (Eigen::Index n = 0; n < states && z_dense.size() == states; ++n) {
      SignedLog& o = u[static_cast<std::size_t>(n)];
      o.sign = z_dense[n] > 0 ? 1 : (z_dense[n] < 0 ? -1 : 0);
      if (o.sign != 0) o.log_abs = std::log(std::abs(z_dense[n]));
    }
  } else
    kernels::parallel_for_chunks(
        states, 1024, options_.threads, [&](std::int64_t b, std::int64_t e) {
          for (std::int64_t n = b; n < e; ++n) {
            double mx = -std::numeric_limits<double>::infinity();
            for (decltype(rows)::InnerIterator it(rows, n); it; ++it) {
              const double t = it.value() * sw[it.col()];
              if (t != 0) mx = std::max(mx, std::log(std::abs(t)) - d[it.col()]);
            }
            if (!std::isfinite(mx)) continue;
            double sum = 0;
            for (decltype(rows)::InnerIterator it(rows, n); it; ++it) {
              const double t = it.value() * sw[it.col()];
              if (t != 0)
                sum += std::copysign(std::exp(std::log(std::abs(t)) - d[it.col()] - mx), t);
            }
            SignedLog& o = u[static_cast<std::size_t>(n)];
            o.sign = sum > 0 ? 1 : (sum < 0 ? -1 : 0);
            if (o.sign != 0) o.log_abs = mx + std::log(std::abs(sum));
          }
        });
  std::int64_t positive = 0, negative = 0;
  for (const SignedLog& o : u) (o.sign > 0 ? positive : negative) += o.sign != 0 ? 1 : 0;
  const int good = positive >= negative ? 1 : -1;
  double max_log = -std::numeric_limits<double>::infinity();
  for (const SignedLog& o : u)
    if (o.sign == good) max_log = std::max(max_log, o.log_abs);
  Eigen::VectorXd z_raw = Eigen::VectorXd::Zero(states);
  for (Eigen::Index n = 0; n < states; ++n) {
    const SignedLog& o = u[static_cast<std::size_t>(n)];
    if (o.sign == good) z_raw[n] = std::exp(o.log_abs - max_log);
  }
  const double lambda = std::isfinite(r.lambda) && r.lambda > 0 ? r.lambda : lambda_global_;
  FlooredDesirability f;
  if (std::isfinite(max_log)) {
    f = apply_nonpositive_policy(options_.nonpositive_policy, P_, weights_, lambda, z_raw,
                                 options_.z_floor);
  }
  store_values(r, std::move(f), std::isfinite(max_log), v_global_, "augmented");
  r.unpack_seconds = since(t2);
  r.seconds = since(t0);
  return r;
}

LocalizedLocalResult LocalizedLocalPlanner::plan(
    const Eigen::SparseVector<double>& p_passive) const {
  const auto t0 = Clock::now();
  DWPLAN_REQUIRE(p_passive.size() == tree_.states(),
                 "p_passive has " << p_passive.size() << " entries, the tree has " << tree_.states()
                                  << " states");
  const Eigen::VectorXd p1 = optimal_first_step_from_values(p_passive, v_global_);
  SparseOccupancy occ = occupancy_on_support(P_star_t_, P_, p1, k_lp_, options_.occupancy_drop);
  const Eigen::VectorXd& d = occ.d;
  const double occupancy_seconds = since(t0);

  // s = d |Ψ_{0:l−1}| (Alg. 3 line 11), one column per index; then Ψ_LP (line 12).
  const auto t1 = Clock::now();
  const std::int64_t candidates = dictionary_.size();
  Eigen::VectorXd scores(candidates);
  kernels::parallel_for_chunks(
      candidates, 256, options_.threads, [&](std::int64_t b, std::int64_t e) {
        for (std::int64_t c = b; c < e; ++c) {
          const WaveletId& id = dictionary_.ids[static_cast<std::size_t>(c)];
          double acc = 0;
          for (SparseMatrixD::InnerIterator it(tree_.scaling_functions(id.level), id.column); it;
               ++it)
            acc += d[it.row()] * std::abs(it.value());
          scores[c] = acc;
        }
      });
  const std::int64_t budget =
      static_cast<std::int64_t>(std::floor(options_.max_share * static_cast<double>(d.size())));
  std::vector<std::int64_t> selected;
  const std::int64_t k =
      std::min({options_.top_k > 0 ? options_.top_k : budget, budget, candidates});
  if (k > 0 && options_.selection == WaveletSelection::top_k) {
    LocalPlanOptions lo;
    lo.selection = WaveletSelection::top_k;
    lo.top_k = k;
    selected = select_wavelets(scores, lo);
  } else if (budget > 0 && candidates > 0 && options_.selection == WaveletSelection::threshold) {
    LocalPlanOptions lo;
    lo.selection = WaveletSelection::threshold;
    lo.score_threshold = options_.score_threshold;
    lo.max_wavelets = budget;
    selected = select_wavelets(scores, lo);
  }
  const double score_seconds = since(t1);

  LocalizedLocalResult r = solve(selected);
  r.first_step = p1;
  r.occupancy = std::move(occ.d);
  r.occupancy_dropped = occ.dropped_mass;
  r.occupancy_support = occ.max_support;
  r.scores = std::move(scores);
  r.occupancy_seconds = occupancy_seconds;
  r.score_seconds = score_seconds;
  r.seconds = since(t0);
  return r;
}

}  // namespace dwplan
