// `dwplan tree`: phase (ii) — the diffusion wavelet tree of T = Pᵀ (Algorithm 1), localized
// (default; dwplan/tree/localized_tree.hpp, issue 13) or orthonormal (`--basis orthonormal`, the
// paper's exact construction; dwplan/tree/diffusion_wavelet_tree.hpp).
// Writes DIR/tree.dwt (dwplan/tree/tree_io.hpp; it records which basis it holds) and
// DIR/summary.json (last) with one entry per level.
#include <iomanip>
#include <iostream>
#include <limits>
#include <memory>
#include <utility>
#include <vector>

#include "chain_source.hpp"
#include "cli_common.hpp"
#include "dwplan/error.hpp"
#include "dwplan/io/atomic_output.hpp"
#include "dwplan/tree/diffusion_wavelet_tree.hpp"
#include "dwplan/tree/localization.hpp"
#include "dwplan/tree/localized_tree.hpp"
#include "dwplan/tree/tree_io.hpp"
#include "progress.hpp"

namespace dwplan::cli {
namespace {

// Each basis's own default ε when --eps is not given (said in --help).
constexpr double kLocalizedEps = 1e-3;
constexpr double kOrthonormalEps = 1e-6;

struct TreeCommandOptions {
  CommonOptions common;
  ChainSourceOptions source;
  std::string basis = "localized";
  double eps = 0;
  CLI::Option* eps_option = nullptr;  // not given: the basis's default
  int max_levels = 40;
  std::int64_t stop_dim = 1;
  TreeOptions tree;  // orthonormal-only fields
  std::string engine = "gram-schmidt";
  LocalizedTreeOptions localized;  // localized-only fields
  /// Options that apply to one basis only, refused by name with the other.
  std::vector<std::pair<CLI::Option*, TreeBasis>> basis_only;
};

/// Localization of one level's unit-norm scaling functions against rooms and groups (paper
/// Fig. 2), when the chain has labels.
struct Labels {
  const ChainSource& source;
  Eigen::VectorXd stationary;
  explicit Labels(const ChainSource& s) : source(s) {
    if (labelled()) stationary = stationary_distribution(s.chain.P);
  }
  bool labelled() const { return !source.room.empty(); }
  void add(const SparseMatrixD& phi, nlohmann::json& level) const {
    if (!labelled()) return;
    const LocalizationReport rooms = localization(phi, source.room, stationary);
    const LocalizationReport groups = localization(phi, source.group, stationary);
    level["rooms"] = {{"in_span", rooms.in_span},
                      {"median_concentration", rooms.median_concentration}};
    level["groups"] = {{"in_span", groups.in_span},
                       {"median_concentration", groups.median_concentration}};
  }
  /// Room and group levels: the first level with dim ≤ 2 × rooms (groups); −1 if none.
  template <class Tree>
  void add_levels(const Tree& tree, nlohmann::json& summary) const {
    if (!labelled()) return;
    const auto first_at_most = [&](std::int64_t max_dim) {
      for (int j = 0; j <= tree.levels(); ++j)
        if (tree.dim(j) <= max_dim) return j;
      return -1;
    };
    summary["room_level"] = first_at_most(2 * label_count(source.room));
    summary["group_level"] = first_at_most(2 * label_count(source.group));
  }
  void print_header() const {
    if (labelled()) std::cout << "  rooms in-span/conc  groups in-span/conc";
    std::cout << "\n";
  }
  void print(const nlohmann::json& l) const {
    if (labelled()) {
      std::cout << std::setw(10) << l["rooms"]["in_span"].get<double>() << "/" << std::setw(5)
                << l["rooms"]["median_concentration"].get<double>() << std::setw(13)
                << l["groups"]["in_span"].get<double>() << "/" << std::setw(5)
                << l["groups"]["median_concentration"].get<double>();
    }
    std::cout << "\n";
  }
};

/// The orthonormal tree (Algorithm 1 as in the paper): builds, saves, returns summary.json.
nlohmann::json orthonormal_tree(const TreeCommandOptions& o, const ChainSource& source) {
  TreeOptions tree_options = o.tree;
  tree_options.precision = o.eps_option->count() > 0 ? o.eps : kOrthonormalEps;
  tree_options.max_levels = o.max_levels;
  tree_options.stop_dim = o.stop_dim;
  tree_options.engine = kernels::qr_engine_from_string(o.engine);
  tree_options.threads = o.common.threads;
  const Labels labels(source);  // before the tree, as in localized_tree
  const Eigen::MatrixXd coordinates = source.chain.states;
  const DiffusionWaveletTree tree =
      DiffusionWaveletTree::build(source.chain.P, tree_options, &coordinates);

  nlohmann::json levels = nlohmann::json::array();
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
    labels.add(tree.scaling_functions(l.level), level);
    levels.push_back(level);
  }
  const OutputDirectory out(o.common.out);    // creates DIR once the tree is built
  save_tree(tree, out.path() + "/tree.dwt");  // atomic by itself (temporary + rename)
  const TreeSummary& s = tree.summary();
  nlohmann::json summary = {{"command", "tree"},
                            {"basis", to_string(TreeBasis::orthonormal)},
                            {"engine", s.engine},
                            {"precision", s.precision},
                            {"stop_reason", s.stop_reason},
                            {"threads", s.threads},
                            {"max_precision_error", s.max_precision_error},
                            {"max_orthonormality_error", s.max_orthonormality_error},
                            {"total_nnz", s.total_nnz},
                            {"tree_seconds", s.seconds},
                            {"chain", to_json(source.chain.summary)},
                            {"levels", levels}};
  labels.add_levels(tree, summary);

