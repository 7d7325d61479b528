# Phase (i): dynamics and the Markov chain (kernel density, transition assembly in kernels/).
dwplan_add_component(dwplan_chain
  SOURCES dynamics.cpp markov_chain.cpp
  DEPENDS dwplan_world dwplan_kernels Eigen3::Eigen TBB::tbb)
