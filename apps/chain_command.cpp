// `dwplan chain`: phase (i) — sampled states → kernel density → Markov chain P.
// Writes DIR/states.csv, DIR/density.csv, DIR/P.mtx, DIR/labels.csv (fractal only) and
// DIR/summary.json (last).
#include <iomanip>
#include <iostream>
#include <memory>

#include "chain_source.hpp"
#include "cli_common.hpp"
#include "dwplan/io/atomic_output.hpp"
#include "dwplan/io/matrix_market.hpp"

namespace dwplan::cli {
namespace {

struct ChainCommandOptions {
  CommonOptions common;
  ChainSourceOptions source;
};

void write_vector_csv(const Eigen::VectorXd& values, const std::string& header, std::ostream& out) {
  out << header << '\n' << std::setprecision(17);
  for (Eigen::Index i = 0; i < values.size(); ++i) out << values[i] << '\n';
}

void print_chain_summary(const ChainSummary& s) {
  const ConsistencyReport& c = s.consistency;
  std::cout << std::setprecision(4) << "chain: " << s.states << " states (d = " << s.dim
            << "), nnz " << s.nnz << ", per row min/median/max " << s.nnz_row_min << "/"
            << s.nnz_row_median << "/" << s.nnz_row_max << ", " << s.removed_by_obstacles
            << " transitions removed by walls\n"
            << "  KDE bandwidth " << s.kde_bandwidth << "; time KDE " << s.kde_seconds
            << " s, assembly " << s.assembly_seconds << " s, threads " << s.threads << "\n"
            << "  consistency (median / p95 / max), interior states: mean error "
            << c.mean_error_interior.median << " / " << c.mean_error_interior.p95 << " / "
            << c.mean_error_interior.max << " std, covariance error " << c.cov_error_interior.median
            << " / " << c.cov_error_interior.p95 << " / " << c.cov_error_interior.max
            << ", diffusion ratio " << c.diffusion_ratio_interior.median << "\n";
}

void run_chain(const ChainCommandOptions& o) {
  MemoryGuard guard("dwplan chain", o.common.max_memory);
  ChainSourceOptions source_options = o.source;
  source_options.memory_check = [&](const ChainShape& shape) { guard.check(chain_memory(shape)); };
  const ChainSource source = load_chain_source(source_options, o.common.threads);
  const MarkovChain& chain = source.chain;

  const OutputDirectory out(o.common.out);
  out.write("states.csv", [&](std::ostream& s) { write_states_csv(chain.states, s); });
  out.write("density.csv", [&](std::ostream& s) { write_vector_csv(chain.density, "density", s); });
  out.write("P.mtx", [&](std::ostream& s) { write_matrix_market(chain.P, s); });
  if (!source.room.empty()) {
    out.write("labels.csv", [&](std::ostream& s) {
      s << "room,group\n";
      for (std::size_t i = 0; i < source.room.size(); ++i)
        s << source.room[i] << ',' << source.group[i] << '\n';
    });
  }
  nlohmann::json summary = {{"command", "chain"},
                            {"world", o.source.world.world},
                            {"dynamics", o.source.dynamics},
                            {"h", o.source.chain.h},
                            {"sigma", o.source.sigma},
                            {"mahalanobis_radius", o.source.chain.mahalanobis_radius},
                            {"importance_weights", o.source.chain.importance_weights},
                            {"chain", to_json(chain.summary)},
                            {"P_bytes", chain.P.nonZeros() * (sizeof(double) + sizeof(int)) +
                                            (chain.P.rows() + 1) * sizeof(int)},
                            {"memory", guard.json()},
                            {"wall_seconds", elapsed_seconds()}};
  if (o.source.world.world == "fractal") summary["depth"] = o.source.world.fractal.depth;
  out.write_text("summary.json", summary.dump(2) + "\n");

  if (!o.common.quiet) {
    print_chain_summary(chain.summary);
    std::cout << "  wrote " << o.common.out << "/{states.csv, density.csv, P.mtx, summary.json}\n";
  }
}

}  // namespace

void add_chain_command(CLI::App& app) {
  auto options = std::make_shared<ChainCommandOptions>();
  CLI::App* command = app.add_subcommand(
      "chain", "Build the sampled Markov chain P of a world (phase i, eq. approx_Gaussian)");
  add_common_options(*command, options->common);
  add_chain_source_options(*command, options->source, /*allow_saved=*/false);
  command->callback([options] { run_chain(*options); });
}

}  // namespace dwplan::cli
