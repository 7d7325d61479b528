# The low-level parallel kernels every phase builds on: neighbour search, kernel density,
# transition assembly, the blocked sparse QR engines and the singular-value count.
dwplan_add_component(dwplan_kernels
  SOURCES src/state_matrix.cpp src/neighbour_index.cpp src/kernel_density.cpp
          src/transition_assembly.cpp src/sparse_qr.cpp src/qr_gram_schmidt.cpp
          src/qr_spqr.cpp src/orthogonal_complement.cpp src/sparse_products.cpp
          src/reverse_cuthill_mckee.cpp src/singular_value_count.cpp
  DEPENDS Eigen3::Eigen TBB::tbb nanoflann::nanoflann SuiteSparse::SPQR)
