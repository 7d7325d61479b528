#include "dwplan/planning/task.hpp"

#include <cmath>

#include "dwplan/error.hpp"

namespace dwplan {

void Task::validate(std::int64_t states) const {
  DWPLAN_REQUIRE(std::isfinite(h) && h > 0, "task.h = " << h << " must be positive and finite");
  DWPLAN_REQUIRE(q.size() == states,
                 "task.q has " << q.size() << " values but the chain has " << states << " states");
  for (Eigen::Index n = 0; n < q.size(); ++n) {
    DWPLAN_REQUIRE(std::isfinite(q[n]), "task.q[" << n << "] = " << q[n] << " is not finite");
    DWPLAN_REQUIRE(h * std::abs(q[n]) <= 700.0, "task.q[" << n << "] = " << q[n]
                                                          << " with h = " << h
                                                          << " gives h·|q| > 700 (exp overflows)");
  }
}

Eigen::VectorXd Task::weights() const { return (-h * q.array()).exp().matrix(); }

Eigen::VectorXd value_from_desirability(const Eigen::VectorXd& z) {
  Eigen::VectorXd v(z.size());
  for (Eigen::Index n = 0; n < z.size(); ++n) {
    DWPLAN_DEMAND(std::isfinite(z[n]) && z[n] > 0,
                  "value_from_desirability: z[" << n << "] = " << z[n] << " is not positive");
    v[n] = -std::log(z[n]);
  }
  return v;
}

double average_cost(double lambda, double h) {
  DWPLAN_REQUIRE(lambda > 0 && std::isfinite(lambda), "lambda = " << lambda << " must be > 0");
  DWPLAN_REQUIRE(h > 0 && std::isfinite(h), "h = " << h << " must be > 0");
  return -std::log(lambda) / h;
}

}  // namespace dwplan
