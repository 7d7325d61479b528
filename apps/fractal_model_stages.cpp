// `dwplan fractal`, phases (i) and (ii): the fractal rooms world and its samples, the Markov
// chain P of the single integrator (h, σ), and the diffusion wavelet tree of Pᵀ (Algorithm 1)
// with its room and group levels (paper Fig. 2). Declared in fractal_run.hpp.
#include <algorithm>
#include <cstdint>
#include <string>
#include <vector>

#include "dwplan/error.hpp"
#include "dwplan/tree/localization.hpp"
#include "dwplan/tree/tree_io.hpp"
#include "fractal_run.hpp"

namespace dwplan::cli::fractal {

void build_world(FractalRun& run) {
  FractalOptions o;
  o.depth = run.config.depth;
  o.samples_per_room = run.config.samples_per_room;
  o.seed = run.config.seed;
  run.fractal = make_fractal_world(o);
}

void build_chain(FractalRun& run) {
  ChainOptions& o = run.chain_options;
  o.h = run.config.h;
  o.mahalanobis_radius = run.config.radius;
  o.threads = run.common.threads;
  o.kde.threads = run.common.threads;
  run.dynamics = std::make_unique<SingleIntegrator>(2, run.config.sigma);
  run.chain = build_markov_chain(run.world().states, *run.dynamics, &run.world().world, o);
  // Room labels, figures and values.csv index the chain's states by the world's samples.
  DWPLAN_DEMAND(run.chain.states.rows() == run.world().states.rows(),
                "the chain has " << run.chain.states.rows() << " states for "
                                 << run.world().states.rows() << " samples");
}

TreeBasis tree_basis(const FractalConfig& config) {
  if (config.basis == "auto")
    return config.depth <= 2 ? TreeBasis::orthonormal : TreeBasis::localized;
  return parse_tree_basis(config.basis);
}

namespace {

// The orthonormal tree (Algorithm 1 with the run's ε and QR engine), built or loaded.
void build_orthonormal_tree(FractalRun& run) {
  TreeOptions o;
  o.precision = run.config.eps;
  o.engine = kernels::qr_engine_from_string(run.config.engine);
  o.threads = run.common.threads;
  if (!run.tree_files.load.empty()) {
    const std::string& path = run.tree_files.load;
    run.tree = load_tree_for(path, run.chain.P);  // InputError: missing, corrupt, other chain
    const TreeOptions& t = run.tree.options();
    DWPLAN_REQUIRE(t.precision == o.precision && t.engine == o.engine,
                   "--tree " << path << ": the tree was built with eps " << t.precision
                             << " and engine " << kernels::to_string(t.engine)
                             << ", this run asks for eps " << o.precision << " and engine "
                             << kernels::to_string(o.engine));
  } else {
    const Eigen::MatrixXd coordinates = run.chain.states;
    run.tree = DiffusionWaveletTree::build(run.chain.P, o, &coordinates);
  }
  if (!run.tree_files.save.empty()) save_tree(run.tree, run.tree_files.save);

  const int J = run.tree.levels();
  DWPLAN_REQUIRE(run.config.level <= J, "level = " << run.config.level
                                                   << " is out of range: the tree has levels 0 … "
                                                   << J);
  for (int j : run.config.figure_levels)
    DWPLAN_REQUIRE(
        j <= J, "figure_levels: level " << j << " is out of range: the tree has levels 0 … " << J);
}

// The localized tree with LocalizedTreeOptions' defaults (the run's ε and engine are the
// orthonormal tree's), built or loaded. `level` and `figure_levels` name planning levels, which
// are not checked here: nothing plans on this tree yet (plan_on_tree).
void build_localized_tree(FractalRun& run) {
  LocalizedTreeOptions o;
  o.threads = run.common.threads;
  if (!run.tree_files.load.empty()) {
    const std::string& path = run.tree_files.load;
    run.localized = load_localized_tree_for(path, run.chain.P);
    const LocalizedTreeOptions& t = run.localized->options();
    DWPLAN_REQUIRE(t.precision == o.precision,
                   "--tree " << path << ": the localized tree was built with precision "
                             << t.precision << ", this run uses the default " << o.precision
                             << " (build it with `dwplan tree --basis localized`)");
  } else {
    const Eigen::MatrixXd coordinates = run.chain.states;
    run.localized = LocalizedTree::build(run.chain.P, o, &coordinates);
  }
  if (!run.tree_files.save.empty()) save_tree(*run.localized, run.tree_files.save);
}

}  // namespace

void build_tree(FractalRun& run) {
  run.basis = tree_basis(run.config);
  if (!run.tree_files.load.empty()) {
    const std::string& path = run.tree_files.load;
    const TreeBasis held = tree_file_basis(path);
    DWPLAN_REQUIRE(
        held == run.basis,
        "--tree " << path << (held == TreeBasis::orthonormal ? " holds an " : " holds a ")
                  << to_string(held) << " tree; this run plans on the " << to_string(run.basis)
                  << " tree (basis = " << run.config.basis << " at depth " << run.config.depth
                  << "): build it with `dwplan tree --basis " << to_string(run.basis)
                  << "` or set basis = " << to_string(held));
  }
  if (run.basis == TreeBasis::orthonormal)
    build_orthonormal_tree(run);
  else
    build_localized_tree(run);

  // Room and group levels (paper Fig. 2): the first level with |X_j| ≤ 2 × rooms (groups).
  const auto first_level = [&](std::int64_t max_dim) {
    if (run.basis == TreeBasis::orthonormal) return first_level_at_most(run.tree, max_dim);
    for (int j = 0; j <= run.localized->levels(); ++j)
      if (run.localized->dim(j) <= max_dim) return j;
    return -1;
  };
  run.stationary = stationary_distribution(run.chain.P);
  run.room_level = first_level(2 * run.world().room_count());
  run.group_level = first_level(2 * std::max(1, run.world().group_count()));
  const auto report = [&](int j, const std::vector<int>& labels) {
    const LocalizationReport r = localization(scaling_functions(run, j), labels, run.stationary);
    return nlohmann::json{{"level", j},
                          {"functions", r.functions},
                          {"in_span", r.in_span},
                          {"median_concentration", r.median_concentration}};
  };
  if (run.room_level >= 0) run.localization["rooms"] = report(run.room_level, run.world().room);
  if (run.group_level >= 0) run.localization["groups"] = report(run.group_level, run.world().group);
}

const SparseMatrixD& scaling_functions(const FractalRun& run, int j) {
  return run.basis == TreeBasis::orthonormal ? run.tree.scaling_functions(j)
                                             : run.localized->scaling_functions(j);
}

int tree_levels(const FractalRun& run) {
  return run.basis == TreeBasis::orthonormal ? run.tree.levels() : run.localized->levels();
}

std::int64_t tree_dim(const FractalRun& run, int j) {
  return run.basis == TreeBasis::orthonormal ? run.tree.dim(j) : run.localized->dim(j);
}

}  // namespace dwplan::cli::fractal
