// `dwplan chain`: phase (i) — sampled states → kernel density → Markov chain P.
// Writes DIR/states.csv, DIR/density.csv, DIR/P.mtx, DIR/labels.csv (fractal only) and
// DIR/summary.json (last).
#include <iomanip>
#include <iostream>
#include <memory>

#include "cli_common.hpp"
#include "dwplan/atomic_output.hpp"
#include "dwplan/dynamics.hpp"
#include "dwplan/error.hpp"
#include "dwplan/markov_chain.hpp"
#include "dwplan/matrix_market.hpp"
#include "world_source.hpp"

namespace dwplan::cli {
namespace {

struct ChainCommandOptions {
  CommonOptions common;
  WorldSourceOptions source;
  ChainOptions chain;
  std::string dynamics = "single";
  double sigma = 1.0;
  double gain = 9.81;
};

std::unique_ptr<Dynamics> make_dynamics(const ChainCommandOptions& o, int dim) {
  if (o.dynamics == "single") return std::make_unique<SingleIntegrator>(dim, o.sigma);
  DWPLAN_REQUIRE(dim == 2, "--dynamics double needs 2-D states (r, v), got dimension " << dim);
  return std::make_unique<DoubleIntegrator>(o.gain, o.sigma);
}

void write_vector_csv(const Eigen::VectorXd& values, const std::string& header, std::ostream& out) {
  out << header << '\n' << std::setprecision(17);
  for (Eigen::Index i = 0; i < values.size(); ++i) out << values[i] << '\n';
}

void run_chain(const ChainCommandOptions& o) {
  WorldSource source = load_world_source(o.source);
  ChainOptions chain_options = o.chain;
  chain_options.threads = o.common.threads;
  chain_options.kde.threads = o.common.threads;
  const std::unique_ptr<Dynamics> dynamics =
      make_dynamics(o, static_cast<int>(source.states.cols()));
  const MarkovChain chain =
      build_markov_chain(source.states, *dynamics, source.world_ptr(), chain_options);

  const OutputDirectory out(o.common.out);
  out.write("states.csv", [&](std::ostream& s) { write_states_csv(chain.states, s); });
  out.write("density.csv", [&](std::ostream& s) { write_vector_csv(chain.density, "density", s); });
  out.write("P.mtx", [&](std::ostream& s) { write_matrix_market(chain.P, s); });
  if (source.fractal && !source.fractal->room.empty()) {
    out.write("labels.csv", [&](std::ostream& s) {
      s << "room,group\n";
      for (std::size_t i = 0; i < source.fractal->room.size(); ++i)
        s << source.fractal->room[i] << ',' << source.fractal->group[i] << '\n';
    });
  }
  nlohmann::json summary = {{"command", "chain"},
                            {"world", o.source.world},
                            {"dynamics", o.dynamics},
                            {"h", chain_options.h},
                            {"sigma", o.sigma},
                            {"mahalanobis_radius", chain_options.mahalanobis_radius},
                            {"importance_weights", chain_options.importance_weights},
                            {"chain", to_json(chain.summary)},
                            {"P_bytes", chain.P.nonZeros() * (sizeof(double) + sizeof(int)) +
                                            (chain.P.rows() + 1) * sizeof(int)},
                            {"wall_seconds", elapsed_seconds()}};
  if (o.source.world == "fractal") summary["depth"] = o.source.fractal.depth;
  out.write_text("summary.json", summary.dump(2) + "\n");

  if (!o.common.quiet) {
    const ChainSummary& s = chain.summary;
    const ConsistencyReport& c = s.consistency;
    std::cout << std::setprecision(4) << "chain: " << s.states << " states (d = " << s.dim
              << "), nnz " << s.nnz << ", per row min/median/max " << s.nnz_row_min << "/"
              << s.nnz_row_median << "/" << s.nnz_row_max << ", " << s.removed_by_obstacles
              << " transitions removed by walls\n"
              << "  KDE bandwidth " << s.kde_bandwidth << "; time KDE " << s.kde_seconds
              << " s, assembly " << s.assembly_seconds << " s, threads " << s.threads << "\n"
              << "  consistency (median / p95 / max), interior states: mean error "
              << c.mean_error_interior.median << " / " << c.mean_error_interior.p95 << " / "
              << c.mean_error_interior.max << " std, covariance error "
              << c.cov_error_interior.median << " / " << c.cov_error_interior.p95 << " / "
              << c.cov_error_interior.max << ", diffusion ratio "
              << c.diffusion_ratio_interior.median << "\n"
              << "  wrote " << o.common.out << "/{states.csv, density.csv, P.mtx, summary.json}\n";
  }
}

}  // namespace

void add_chain_command(CLI::App& app) {
  auto options = std::make_shared<ChainCommandOptions>();
  CLI::App* command = app.add_subcommand(
      "chain", "Build the sampled Markov chain P of a world (phase i, eq. approx_Gaussian)");
  add_common_options(*command, options->common);
  add_world_source_options(*command, options->source);
  command->add_option("--dynamics", options->dynamics, "single (integrator) or double")
      ->check(CLI::IsMember({"single", "double"}))
      ->capture_default_str();
  command->add_option("--h", options->chain.h, "Time step h")->capture_default_str();
  command->add_option("--sigma", options->sigma, "Noise level sigma")->capture_default_str();
  command->add_option("--gain", options->gain, "Double-integrator gain (g)")->capture_default_str();
  command
      ->add_option("--radius", options->chain.mahalanobis_radius,
                   "Gaussian truncation radius (Mahalanobis)")
      ->capture_default_str();
  command
      ->add_option("--kde-bandwidth", options->chain.kde.bandwidth,
                   "KDE bandwidth (0 = median distance to the 8th neighbour)")
      ->capture_default_str();
  command->add_flag("!--no-importance-weights", options->chain.importance_weights,
                    "Do not divide by the sample density");
  command->add_flag("--self-loops", options->chain.allow_self_loops,
                    "Give isolated states a self-loop instead of failing");
  command->callback([options] { run_chain(*options); });
}

}  // namespace dwplan::cli
