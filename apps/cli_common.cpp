#include "cli_common.hpp"

#include <chrono>
#include <iostream>
#include <stdexcept>
#include <vector>

#include "dwplan/planning/linear_operator.hpp"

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
  command.add_option("--max-memory", options.max_memory,
                     "Refuse to start when the estimated peak memory exceeds this (e.g. 2GiB, "
                     "512MiB; default: the machine's available memory; none = no check)");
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

nlohmann::json to_json(const std::vector<LevelAccuracy>& table) {
  nlohmann::json rows = nlohmann::json::array();
  for (const LevelAccuracy& a : table) {
    rows.push_back({{"level", a.level},
                    {"dim", a.dim},
                    {"rms_v_error", a.rms_v},
                    {"max_v_error", a.max_v},
                    {"lambda_error", a.lambda_error},
                    {"mean_kl", a.mean_kl},
                    {"nonpositive", a.nonpositive},
                    {"floored", a.floored},
                    {"completed", a.completed},
                    {"method", a.method},
                    {"iterations", a.iterations},
                    {"cold_iterations", a.cold_iterations},
                    {"seconds", a.seconds},
                    {"cold_seconds", a.cold_seconds}});
  }
  return rows;
}

ExactReference solve_exact_reference(const TransitionMatrix& P, const Task& task, int threads,
                                     const std::string& command) {
  const Eigen::VectorXd weights = task.weights();  // QPOperator keeps a reference
  const QPOperator qp(P, weights, threads);
  EigenOptions options;
  options.tolerance = 1e-12;
  std::vector<PerronSolver> candidates = {PerronSolver::shift_invert};
  if (P.rows() <= 3000) candidates.push_back(PerronSolver::dense);
  candidates.push_back(PerronSolver::arnoldi_spectra);
  ExactReference exact;
  for (PerronSolver solver : candidates) {
    exact.result = solve_perron(solver, qp, options);
    exact.solver = solver;
    if (exact.result.ok()) return exact;
    std::cerr << "dwplan " << command << ": warning: reference solver " << to_string(solver) << ": "
              << to_string(exact.result.status) << ": " << exact.result.message << "\n";
  }
  throw std::runtime_error("no full-resolution solver converged for the reference solution");
}

}  // namespace dwplan::cli
