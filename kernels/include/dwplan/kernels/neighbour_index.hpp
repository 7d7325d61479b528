#pragma once
// Exact Euclidean neighbour search over a state set: a k-d tree (nanoflann) for dimensions 1…12.
//
// Determinism: the tree is built serially from the points alone, so every query's answer — and,
// for Order::traversal, its order — depends only on the points and the query, never on threads.
#include <cstdint>
#include <memory>
#include <vector>

#include "dwplan/kernels/state_matrix.hpp"

namespace dwplan::kernels {

/// One search result: a point's row in the state set and its squared distance to the query.
struct Neighbour {
  std::int32_t index;
  double distance_squared;
};

class NeighbourIndex {
 public:
  using Index = std::int32_t;
  enum class Order {
    by_index,   ///< ascending point index
    traversal,  ///< the tree's visiting order (deterministic, no sort)
  };

  /// Copies `points` (N × d) and builds the tree. Throws InputError unless 1 ≤ d ≤ 12,
  /// 1 ≤ N < 2³¹ and leaf_size ≥ 1. Points must be finite (validate_states).
  explicit NeighbourIndex(const StateSet& points, int leaf_size = 16);
  ~NeighbourIndex();
  NeighbourIndex(NeighbourIndex&&) noexcept;
  NeighbourIndex& operator=(NeighbourIndex&&) noexcept;
  NeighbourIndex(const NeighbourIndex&) = delete;
  NeighbourIndex& operator=(const NeighbourIndex&) = delete;

  int dim() const;
  Index size() const;
  const StateSet& points() const;

  /// All points p with ‖p − query‖₂ ≤ radius (query has dim() values), indices ascending.
  /// `out` is cleared and refilled; once its capacity suffices no memory is allocated.
  /// Thread-safe (const).
  void radius_search(const double* query, double radius, std::vector<Index>& out) const;

  /// As above with squared distances, in the requested order.
  void radius_search(const double* query, double radius, std::vector<Neighbour>& out,
                     Order order = Order::by_index) const;

  /// The min(k, size()) nearest points, by increasing distance (ties: lower index first).
  /// Throws InputError unless k ≥ 1. Thread-safe (const).
  void knn_search(const double* query, int k, std::vector<Neighbour>& out) const;

  /// Opaque tree implementation (one nanoflann instantiation per dimension).
  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace dwplan::kernels
