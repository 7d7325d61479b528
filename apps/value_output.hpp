#pragma once
// Value files of a full-resolution solution, as `dwplan solve` and `dwplan plan` write them.
//
// The desirability z = e^{−v} of a state far from the goal leaves double precision's range
// (e^{−v} is subnormal beyond v ≈ 708 and 0 beyond v ≈ 745; the fractal chain at depth 6 reaches
// v ≈ 850), so values, not desirabilities, are what is always on disk (issue 14):
//   v.csv      header "v", one v_n per state, min v = 0 — always written;
//   log_z.csv  header "log_z", log z_n = −v_n — always written;
//   z.csv      header "z", z_n with max z = 1 — written only when every z_n is a normal positive
//              double (z_n ≥ DBL_MIN ≈ 2.2e-308, i.e. v range ≤ 708.39), so that no written z is
//              ever 0, subnormal, Inf or NaN because of range; otherwise it is left out and
//              v.csv / log_z.csv hold the solution.
// All three with 17 significant digits (a double reads back bit-identical).
#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include <string>

#include "dwplan/io/atomic_output.hpp"

namespace dwplan::cli {

/// Writes `values` as a one-column CSV with `header`, 17 significant digits.
void write_column(const OutputDirectory& out, const std::string& name, const std::string& header,
                  const Eigen::VectorXd& values);

/// Throws std::runtime_error naming `what` and the first state whose value is NaN or ±Inf: a value
/// file never holds one (a solver that produced one reports a status instead).
void require_finite_values(const Eigen::VectorXd& v, const std::string& what);

/// Writes v.csv, log_z.csv and (by the rule above) z.csv. `plain_z`, when given, is the plain
/// solver's Perron vector whose v = −log z this is: it is written to z.csv as it is (the plain
/// path's files stay bit-identical to the solver's output); otherwise z_n = e^{−(v_n − min v)}.
/// Returns the summary entry {"v", "log_z", "z" (file name or null), "z_rule"}.
nlohmann::json write_value_files(const OutputDirectory& out, const Eigen::VectorXd& v,
                                 const Eigen::VectorXd* plain_z = nullptr);

}  // namespace dwplan::cli