  if (!o.common.quiet) {
    std::cout << "tree: " << tree.levels() << " levels, orthonormal basis, engine " << s.engine
              << ", eps " << s.precision << ", " << s.seconds << " s (" << s.threads
              << " threads)\n";
    std::cout << " level     dim       nnz(T_j)   nnz(Phi_j)  precision   orth.err";
    labels.print_header();
    for (const nlohmann::json& l : levels) {
      std::cout << std::setw(6) << l["level"].get<int>() << std::setw(8)
                << l["dim"].get<std::int64_t>() << std::setw(15)
                << l["nnz_operator"].get<std::int64_t>() << std::setw(13)
                << l["nnz_scaling"].get<std::int64_t>() << std::setw(11) << std::setprecision(3)
                << l["precision"].get<double>() << std::setw(11)
                << l["orthonormality_error"].get<double>();
      labels.print(l);
    }
  }
  return summary;
}

/// The localized tree (issue 13): builds, saves, returns summary.json.
nlohmann::json localized_tree(const TreeCommandOptions& o, const ChainSource& source) {
  LocalizedTreeOptions tree_options = o.localized;
  tree_options.precision = o.eps_option->count() > 0 ? o.eps : kLocalizedEps;
  tree_options.max_levels = o.max_levels;
  tree_options.stop_dim = o.stop_dim;
  tree_options.threads = o.common.threads;
  // The labels' stationary distribution (a sparse LU of P) before the tree, so that the two are
  // never resident together: depth 3, peak heap 732 MiB = the tree + 305 MiB of that LU.
  const Labels labels(source);
  const Eigen::MatrixXd coordinates = source.chain.states;
  const LocalizedTree tree = LocalizedTree::build(source.chain.P, tree_options, &coordinates);

  nlohmann::json levels = nlohmann::json::array();
  for (const LocalizedLevelSummary& l : tree.summary().levels) {
    nlohmann::json level = {{"level", l.level},
                            {"dim", l.dim},
                            {"next_dim", l.next_dim},
                            {"wavelet_dim", l.wavelet_dim},
                            {"nnz_basis_change", l.nnz_basis_change},
                            {"nnz_interpolation", l.nnz_interpolation},
                            {"nnz_operator", l.nnz_operator},
                            {"nnz_gram", l.nnz_gram},
                            {"nnz_scaling", l.nnz_scaling},
                            {"tolerance", l.tolerance},
                            {"span_precision", l.span_precision},
                            {"gram_condition", l.gram_condition},
                            {"gram_condition_dense", l.gram_condition_dense},
                            {"support_median", l.support_median},
                            {"support_p95", l.support_p95},
                            {"identity_basis", l.identity_basis},
                            {"leaf_blocks", l.leaf_blocks},
                            {"final_blocks", l.final_blocks},
                            {"seconds", l.seconds},
                            {"peak_rss_mib", l.peak_rss_mib}};
    labels.add(tree.scaling_functions(l.level), level);  // unit-norm Φ_j
    levels.push_back(level);
  }
  const OutputDirectory out(o.common.out);    // creates DIR once the tree is built
  save_tree(tree, out.path() + "/tree.dwt");  // atomic by itself (temporary + rename)
  const LocalizedTreeSummary& s = tree.summary();
  nlohmann::json summary = {{"command", "tree"},
                            {"basis", to_string(TreeBasis::localized)},
                            {"precision", s.precision},
                            {"operator_drop", s.operator_drop},
                            {"basis_drop", s.basis_drop},
                            {"stop_reason", s.stop_reason},
                            {"threads", s.threads},
                            {"max_span_precision", s.max_span_precision},
                            {"max_gram_condition", s.max_gram_condition},
                            {"tree_seconds", s.seconds},
                            {"chain", to_json(source.chain.summary)},
                            {"levels", levels}};
  labels.add_levels(tree, summary);

  if (!o.common.quiet) {
    std::cout << "tree: " << tree.levels() << " levels, localized basis, eps " << s.precision
              << ", " << s.seconds << " s (" << s.threads << " threads), stop: " << s.stop_reason
              << "\n";
    std::cout << " level     dim    nnz(R_j)   nnz(Phi_j)  span prec  cond(G_j)  support";
    labels.print_header();
    for (const nlohmann::json& l : levels) {
      // cond(G_j) is null in JSON when infinite (a singular Gram matrix).
      const double cond = l["gram_condition"].is_number() ? l["gram_condition"].get<double>()
                                                          : std::numeric_limits<double>::infinity();
      std::cout << std::setw(6) << l["level"].get<int>() << std::setw(8)
                << l["dim"].get<std::int64_t>() << std::setw(12)
                << l["nnz_operator"].get<std::int64_t>() << std::setw(13)
                << l["nnz_scaling"].get<std::int64_t>() << std::setw(11) << std::setprecision(3)
                << l["span_precision"].get<double>() << std::setw(11) << cond << std::setw(9)
                << l["support_median"].get<std::int64_t>();
      labels.print(l);
    }
  }
  return summary;
}

void run_tree(const TreeCommandOptions& o) {
  const TreeBasis basis = parse_tree_basis(o.basis);
  for (const auto& [option, only] : o.basis_only)
    DWPLAN_REQUIRE(option->count() == 0 || only == basis,
                   option->get_name()
                       << " applies to --basis " << to_string(only) << " only (this run builds the "
                       << to_string(basis) << " tree)");
  MemoryGuard guard("dwplan tree", o.common.max_memory);
  ChainSourceOptions source_options = o.source;
  source_options.memory_check = [&](const ChainShape& shape) {
    guard.check(tree_memory(shape, basis == TreeBasis::localized));
  };
  // A heartbeat on a terminal (progress.hpp): the tree of a large chain takes minutes.
  Progress progress({{"chain", 1}, {"tree", 20}}, o.common.quiet);
  progress.begin("chain", o.source.saved_chain.empty() ? "building" : "reading");
  const ChainSource source = load_chain_source(source_options, o.common.threads);
  progress.begin("tree", std::string(to_string(basis)) + " basis, " +
                             std::to_string(source.chain.P.rows()) + " states");
  nlohmann::json summary =
      basis == TreeBasis::localized ? localized_tree(o, source) : orthonormal_tree(o, source);
  progress.end();
  summary["memory"] = guard.json();
  summary["wall_seconds"] = elapsed_seconds();
  const OutputDirectory out(o.common.out);
  out.write_text("summary.json", summary.dump(2) + "\n");
  if (!o.common.quiet) std::cout << "  wrote " << o.common.out << "/{tree.dwt, summary.json}\n";
}

}  // namespace

