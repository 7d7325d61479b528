#pragma once
// Internal pieces shared by the local planner's sources (core/local; not installed).
#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/planning/linear_operator.hpp"
#include "dwplan/planning/task.hpp"
#include "dwplan/tree/diffusion_wavelet_tree.hpp"

namespace dwplan::detail {

constexpr int kMaxLevel = 20;  // 2^l fine steps per compressed step

// The Galerkin matrix M = Bᵀ (Q P B) of an eigenproblem on the basis B (Alg. 3 line 13, and the
// region problems): sparse products in a fixed (serial) order, never |X| × |X| dense.
inline TransitionMatrix galerkin_matrix(const TransitionMatrix& P, const Task& task,
                                        const SparseMatrixD& B) {
  const TransitionMatrix qp = qp_matrix(P, task.weights());
  const SparseMatrixD qpb = qp * B;
  const SparseMatrixD Bt = B.transpose();
  return TransitionMatrix(Bt * qpb);
}

}  // namespace dwplan::detail
