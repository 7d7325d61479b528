# Phase (ii): the diffusion wavelet tree (blocked sparse QR per level in kernels/), its file,
# localization of the scaling functions.
dwplan_add_component(dwplan_tree
  SOURCES diffusion_wavelet_tree.cpp tree_io.cpp localization.cpp
          localized_tree.cpp localized_tree_skeleton.cpp localized_tree_io.cpp
  DEPENDS dwplan_chain dwplan_io dwplan_kernels Eigen3::Eigen TBB::tbb SuiteSparse::SPQR)
