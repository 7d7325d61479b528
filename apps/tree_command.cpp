// `dwplan tree`: phase (ii) — the diffusion wavelet tree of T = Pᵀ (Algorithm 1).
// Writes DIR/tree.dwt (dwplan/tree/tree_io.hpp) and DIR/summary.json (last) with one entry per
// level.
#include <iomanip>
#include <iostream>
#include <memory>

#include "chain_source.hpp"
#include "cli_common.hpp"
#include "dwplan/io/atomic_output.hpp"
#include "dwplan/tree/diffusion_wavelet_tree.hpp"
#include "dwplan/tree/localization.hpp"
#include "dwplan/tree/tree_io.hpp"

namespace dwplan::cli {
namespace {

struct TreeCommandOptions {
  CommonOptions common;
  ChainSourceOptions source;
  TreeOptions tree;
  std::string engine = "gram-schmidt";
};

int count_labels(const std::vector<int>& labels) {
  int count = 0;
  for (int label : labels) count = std::max(count, label + 1);
  return count;
}

void run_tree(const TreeCommandOptions& o) {
  const ChainSource source = load_chain_source(o.source, o.common.threads);
  TreeOptions tree_options = o.tree;
  tree_options.engine = kernels::qr_engine_from_string(o.engine);
  tree_options.threads = o.common.threads;
  const Eigen::MatrixXd coordinates = source.chain.states;
  const DiffusionWaveletTree tree =
      DiffusionWaveletTree::build(source.chain.P, tree_options, &coordinates);

  // Localization of the scaling functions against rooms and groups (paper Fig. 2), when known.
  nlohmann::json levels = nlohmann::json::array();
  const bool labelled = !source.room.empty();
  Eigen::VectorXd stationary;
  if (labelled) stationary = stationary_distribution(source.chain.P);
  for (const TreeLevelSummary& l : tree.summary().levels) {
    nlohmann::json level = {{"level", l.level},
                            {"dim", l.dim},
                            {"wavelet_dim", l.wavelet_dim},
                            {"nnz_operator", l.nnz_operator},
                            {"nnz_basis_change", l.nnz_basis_change},
                            {"rank_count", l.rank_count},
                            {"identity_basis", l.identity_basis},
                            {"nnz_wavelets", l.nnz_wavelets},
                            {"nnz_scaling", l.nnz_scaling},
                            {"precision", l.precision},
                            {"orthonormality_error", l.orthonormality_error},
                            {"scaling_orthonormality_error", l.scaling_orthonormality_error},
                            {"seconds", l.seconds}};
    if (labelled) {
      const SparseMatrixD& phi = tree.scaling_functions(l.level);
      const LocalizationReport rooms = localization(phi, source.room, stationary);
      const LocalizationReport groups = localization(phi, source.group, stationary);
      level["rooms"] = {{"in_span", rooms.in_span},
                        {"median_concentration", rooms.median_concentration}};
      level["groups"] = {{"in_span", groups.in_span},
                         {"median_concentration", groups.median_concentration}};
    }
    levels.push_back(level);
  }

  const OutputDirectory out(o.common.out);    // creates DIR
  save_tree(tree, out.path() + "/tree.dwt");  // atomic by itself (temporary + rename)
  const TreeSummary& s = tree.summary();
  nlohmann::json summary = {{"command", "tree"},
                            {"engine", s.engine},
                            {"precision", s.precision},
                            {"stop_reason", s.stop_reason},
                            {"threads", s.threads},
                            {"max_precision_error", s.max_precision_error},
                            {"max_orthonormality_error", s.max_orthonormality_error},
                            {"total_nnz", s.total_nnz},
                            {"tree_seconds", s.seconds},
                            {"chain", to_json(source.chain.summary)},
                            {"levels", levels},
                            {"wall_seconds", elapsed_seconds()}};
  if (labelled) {
    summary["room_level"] = first_level_at_most(tree, 2 * count_labels(source.room));
    summary["group_level"] = first_level_at_most(tree, 2 * count_labels(source.group));
  }
  out.write_text("summary.json", summary.dump(2) + "\n");

  if (!o.common.quiet) {
    std::cout << "tree: " << tree.levels() << " levels, engine " << s.engine << ", eps "
              << s.precision << ", " << s.seconds << " s (" << s.threads << " threads)\n";
    std::cout << " level     dim       nnz(T_j)   nnz(Phi_j)  precision   orth.err";
    if (labelled) std::cout << "  rooms in-span/conc  groups in-span/conc";
    std::cout << "\n";
    for (std::size_t j = 0; j < levels.size(); ++j) {
      const nlohmann::json& l = levels[j];
      std::cout << std::setw(6) << l["level"].get<int>() << std::setw(8)
                << l["dim"].get<std::int64_t>() << std::setw(15)
                << l["nnz_operator"].get<std::int64_t>() << std::setw(13)
                << l["nnz_scaling"].get<std::int64_t>() << std::setw(11) << std::setprecision(3)
                << l["precision"].get<double>() << std::setw(11)
                << l["orthonormality_error"].get<double>();
      if (labelled) {
        std::cout << std::setw(10) << l["rooms"]["in_span"].get<double>() << "/" << std::setw(5)
                  << l["rooms"]["median_concentration"].get<double>() << std::setw(13)
                  << l["groups"]["in_span"].get<double>() << "/" << std::setw(5)
                  << l["groups"]["median_concentration"].get<double>();
      }
      std::cout << "\n";
    }
    std::cout << "  wrote " << o.common.out << "/{tree.dwt, summary.json}\n";
  }
}

}  // namespace

void add_tree_command(CLI::App& app) {
  auto options = std::make_shared<TreeCommandOptions>();
  CLI::App* command = app.add_subcommand(
      "tree", "Build the diffusion wavelet tree of a chain (phase ii, Algorithm 1)");
  add_common_options(*command, options->common);
  add_chain_source_options(*command, options->source, /*allow_saved=*/true);
  command->add_option("--eps", options->tree.precision, "QR precision epsilon")
      ->capture_default_str();
  command->add_option("--levels", options->tree.max_levels, "Maximum number of levels J")
      ->capture_default_str();
  command->add_option("--stop-dim", options->tree.stop_dim, "Stop once dim V_j <= this")
      ->capture_default_str();
  command
      ->add_option("--block-size", options->tree.block_size,
                   "Columns per leaf block of the blocked QR (>= 16)")
      ->capture_default_str();
  command
      ->add_option("--drop", options->tree.drop_threshold,
                   "Relative drop threshold of the QR (< 0: 1e-3 * eps)")
      ->capture_default_str();
  command
      ->add_option("--identity-rank-ratio", options->tree.identity_rank_ratio,
                   "Keep V_{j+1} = V_j when the QR rank is >= this share of dim V_j")
      ->capture_default_str();
  command->add_option("--engine", options->engine, "QR engine: gram-schmidt or spqr")
      ->check(CLI::IsMember({"gram-schmidt", "spqr"}))
      ->capture_default_str();
  command->callback([options] { run_tree(*options); });
}

}  // namespace dwplan::cli
