// `dwplan fractal`, phases (i) and (ii): the fractal rooms world and its samples, the Markov
// chain P of the single integrator (h, σ), and the diffusion wavelet tree of Pᵀ (Algorithm 1)
// with its room and group levels (paper Fig. 2). Declared in fractal_run.hpp.
#include <algorithm>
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

void build_tree(FractalRun& run) {
  TreeOptions o;
  o.precision = run.config.eps;
  o.engine = kernels::qr_engine_from_string(run.config.engine);
  o.threads = run.common.threads;
  if (!run.tree_files.load.empty()) {
    const std::string& path = run.tree_files.load;
    // `dwplan fractal` plans on the orthonormal tree (the localized one: the next issue's).
    DWPLAN_REQUIRE(tree_file_basis(path) == TreeBasis::orthonormal,
                   "--tree " << path
                             << " holds a localized tree; the global planner needs the "
                                "orthonormal tree for now (build it with `dwplan tree --basis "
                                "orthonormal`)");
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

  // Room and group levels (paper Fig. 2): the first level with |X_j| ≤ 2 × rooms (groups).
  run.stationary = stationary_distribution(run.chain.P);
  run.room_level = first_level_at_most(run.tree, 2 * run.world().room_count());
  run.group_level = first_level_at_most(run.tree, 2 * std::max(1, run.world().group_count()));
  const auto report = [&](int j, const std::vector<int>& labels) {
    const LocalizationReport r =
        localization(run.tree.scaling_functions(j), labels, run.stationary);
    return nlohmann::json{{"level", j},
                          {"functions", r.functions},
                          {"in_span", r.in_span},
                          {"median_concentration", r.median_concentration}};
  };
  if (run.room_level >= 0) run.localization["rooms"] = report(run.room_level, run.world().room);
  if (run.group_level >= 0) run.localization["groups"] = report(run.group_level, run.world().group);
}

}  // namespace dwplan::cli::fractal