void add_tree_command(CLI::App& app) {
  auto options = std::make_shared<TreeCommandOptions>();
  CLI::App* command = app.add_subcommand(
      "tree", "Build the diffusion wavelet tree of a chain (phase ii, Algorithm 1)");
  add_common_options(*command, options->common);
  add_chain_source_options(*command, options->source, /*allow_saved=*/true);
  command
      ->add_option("--basis", options->basis,
                   "localized (nested, local, not orthonormal; issue 13) or orthonormal (the "
                   "paper's exact construction; `dwplan plan` and `dwplan fractal --tree` need it)")
      ->check(CLI::IsMember({"localized", "orthonormal"}))
      ->capture_default_str();
  options->eps_option = command->add_option(
      "--eps", options->eps,
      "Precision epsilon (default: 1e-3 for --basis localized, the relative "
      "precision of each interpolative decomposition; 1e-6 for orthonormal, the "
      "QR precision)");
  command->add_option("--levels", options->max_levels, "Maximum number of levels J")
      ->capture_default_str();
  command->add_option("--stop-dim", options->stop_dim, "Stop once dim V_j <= this")
      ->capture_default_str();
  auto& only = options->basis_only;
  // Orthonormal only.
  only.emplace_back(
      command
          ->add_option("--block-size", options->tree.block_size,
                       "Orthonormal: columns per leaf block of the blocked QR (>= 16)")
          ->capture_default_str(),
      TreeBasis::orthonormal);
  only.emplace_back(
      command
          ->add_option("--drop", options->tree.drop_threshold,
                       "Orthonormal: relative drop threshold of the QR (< 0: 1e-3 * eps)")
          ->capture_default_str(),
      TreeBasis::orthonormal);
  only.emplace_back(
      command
          ->add_option(
              "--identity-rank-ratio", options->tree.identity_rank_ratio,
              "Orthonormal: keep V_{j+1} = V_j when the QR rank is >= this share of dim V_j")
          ->capture_default_str(),
      TreeBasis::orthonormal);
  only.emplace_back(
      command
          ->add_option("--engine", options->engine, "Orthonormal: QR engine, gram-schmidt or spqr")
          ->check(CLI::IsMember({"gram-schmidt", "spqr"}))
          ->capture_default_str(),
      TreeBasis::orthonormal);
  // Localized only (LocalizedTreeOptions).
  only.emplace_back(command
                        ->add_option("--leaf-size", options->localized.leaf_size,
                                     "Localized: anchors per leaf block of the bisection (>= 8)")
                        ->capture_default_str(),
                    TreeBasis::localized);
  only.emplace_back(command
                        ->add_option("--merge-candidates", options->localized.merge_candidates,
                                     "Localized: sibling blocks are merged while the union of "
                                     "their skeletons has <= this many columns")
                        ->capture_default_str(),
                    TreeBasis::localized);
  only.emplace_back(command
                        ->add_option("--operator-drop", options->localized.operator_drop,
                                     "Localized: relative drop threshold of R_j and X_j, in [0, "
                                     "0.1) (< 0: 1e-2 * eps)")
                        ->capture_default_str(),
                    TreeBasis::localized);
  only.emplace_back(command
                        ->add_option("--basis-drop", options->localized.basis_drop,
                                     "Localized: relative drop threshold of the stored unpacked "
                                     "Phi_j, in [0, 1e-3] (< 0: 1e-6 * eps)")
                        ->capture_default_str(),
                    TreeBasis::localized);
  command->callback([options] { run_tree(*options); });
}

}  // namespace dwplan::cli
