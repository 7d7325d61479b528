#include "dwplan/planning/desirability_policy.hpp"

#include <Eigen/SparseCore>
#include <cmath>
#include <cstring>
#include <vector>

#include "dwplan/error.hpp"
#include "dwplan/planning/mmatrix_solver.hpp"

namespace dwplan {
Eigen::VectorXd normalize_desirability(const Eigen::VectorXd& z_raw, double z_floor) {
  DWPLAN_REQUIRE(z_floor > 0 && z_floor < 1, "z_floor = " << z_floor << " must be in (0, 1)");
  DWPLAN_REQUIRE(z_raw.size() > 0 && z_raw.allFinite(), "desirability is empty or not finite");
  Eigen::VectorXd z = z_raw.sum() < 0 ? Eigen::VectorXd(-z_raw) : z_raw;
  const double zmax = z.maxCoeff();
  DWPLAN_REQUIRE(zmax > 0, "desirability has no positive entry");
  return z / zmax;
}

void finish_floored(FlooredDesirability& out, double z_floor) {
  out.v.resize(out.z.size());
  for (Eigen::Index n = 0; n < out.z.size(); ++n) {
    if (!(out.z[n] >= z_floor)) {  // also catches NaN from a failed completion
      out.z[n] = z_floor;
      ++out.floored;
    }
    out.v[n] = -std::log(out.z[n]);
  }
}

const char* to_string(NonpositivePolicy policy) {
  return policy == NonpositivePolicy::constant_floor ? "constant_floor" : "bellman_completion";
}

NonpositivePolicy parse_nonpositive_policy(const char* name) {
  if (std::strcmp(name, "constant_floor") == 0) return NonpositivePolicy::constant_floor;
  if (std::strcmp(name, "bellman_completion") == 0) return NonpositivePolicy::bellman_completion;
  DWPLAN_REQUIRE(false, "nonpositive policy '" << name
                                               << "' is not one of constant_floor, "
                                                  "bellman_completion");
  return NonpositivePolicy::constant_floor;
}

FlooredDesirability floor_desirability(const Eigen::VectorXd& z_raw, double z_floor) {
  FlooredDesirability out;
  out.z = normalize_desirability(z_raw, z_floor);
  for (Eigen::Index n = 0; n < out.z.size(); ++n)
    if (out.z[n] <= 0) ++out.nonpositive;
  finish_floored(out, z_floor);
  return out;
}

FlooredDesirability complete_desirability(const TransitionMatrix& P,
                                          const Eigen::VectorXd& q_weights, double lambda_hat,
                                          const Eigen::VectorXd& z_raw, double z_floor,
                                          const Eigen::VectorXd& log_r) {
  return complete_desirability_on(P, q_weights, lambda_hat, z_raw, {}, z_floor, log_r);
}

FlooredDesirability complete_desirability_on(const TransitionMatrix& P,
                                             const Eigen::VectorXd& q_weights, double lambda_hat,
                                             const Eigen::VectorXd& z_raw,
                                             const std::vector<char>& region, double z_floor,
                                             const Eigen::VectorXd& log_r) {
  const Eigen::Index N = P.rows();
  DWPLAN_REQUIRE(P.cols() == N && z_raw.size() == N && q_weights.size() == N,
                 "complete_desirability: P is " << P.rows() << " x " << P.cols() << ", q has "
                                                << q_weights.size() << " and z has " << z_raw.size()
                                                << " values");
  DWPLAN_REQUIRE(region.empty() || static_cast<Eigen::Index>(region.size()) == N,
                 "complete_desirability: the region has " << region.size() << " entries for " << N
                                                          << " states");
  DWPLAN_REQUIRE(log_r.size() == 0 || log_r.size() == N, "complete_desirability: the measure has "
                                                             << log_r.size() << " entries for " << N
                                                             << " states");
  DWPLAN_REQUIRE(std::isfinite(lambda_hat) && lambda_hat > 0,
                 "complete_desirability: lambda_hat = " << lambda_hat << " must be > 0");
  FlooredDesirability out;
  out.z = normalize_desirability(z_raw, z_floor);

  // F = the region and the entries below the floor, numbered in state order.
  std::vector<Eigen::Index> position(static_cast<std::size_t>(N), -1);
  std::vector<Eigen::Index> rows;  // F in order: rows[position[n]] = n
  Eigen::Index m = 0;
  for (Eigen::Index n = 0; n < N; ++n) {
    if (out.z[n] <= 0) ++out.nonpositive;
    const bool in_region = !region.empty() && region[static_cast<std::size_t>(n)] != 0;
    if (in_region || out.z[n] < z_floor) {
      position[static_cast<std::size_t>(n)] = m++;
      rows.push_back(n);
    }
  }
  if (m == N) {
    // Nothing left to serve as boundary values: keep the projection (floored below).
    finish_floored(out, z_floor);
    return out;
  }
  if (m > 0) {
    // (λ̂ I − Q_F P_FF) z_F = Q_F P_FK ẑ_K, assembled by rows straight into compressed storage
    // (positions are increasing in n, so each row's columns come sorted; the diagonal λ̂ − a_nn
    // is summed in the order setFromTriplets would).
    MMatrixSolver::RowMatrix A(m, m);
    {
      Eigen::Index capacity = m;
      for (Eigen::Index n : rows) capacity += P.outerIndexPtr()[n + 1] - P.outerIndexPtr()[n];
      A.resizeNonZeros(capacity);
    }
    int* const outer = A.outerIndexPtr();
    int* const inner = A.innerIndexPtr();
    double* const values = A.valuePtr();
    int at = 0;
    outer[0] = 0;
    Eigen::VectorXd rhs = Eigen::VectorXd::Zero(m);
    for (Eigen::Index n = 0; n < N; ++n) {
      const Eigen::Index row = position[static_cast<std::size_t>(n)];
      if (row < 0) continue;
      bool diagonal = false;
      for (TransitionMatrix::InnerIterator it(P, n); it; ++it) {
        const Eigen::Index col = position[static_cast<std::size_t>(it.index())];
        const double a = q_weights[n] * it.value();
        if (col < 0) {
          rhs[row] += a * out.z[it.index()];
          continue;
        }
        if (!diagonal && col >= row) {
          diagonal = true;
          inner[at] = static_cast<int>(row);
          values[at] = lambda_hat;
          if (col == row) {
            values[at++] += -a;
            continue;
          }
          ++at;
        }
        inner[at] = static_cast<int>(col);
        values[at++] = -a;
      }
      if (!diagonal) {
        inner[at] = static_cast<int>(row);
        values[at++] = lambda_hat;
      }
      outer[row + 1] = at;
    }
    A.resizeNonZeros(at);
    MMatrixSolver solver;
    Eigen::VectorXd zF;
    const Eigen::VectorXd log_measure =
        log_r.size() == N ? bellman_log_measure(log_r, q_weights, rows) : Eigen::VectorXd();
    if (solver.factorize(std::move(A), log_measure)) zF = solver.solve(rhs);
    out.method = solver.method();
    for (Eigen::Index n = 0; n < N; ++n) {
      const Eigen::Index row = position[static_cast<std::size_t>(n)];
      if (row < 0) continue;
      const double value = zF.size() == m ? zF[row] : 0.0;
      out.z[n] = std::isfinite(value) && value > 0 ? value : 0.0;  // 0: floored by finish_floored()
    }
    const double zmax = out.z.maxCoeff();
    if (zmax > 1) out.z /= zmax;  // a region holding the old maximum may exceed it
    for (Eigen::Index n = 0; n < N; ++n)
      if (position[static_cast<std::size_t>(n)] >= 0 && out.z[n] >= z_floor) ++out.completed;
  }
  finish_floored(out, z_floor);
  return out;
}

FlooredDesirability apply_nonpositive_policy(NonpositivePolicy policy, const TransitionMatrix& P,
                                             const Eigen::VectorXd& q_weights, double lambda_hat,
                                             const Eigen::VectorXd& z_raw, double z_floor,
                                             const Eigen::VectorXd& log_r) {
  if (policy == NonpositivePolicy::constant_floor) return floor_desirability(z_raw, z_floor);
  return complete_desirability(P, q_weights, lambda_hat, z_raw, z_floor, log_r);
}

}  // namespace dwplan
