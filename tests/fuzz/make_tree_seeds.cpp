// Writes the tree_file target's valid seeds (tests/fuzz/corpus/tree_file/valid_*.dwptree): the
// orthonormal and the localized tree of a depth-1 fractal chain with 4 samples per room (20
// states; h = 0.1 so that the Gaussian reaches a neighbour), small enough (a few KB) to commit
// and to mutate quickly. Rerun after a tree file
// format change (the replay test fails when a valid_ seed is refused):
//   cmake --build BUILD --target make_tree_seeds && BUILD/tests/fuzz/make_tree_seeds DIR
#include <cstdio>
#include <string>

#include "dwplan/chain/dynamics.hpp"
#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/tree/diffusion_wavelet_tree.hpp"
#include "dwplan/tree/localized_tree.hpp"
#include "dwplan/tree/tree_io.hpp"
#include "dwplan/world/fractal_world.hpp"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: make_tree_seeds DIR\n");
    return 2;
  }
  const std::string dir = argv[1];
  dwplan::FractalOptions fo;
  fo.depth = 1;
  fo.samples_per_room = 4;
  const dwplan::FractalWorld world = dwplan::make_fractal_world(fo);
  dwplan::ChainOptions co;
  co.h = 0.1;
  const dwplan::MarkovChain chain =
      dwplan::build_markov_chain(world.states, dwplan::SingleIntegrator(2, 1.0), &world.world, co);
  const Eigen::MatrixXd coords = world.states;
  dwplan::TreeOptions to;
  to.threads = 1;
  to.max_levels = 3;  // a few levels keep the seed small; the format is the same per level
  const auto orthonormal = dwplan::DiffusionWaveletTree::build(chain.P, to, &coords);
  dwplan::save_tree(orthonormal, dir + "/valid_orthonormal.dwptree");
  dwplan::LocalizedTreeOptions lo;
  lo.threads = 1;
  lo.max_levels = 3;
  const auto localized = dwplan::LocalizedTree::build(chain.P, lo, &coords);
  dwplan::save_tree(localized, dir + "/valid_localized.dwptree");
  std::printf("%lld states: orthonormal tree %d levels, localized tree %d levels\n",
              static_cast<long long>(chain.P.rows()), orthonormal.levels(), localized.levels());
  return 0;
}
