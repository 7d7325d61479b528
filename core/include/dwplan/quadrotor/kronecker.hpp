#pragma once
// Kronecker-structured operators (paper Section VI-B: the 4-D chain of the quadrotor's reduced
// model is P = P̄ ⊗ P̃, and its bases are Φ_j = Φ̄_j ⊗ Φ̃_j).
//
// Ordering convention (the one of Eigen's kroneckerProduct, unsupported/Eigen/KroneckerProduct):
// for factors F_0 (m_0 × n_0), …, F_{K−1} (m_{K−1} × n_{K−1}),
//   (F_0 ⊗ F_1 ⊗ … ⊗ F_{K−1})(I, J) = Π_f F_f(i_f, j_f),
//   I = ((i_0 · m_1 + i_1) · m_2 + i_2) ⋯,   J = ((j_0 · n_1 + j_1) · n_2 + j_2) ⋯,
// i.e. the LAST factor's index varies fastest. For two factors the state (x̄_i, x̃_k) has index
// i · ñ + k, and with X the ñ × n̄ column-major matrix X(k, i) = x[i · ñ + k],
//   (A ⊗ B) x = vec(B X Aᵀ).
// The product is applied one factor at a time ("mode products", the last factor first), never
// forming it: cost Σ_f (Π_{g<f} m_g)(nnz F_f)(Π_{g>f} n_g), e.g. 2 · N · (nnz per row) for two
// square sparse factors, with one scratch vector of the largest intermediate size.
//
// Every output entry of every mode product is computed by one task with one fixed sequence of
// floating-point operations, so results are bit-identical for any thread count
// (kernels/parallel.hpp). They agree with the explicit product (kronecker_matrix) to a few ulps
// times the number of terms (a different summation order, not a different value).
#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <cstdint>
#include <mutex>
#include <vector>

#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/planning/linear_operator.hpp"
#include "dwplan/world/state_set.hpp"

namespace dwplan {

/// Row-major dense storage of a dense factor (rows contiguous, like TransitionMatrix rows).
using RowMajorMatrixD = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// One factor of a Kronecker product: a sparse (row-major, compressed) or a dense matrix of any
/// shape with at least one row and one column. Holds its own copy.
class KroneckerFactor {
 public:
  KroneckerFactor() = default;
  /// Throws InputError if the matrix is empty or holds NaN/Inf.
  explicit KroneckerFactor(TransitionMatrix sparse);
  explicit KroneckerFactor(const Eigen::SparseMatrix<double>& sparse_column_major);
  explicit KroneckerFactor(RowMajorMatrixD dense);
  explicit KroneckerFactor(const Eigen::MatrixXd& dense);

  Eigen::Index rows() const { return dense_ ? dense_matrix_.rows() : sparse_matrix_.rows(); }
  Eigen::Index cols() const { return dense_ ? dense_matrix_.cols() : sparse_matrix_.cols(); }
  bool is_dense() const { return dense_; }
  /// Stored entries (rows · cols when dense).
  std::int64_t nonzeros() const;
  const TransitionMatrix& sparse() const { return sparse_matrix_; }  ///< empty when dense
  const RowMajorMatrixD& dense() const { return dense_matrix_; }     ///< empty when sparse
  /// The transpose, stored the same way (sparse stays sparse).
  KroneckerFactor transposed() const;
  /// The factor as a sparse matrix (dense factors: their nonzero entries).
  TransitionMatrix to_sparse() const;

 private:
  bool dense_ = false;
  TransitionMatrix sparse_matrix_;
  RowMajorMatrixD dense_matrix_;
};

/// Rows (Π m_f) and columns (Π n_f) of the product. Throws InputError if `factors` is empty or
/// the size exceeds 2^62.
std::int64_t kronecker_rows(const std::vector<KroneckerFactor>& factors);
std::int64_t kronecker_cols(const std::vector<KroneckerFactor>& factors);

/// y = (F_0 ⊗ … ⊗ F_{K−1}) x without forming the product (the convention above). x holds
/// kronecker_cols values, y kronecker_rows; they must not alias. Allocates its scratch vector.
/// threads: 0 = all cores. Throws InputError for an empty factor list or negative threads.
void kronecker_apply(const std::vector<KroneckerFactor>& factors, const double* x, double* y,
                     int threads = 0);
/// Same, returning y (InputError if x has the wrong size).
Eigen::VectorXd kronecker_apply(const std::vector<KroneckerFactor>& factors,
                                const Eigen::VectorXd& x, int threads = 0);

/// The explicit product as a row-major sparse matrix, via Eigen's kroneckerProduct (the
/// reference in tests and benchmarks). Throws InputError when it would have more than
/// max_nonzeros stored entries (the default, 4·10^8, is about 5 GB).
TransitionMatrix kronecker_matrix(const std::vector<KroneckerFactor>& factors,
                                  std::int64_t max_nonzeros = 400000000);

/// y = Q (F_0 ⊗ … ⊗ F_{K−1}) x with Q = diag(weights) (empty weights: Q = I), for square
/// products, e.g. Q (P̄ ⊗ P̃) — the matrix of eq. lin_Bellman2 for a Kronecker chain — or the
/// three-factor chain of the 3-D reduced model. A LinearOperator for the Perron solvers
/// (perron_solvers.hpp). Owns copies of the factors and weights; Q is applied inside the last
/// mode product (no extra pass). Bit-identical to kronecker_apply followed by y_n *= w_n.
/// perform_op reuses one scratch vector of rows() values; concurrent calls on one object are
/// serialized by a mutex (a second caller waits), calls on different objects are independent.
class KroneckerOperator final : public LinearOperator {
 public:
  /// Throws InputError if factors is empty, the product is not square, weights is neither empty
  /// nor of size rows(), a weight is negative or non-finite, or threads < 0.
  explicit KroneckerOperator(std::vector<KroneckerFactor> factors, Eigen::VectorXd weights = {},
                             int threads = 0);
  Eigen::Index rows() const override { return rows_; }
  void perform_op(const double* x, double* y) const override;
  const std::vector<KroneckerFactor>& factors() const { return factors_; }
  const Eigen::VectorXd& weights() const { return weights_; }
  int threads() const { return threads_; }

 private:
  std::vector<KroneckerFactor> factors_;
  Eigen::VectorXd weights_;
  int threads_ = 0;
  Eigen::Index rows_ = 0;
  mutable std::mutex mutex_;
  mutable std::vector<double> scratch_;
};

/// Separable weights: w(I) = Π_f w_f(i_f) in the convention above (e.g. Q̄ ⊗ Q̃ for a separable
/// cost q = q̄ ⊕ q̃, or z̄ ⊗ z̃). Throws InputError for an empty list or an empty vector.
Eigen::VectorXd kronecker_vector(const std::vector<Eigen::VectorXd>& vectors);

/// The product state set in the same order: row I of the result is the concatenation of row i_f
/// of each set, e.g. (x, v_x, y, v_y) for two axes of the reduced quadrotor model. Throws
/// InputError for an empty list, an empty set, more than 2^31 rows or a total dimension above
/// kMaxStateDim.
StateSet kronecker_states(const std::vector<StateSet>& sets);

}  // namespace dwplan
