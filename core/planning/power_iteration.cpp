#include <cmath>
#include <sstream>

#include "dwplan/planning/perron_solvers.hpp"
#include "perron_common.hpp"

namespace dwplan {

EigenResult power_iteration(const LinearOperator& A, const EigenOptions& options) {
  detail::WallTimer timer;
  const Eigen::Index n = A.rows();
  options.validate(n);
  EigenResult result;
  Eigen::VectorXd x = detail::start_vector(options, n);
  x /= x.norm();
  Eigen::VectorXd y(n);
  bool converged = false, broke_down = false;
  double lambda = 0, residual = 0;
  for (int k = 0; k < options.max_iterations; ++k) {
    A.perform_op(x.data(), y.data());
    ++result.matvecs;
    result.iterations = k + 1;
    lambda = x.dot(y);  // ‖x‖ = 1
    residual = (y - lambda * x).norm();
    if (!std::isfinite(residual)) {
      broke_down = true;
      break;
    }
    if (residual <= options.tolerance) {
      converged = true;
      break;
    }
    const double ynorm = y.norm();
    if (!(ynorm > 0)) {
      broke_down = true;  // A x = 0: the start has no component along the top eigenvector
      break;
    }
    if (k + 1 < options.max_iterations) x = y / ynorm;
  }
  result.z = x;
  result.lambda = lambda;
  result.residual = residual;
  if (broke_down) {
    result.status = EigenStatus::numerical_issue;
    std::ostringstream why;
    why << "power iteration broke down at step " << result.iterations
        << " (A x is zero or not finite)";
    result.message = why.str();
  } else {
    detail::finalize(A, options, converged, true, "", result);
  }
  result.seconds = timer.seconds();
  return result;
}

}  // namespace dwplan
