#include "cli_common.hpp"

#include <chrono>

namespace dwplan::cli {
namespace {
const auto process_start = std::chrono::steady_clock::now();
}

double elapsed_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - process_start).count();
}

void add_common_options(CLI::App& command, CommonOptions& options) {
  command.add_option("--out", options.out, "Output directory (created if missing)")->required();
  command.add_option("--threads", options.threads, "Worker threads (0 = all cores)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  command.add_flag("--quiet", options.quiet, "Print nothing but errors");
}

nlohmann::json to_json(const ErrorStats& stats) {
  return {{"median", stats.median}, {"p95", stats.p95}, {"max", stats.max}, {"count", stats.count}};
}

nlohmann::json to_json(const ChainSummary& s) {
  const ConsistencyReport& c = s.consistency;
  return {
      {"states", s.states},
      {"dim", s.dim},
      {"nnz", s.nnz},
      {"nnz_per_row",
       {{"min", s.nnz_row_min}, {"median", s.nnz_row_median}, {"max", s.nnz_row_max}}},
      {"removed_by_obstacles", s.removed_by_obstacles},
      {"kde_bandwidth", s.kde_bandwidth},
      {"threads", s.threads},
      {"seconds",
       {{"kde", s.kde_seconds},
        {"moments", s.moments_seconds},
        {"assembly", s.assembly_seconds},
        {"consistency", s.consistency_seconds}}},
      {"consistency",
       {{"all",
         {{"mean_error", to_json(c.mean_error_all)},
          {"cov_error", to_json(c.cov_error_all)},
          {"diffusion_ratio", to_json(c.diffusion_ratio_all)}}},
        {"interior",
         {{"mean_error", to_json(c.mean_error_interior)},
          {"cov_error", to_json(c.cov_error_interior)},
          {"diffusion_ratio", to_json(c.diffusion_ratio_interior)}}}}},
  };
}

}  // namespace dwplan::cli
