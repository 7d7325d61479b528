#pragma once
// Phase (iii): matrix-free operators for the eigensolvers, in Spectra's concept
// (rows(), cols(), perform_op(x, y) computing y = A x; Spectra's MatOp/SparseGenMatProd.h).
//
// Every operator here computes each y_n with one fixed sequence of floating-point operations in
// one task, so the result is bit-identical for any thread count (kernels/parallel.hpp).
#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <cstdint>

#include "dwplan/chain/markov_chain.hpp"

namespace dwplan {

/// A square linear operator y = A x on contiguous double arrays of length rows().
class LinearOperator {
 public:
  using Scalar = double;  // Spectra reads OpType::Scalar
  virtual ~LinearOperator() = default;
  virtual Eigen::Index rows() const = 0;
  Eigen::Index cols() const { return rows(); }
  /// y = A x; x and y must not alias and hold rows() values each.
  virtual void perform_op(const double* x, double* y) const = 0;
};

/// y = Q P x with Q = diag(q_weights), P row-major sparse (the matrix of eq. lin_Bellman2).
/// Keeps references: P and q_weights must outlive the operator.
class QPOperator final : public LinearOperator {
 public:
  /// Throws InputError if P is not square, q_weights has the wrong size, or a weight is negative
  /// or non-finite. threads: 0 = all cores.
  QPOperator(const TransitionMatrix& P, const Eigen::VectorXd& q_weights, int threads = 0);
  /// The operator keeps references: temporaries (e.g. `QPOperator(P, task.weights())`, which
  /// returns by value) would dangle, so they do not compile. Store the weights first.
  QPOperator(const TransitionMatrix& P, Eigen::VectorXd&& q_weights, int threads = 0) = delete;
  QPOperator(TransitionMatrix&& P, const Eigen::VectorXd& q_weights, int threads = 0) = delete;
  QPOperator(TransitionMatrix&& P, Eigen::VectorXd&& q_weights, int threads = 0) = delete;
  Eigen::Index rows() const override { return P_.rows(); }
  void perform_op(const double* x, double* y) const override;
  const TransitionMatrix& P() const { return P_; }
  const Eigen::VectorXd& weights() const { return q_; }
  int threads() const { return threads_; }

 private:
  const TransitionMatrix& P_;
  const Eigen::VectorXd& q_;
  int threads_;
};

/// y = A x for a row-major sparse A (e.g. a compressed operator M_j of eq. lin_Bellman3).
/// Keeps a reference: A must outlive the operator.
class SparseOperator final : public LinearOperator {
 public:
  /// Throws InputError if A is not square.
  explicit SparseOperator(const TransitionMatrix& A, int threads = 0);
  SparseOperator(TransitionMatrix&& A, int threads = 0) = delete;  ///< would dangle
  Eigen::Index rows() const override { return A_.rows(); }
  void perform_op(const double* x, double* y) const override;

 private:
  const TransitionMatrix& A_;
  int threads_;
};

/// y = A x for a dense A (small compressed levels). Keeps a reference.
class DenseOperator final : public LinearOperator {
 public:
  explicit DenseOperator(const Eigen::MatrixXd& A);
  Eigen::Index rows() const override { return A_.rows(); }
  void perform_op(const double* x, double* y) const override;

 private:
  const Eigen::MatrixXd& A_;
};

/// Q P as an explicit sparse matrix (row-major), entries diag(q_weights)·P.
TransitionMatrix qp_matrix(const TransitionMatrix& P, const Eigen::VectorXd& q_weights);

}  // namespace dwplan
