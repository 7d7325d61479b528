// Builds a small chain through the installed library and checks that its rows sum to one.
#include <dwplan/chain/dynamics.hpp>
#include <dwplan/chain/markov_chain.hpp>
#include <dwplan/world/state_set.hpp>

#include <cmath>
#include <iostream>

int main() {
  const dwplan::StateSet states =
      dwplan::grid_states(Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 1), {11, 11});
  const dwplan::SingleIntegrator robot(2, 1.0);
  const dwplan::MarkovChain chain = dwplan::build_markov_chain(states, robot, nullptr, {});
  double worst = 0;
  for (int n = 0; n < chain.P.rows(); ++n)
    worst = std::max(worst, std::abs(chain.P.row(n).sum() - 1));
  std::cout << "consumer: " << chain.P.rows() << " states, nnz " << chain.P.nonZeros()
            << ", max |row sum - 1| " << worst << "\n";
  return worst < 1e-12 ? 0 : 1;
}
