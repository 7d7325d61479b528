#include "value_output.hpp"

#include <cfloat>
#include <cmath>
#include <iomanip>
#include <sstream>
#include <stdexcept>

#include "dwplan/error.hpp"

namespace dwplan::cli {
namespace {

// Every entry a normal positive double (the z.csv rule of the header).
bool all_normal_positive(const Eigen::VectorXd& z) {
  for (Eigen::Index n = 0; n < z.size(); ++n)
    if (!(std::isfinite(z[n]) && z[n] >= DBL_MIN)) return false;
  return true;
}

}  // namespace

void write_column(const OutputDirectory& out, const std::string& name, const std::string& header,
                  const Eigen::VectorXd& values) {
  out.write(name, [&](std::ostream& s) {
    s << header << '\n' << std::setprecision(17);
    for (Eigen::Index i = 0; i < values.size(); ++i) s << values[i] << '\n';
  });
}

void require_finite_values(const Eigen::VectorXd& v, const std::string& what) {
  for (Eigen::Index n = 0; n < v.size(); ++n) {
    if (!std::isfinite(v[n])) {
      std::ostringstream message;
      message << what << ": state " << n << " has the value " << v[n]
              << "; no value file is written with a NaN or Inf";
      throw std::runtime_error(message.str());
    }
  }
}

nlohmann::json write_value_files(const OutputDirectory& out, const Eigen::VectorXd& v,
                                 const Eigen::VectorXd* plain_z) {
  require_finite_values(v, "v");
  DWPLAN_DEMAND(plain_z == nullptr || plain_z->size() == v.size(),
                "write_value_files: z has " << plain_z->size() << " entries, v " << v.size());
  const nlohmann::json z_rule =
      "written only when every z = e^-(v - min v) is a normal double (v range <= 708.39)";
  Eigen::VectorXd z;
  if (plain_z != nullptr) {
    z = *plain_z;
  } else {
    const double v_min = v.minCoeff();
    z = (-(v.array() - v_min)).exp().matrix();
  }
  write_column(out, "v.csv", "v", v);
  write_column(out, "log_z.csv", "log_z", -v);
  const bool z_ok = all_normal_positive(z);
  if (z_ok) write_column(out, "z.csv", "z", z);
  return {{"v", "v.csv"},
          {"log_z", "log_z.csv"},
          {"z", z_ok ? nlohmann::json("z.csv") : nlohmann::json(nullptr)},
          {"z_rule", z_rule}};
}

}  // namespace dwplan::cli
