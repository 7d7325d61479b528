#pragma once
// A bandwidth-reducing order of a sparse matrix's states (reverse Cuthill–McKee). The tree uses
// the positions as 1-D column coordinates for blocked_sparse_qr's k-d blocks when it is given no
// state coordinates (paper Algorithm 1 line 2 on T_0).
#include <Eigen/SparseCore>

#include <cstdint>
#include <vector>

namespace dwplan::kernels {

/// Reverse Cuthill–McKee order of the symmetrized pattern of A (n × n): position of each index
/// (BFS from a pseudo-peripheral node per connected component, neighbours by degree then index).
std::vector<std::int64_t> reverse_cuthill_mckee_positions(const Eigen::SparseMatrix<double>& A);

}  // namespace dwplan::kernels
