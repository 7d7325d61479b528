// k-d tree neighbour search (nanoflann), one fixed-dimension instantiation per d = 1…12 so that
// queries run without heap allocation and with unrolled distance loops.
#include "dwplan/kernels/neighbour_index.hpp"

#include <nanoflann.hpp>

#include <algorithm>
#include <cmath>
#include <limits>

#include "dwplan/error.hpp"

namespace dwplan::kernels {

namespace {

// nanoflann dataset adaptor over a row-major N × d array.
struct RowMajorPoints {
  const double* data;
  std::size_t n;
  int d;
  std::size_t kdtree_get_point_count() const { return n; }
  double kdtree_get_pt(std::size_t idx, std::size_t dim) const {
    return data[idx * static_cast<std::size_t>(d) + dim];
  }
  template <class Bbox>
  bool kdtree_get_bbox(Bbox&) const {
    return false;
  }
};

// Radius result set that keeps (index, squared distance) for distance² ≤ r² (closed ball),
// appending to a caller-owned buffer.
class ClosedBallResult {
 public:
  // nanoflann keeps leaf points with dist < worstDist(), so report the next double above r²
  // and decide here with ≤.
  ClosedBallResult(double radius_squared, std::vector<Neighbour>& out)
      : r2_(radius_squared),
        worst_(std::nextafter(radius_squared, std::numeric_limits<double>::infinity())),
        out_(out) {}
  std::size_t size() const { return out_.size(); }
  bool full() const { return true; }
  bool addPoint(double dist2, std::uint32_t index) {
    if (dist2 <= r2_) out_.push_back({static_cast<std::int32_t>(index), dist2});
    return true;
  }
  double worstDist() const { return worst_; }

 private:
  double r2_, worst_;
  std::vector<Neighbour>& out_;
};

}  // namespace

struct NeighbourIndex::Impl {
  StateSet points;
  RowMajorPoints adaptor;
  explicit Impl(const StateSet& p)
      : points(p),
        adaptor{points.data(), static_cast<std::size_t>(points.rows()),
                static_cast<int>(points.cols())} {}
  virtual ~Impl() = default;
  virtual void radius(const double* q, double r2, std::vector<Neighbour>& out) const = 0;
  virtual void knn(const double* q, std::size_t k, std::uint32_t* idx, double* dist) const = 0;
};

namespace {

template <int D>
struct TreeImpl final : NeighbourIndex::Impl {
  using Tree = nanoflann::KDTreeSingleIndexAdaptor<
      nanoflann::L2_Simple_Adaptor<double, RowMajorPoints, double, std::uint32_t>, RowMajorPoints,
      D, std::uint32_t>;
  Tree tree;
  TreeImpl(const StateSet& p, int leaf_size)
      : Impl(p),
        tree(D, adaptor,
             nanoflann::KDTreeSingleIndexAdaptorParams(static_cast<std::size_t>(leaf_size))) {}
  void radius(const double* q, double r2, std::vector<Neighbour>& out) const override {
    ClosedBallResult result(r2, out);
    tree.findNeighbors(result, q, nanoflann::SearchParams(32, 0.0f, false));
  }
  void knn(const double* q, std::size_t k, std::uint32_t* idx, double* dist) const override {
    nanoflann::KNNResultSet<double, std::uint32_t> result(k);
    result.init(idx, dist);
    tree.findNeighbors(result, q, nanoflann::SearchParams());
  }
};

template <int D>
std::unique_ptr<NeighbourIndex::Impl> make_tree(int d, const StateSet& p, int leaf_size) {
  if constexpr (D > kMaxStateDim) {
    DWPLAN_DEMAND(false, "dimension " << d << " out of range");
    return nullptr;
  } else {
    if (d == D) return std::make_unique<TreeImpl<D>>(p, leaf_size);
    return make_tree<D + 1>(d, p, leaf_size);
  }
}

}  // namespace

NeighbourIndex::NeighbourIndex(const StateSet& points, int leaf_size) {
  DWPLAN_REQUIRE(
      points.cols() >= 1 && points.cols() <= kMaxStateDim,
      "NeighbourIndex: dimension d = " << points.cols() << " must be in 1.." << kMaxStateDim);
  DWPLAN_REQUIRE(points.rows() >= 1 && points.rows() < std::numeric_limits<Index>::max(),
                 "NeighbourIndex: N = " << points.rows() << " points, must be in 1.."
                                        << std::numeric_limits<Index>::max() - 1);
  DWPLAN_REQUIRE(leaf_size >= 1, "NeighbourIndex: leaf_size = " << leaf_size << " must be >= 1");
  impl_ = make_tree<1>(static_cast<int>(points.cols()), points, leaf_size);
}

NeighbourIndex::~NeighbourIndex() = default;
NeighbourIndex::NeighbourIndex(NeighbourIndex&&) noexcept = default;
NeighbourIndex& NeighbourIndex::operator=(NeighbourIndex&&) noexcept = default;

int NeighbourIndex::dim() const { return static_cast<int>(impl_->points.cols()); }
NeighbourIndex::Index NeighbourIndex::size() const {
  return static_cast<Index>(impl_->points.rows());
}
const StateSet& NeighbourIndex::points() const { return impl_->points; }

void NeighbourIndex::radius_search(const double* query, double radius, std::vector<Neighbour>& out,
                                   Order order) const {
  out.clear();
  if (!(radius >= 0)) return;  // negative or NaN radius: empty ball
  impl_->radius(query, radius * radius, out);
  if (order == Order::by_index)
    std::sort(out.begin(), out.end(),
              [](const Neighbour& a, const Neighbour& b) { return a.index < b.index; });
}

void NeighbourIndex::radius_search(const double* query, double radius,
                                   std::vector<Index>& out) const {
  // Thread-local scratch keeps the (index, distance) pairs without per-query allocation.
  thread_local std::vector<Neighbour> scratch;
  radius_search(query, radius, scratch, Order::traversal);
  out.resize(scratch.size());
  for (std::size_t i = 0; i < scratch.size(); ++i) out[i] = scratch[i].index;
  std::sort(out.begin(), out.end());
}

void NeighbourIndex::knn_search(const double* query, int k, std::vector<Neighbour>& out) const {
  DWPLAN_REQUIRE(k >= 1, "NeighbourIndex::knn_search: k = " << k << " must be >= 1");
  const std::size_t kk =
      std::min<std::size_t>(static_cast<std::size_t>(k), static_cast<std::size_t>(size()));
  thread_local std::vector<std::uint32_t> idx;
  thread_local std::vector<double> dist;
  idx.resize(kk);
  dist.resize(kk);
  impl_->knn(query, kk, idx.data(), dist.data());
  out.resize(kk);
  for (std::size_t i = 0; i < kk; ++i) out[i] = {static_cast<Index>(idx[i]), dist[i]};
  // nanoflann orders by distance; make ties deterministic by index as well.
  std::stable_sort(out.begin(), out.end(), [](const Neighbour& a, const Neighbour& b) {
    return a.distance_squared < b.distance_squared ||
           (a.distance_squared == b.distance_squared && a.index < b.index);
  });
}

}  // namespace dwplan::kernels
