#pragma once
// Internal helpers shared by the Perron solvers (not installed).
#include <Eigen/Core>

#include <chrono>

#include "dwplan/planning/perron_solvers.hpp"

namespace dwplan::detail {

class WallTimer {
 public:
  WallTimer() : start_(std::chrono::steady_clock::now()) {}
  double seconds() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }

 private:
  std::chrono::steady_clock::time_point start_;
};

/// options.start, or all ones when empty (options already validated for size n).
Eigen::VectorXd start_vector(const EigenOptions& options, Eigen::Index n);

/// The Krylov dimension to use: options.krylov_dimension or min(n, 20).
int krylov_dimension(const EigenOptions& options, Eigen::Index n);

/// Sets result.lambda (Rayleigh quotient) and result.residual for result.z (one mat-vec, counted).
void verify_residual(const LinearOperator& A, EigenResult& result);

/// The common ending of every solver: with result.z set (possibly empty) and `claimed` telling
/// whether the algorithm believes it converged, applies the Perron post-processing (if
/// options.perron), verifies the residual (unless `residual_known` and nothing changed), and sets
/// result.status and result.message. `detail` prefixes the message.
void finalize(const LinearOperator& A, const EigenOptions& options, bool claimed,
              bool residual_known, const std::string& detail, EigenResult& result);

}  // namespace dwplan::detail
