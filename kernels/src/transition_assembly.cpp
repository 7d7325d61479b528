// Parallel assembly of the truncated, importance-weighted Gaussian Markov chain
// (paper eq. approx_Gaussian). See transition_assembly.hpp for the algorithm.
#include "dwplan/kernels/transition_assembly.hpp"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <sstream>
#include <vector>

#if defined(__linux__)
#include <sys/mman.h>
#endif

#include "dwplan/error.hpp"
#include "dwplan/kernels/parallel.hpp"

namespace dwplan::kernels {

namespace {

using StackMatrix =
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxStateDim, kMaxStateDim>;

// In-place Cholesky of the d × d row-major SPD matrix a into its lower factor (upper part left
// as is). Returns false unless every pivot is positive and finite.
bool cholesky_lower(double* a, int d) {
  for (int j = 0; j < d; ++j) {
    double diag = a[j * d + j];
    for (int k = 0; k < j; ++k) diag -= a[j * d + k] * a[j * d + k];
    if (!(diag > 0) || !std::isfinite(diag)) return false;
    const double ljj = std::sqrt(diag);
    a[j * d + j] = ljj;
    for (int i = j + 1; i < d; ++i) {
      double s = a[i * d + j];
      for (int k = 0; k < j; ++k) s -= a[i * d + k] * a[j * d + k];
      a[i * d + j] = s / ljj;
    }
  }
  return true;
}

// ‖L⁻¹ v‖² by forward substitution (v is overwritten).
double whitened_norm2(const double* l, int d, double* v) {
  double q = 0;
  for (int i = 0; i < d; ++i) {
    double s = v[i];
    for (int k = 0; k < i; ++k) s -= l[i * d + k] * v[k];
    v[i] = s / l[i * d + i];
    q += v[i] * v[i];
  }
  return q;
}

// Exact-size storage of one chunk's (value, column) pairs, mapped straight from the OS (and
// pre-faulted) on Linux so that freeing it really returns the pages: while the chunks are
// copied into P, the resident total stays about one P instead of two.
class ChunkBlock {
 public:
  ChunkBlock() = default;
  ChunkBlock(const ChunkBlock&) = delete;
  ChunkBlock& operator=(const ChunkBlock&) = delete;
  ~ChunkBlock() { release(); }

  void assign(const std::vector<double>& vals, const std::vector<std::int32_t>& cols) {
    release();
    size_ = vals.size();
    if (size_ == 0) return;
    bytes_ = size_ * (sizeof(double) + sizeof(std::int32_t));
#if defined(__linux__)
    void* p = mmap(nullptr, bytes_, PROT_READ | PROT_WRITE,
                   MAP_PRIVATE | MAP_ANONYMOUS | MAP_POPULATE, -1, 0);
    if (p == MAP_FAILED) throw std::bad_alloc();
    mapped_ = true;
#else
    void* p = std::malloc(bytes_);
    if (p == nullptr) throw std::bad_alloc();
#endif
    data_ = static_cast<char*>(p);
    std::memcpy(data_, vals.data(), size_ * sizeof(double));
    std::memcpy(data_ + size_ * sizeof(double), cols.data(), size_ * sizeof(std::int32_t));
  }
  std::size_t size() const { return size_; }
  const double* vals() const { return reinterpret_cast<const double*>(data_); }
  const std::int32_t* cols() const {
    return reinterpret_cast<const std::int32_t*>(data_ + size_ * sizeof(double));
  }
  void release() {
    if (data_ == nullptr) return;
#if defined(__linux__)
    if (mapped_) munmap(data_, bytes_);
#else
    std::free(data_);
#endif
    data_ = nullptr;
    size_ = bytes_ = 0;
  }

 private:
  char* data_ = nullptr;
  std::size_t size_ = 0, bytes_ = 0;
  bool mapped_ = false;
};

struct ChunkOut {
  ChunkBlock block;
  std::vector<std::int32_t> isolated;
  std::int64_t candidates = 0, removed = 0;
  std::int64_t first_bad_cov = -1;
};

// Large arrays of P are filled once, front to back: ask for transparent huge pages (fewer page
// faults, which are expensive in virtual machines). Advisory only.
void advise_huge_pages(void* p, std::size_t bytes) {
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  constexpr std::uintptr_t kHuge = 2u << 20;
  const auto begin = (reinterpret_cast<std::uintptr_t>(p) + kHuge - 1) & ~(kHuge - 1);
  const auto end = (reinterpret_cast<std::uintptr_t>(p) + bytes) & ~(kHuge - 1);
  if (end > begin) madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);
#else
  (void)p;
  (void)bytes;
#endif
}

}  // namespace

double max_eigenvalue_symmetric(const double* s, int d) {
  DWPLAN_DEMAND(d >= 1 && d <= kMaxStateDim, "d=" << d);
  if (d == 1) return s[0];
  if (d == 2) {
    const double half_tr = 0.5 * (s[0] + s[3]);
    const double half_diff = 0.5 * (s[0] - s[3]);
    const double off = 0.5 * (s[1] + s[2]);
    return half_tr + std::hypot(half_diff, off);
  }
  StackMatrix m(d, d);
  for (int i = 0; i < d; ++i)
    for (int j = 0; j < d; ++j) m(i, j) = 0.5 * (s[i * d + j] + s[j * d + i]);
  Eigen::SelfAdjointEigenSolver<StackMatrix> eig(m, Eigen::EigenvaluesOnly);
  return eig.eigenvalues()[d - 1];
}

AssemblyResult assemble_transitions(const NeighbourIndex& index, const StateSet& means,
                                    const CovarianceSet& covariances,
                                    const Eigen::VectorXd* density, const World* world,
                                    const AssemblyOptions& options) {
  const StateSet& x = index.points();
  const std::int64_t n = x.rows();
  const int d = static_cast<int>(x.cols());
  const double r = options.mahalanobis_radius;
  DWPLAN_REQUIRE(std::isfinite(r) && r > 0,
                 "mahalanobis_radius = " << r << " must be finite and > 0");
  DWPLAN_REQUIRE(options.threads >= 0, "threads = " << options.threads << " must be >= 0");
  DWPLAN_REQUIRE(options.rows_per_chunk >= 1,
                 "rows_per_chunk = " << options.rows_per_chunk << " must be >= 1");
  DWPLAN_REQUIRE(means.rows() == n && means.cols() == d,
                 "assemble_transitions: means are " << means.rows() << " x " << means.cols()
                                                    << ", expected " << n << " x " << d);
  DWPLAN_REQUIRE(covariances.rows() == n && covariances.cols() == d * d,
                 "assemble_transitions: covariances are "
                     << covariances.rows() << " x " << covariances.cols() << ", expected " << n
                     << " x " << d * d);
  DWPLAN_REQUIRE(world == nullptr || world->dim() == d,
                 "assemble_transitions: world dimension " << world->dim()
                                                          << " differs from state dimension " << d);
  if (density) {
    DWPLAN_REQUIRE(density->size() == n, "assemble_transitions: density has "
                                             << density->size() << " values, expected " << n);
    for (std::int64_t m = 0; m < n; ++m)
      DWPLAN_REQUIRE(std::isfinite((*density)[m]) && (*density)[m] > 0,
                     "assemble_transitions: density[" << m << "] = " << (*density)[m]
                                                      << " must be finite and > 0");
  }
  // Inflate the Euclidean search ball by a few ulps so that rounding never loses a candidate
  // the whitened test accepts; the whitened test q ≤ r² is what decides.
  const double r2 = r * r;
  const double search_inflation = 1.0 + 1e-12;
  const double* dens = density ? density->data() : nullptr;

  // Segment tests are skipped for pairs the clearance balls prove free: with c = clearance,
  // ‖x_n − x_m‖ < c_n + c_m puts the segment inside B(x_n, c_n) ∪ B(x_m, c_m), which holds no
  // obstacle (clearance is a lower bound on the distance to anything not free).
  std::vector<double> clearance;
  if (world != nullptr) {
    clearance.resize(static_cast<std::size_t>(n));
    parallel_for_chunks(n, 4096, options.threads, [&](std::int64_t begin, std::int64_t end) {
      for (std::int64_t i = begin; i < end; ++i)
        clearance[static_cast<std::size_t>(i)] = world->clearance(x.row(i).data());
    });
  }

  const std::int64_t chunk_rows = options.rows_per_chunk;
  const std::int64_t chunks = (n + chunk_rows - 1) / chunk_rows;
  std::vector<ChunkOut> out(static_cast<std::size_t>(chunks));
  std::vector<std::int32_t> row_nnz(static_cast<std::size_t>(n), 0);

  parallel_for_chunks(chunks, 1, options.threads, [&](std::int64_t c_begin, std::int64_t c_end) {
    // Per-thread scratch, reused across chunks (no allocation once warm).
    thread_local std::vector<Neighbour> nb;
    thread_local std::vector<std::int32_t> cols;
    thread_local std::vector<double> vals;
    double l[kMaxStateDim * kMaxStateDim];
    double v[kMaxStateDim];
    for (std::int64_t c = c_begin; c < c_end; ++c) {
      ChunkOut& co = out[static_cast<std::size_t>(c)];
      const std::int64_t begin = c * chunk_rows, end = std::min(n, begin + chunk_rows);
      cols.clear();
      vals.clear();
      for (std::int64_t row = begin; row < end; ++row) {
        const double* xn = x.row(row).data();
        const double* mu = means.row(row).data();
        const double* cov = covariances.row(row).data();
        bool usable = true;
        for (int i = 0; i < d; ++i) usable = usable && std::isfinite(mu[i]);
        std::copy(cov, cov + d * d, l);
        if (!usable || !cholesky_lower(l, d)) {
          if (co.first_bad_cov < 0) co.first_bad_cov = row;
          continue;
        }
        const double radius = r * std::sqrt(max_eigenvalue_symmetric(cov, d)) * search_inflation;
        index.radius_search(mu, radius, nb, NeighbourIndex::Order::by_index);
        const std::size_t start = cols.size();
        double qmin = std::numeric_limits<double>::infinity();
        bool other = false;
        for (const Neighbour& cand : nb) {
          const double* xm = x.row(cand.index).data();
          for (int i = 0; i < d; ++i) v[i] = xm[i] - mu[i];
          const double q = whitened_norm2(l, d, v);
          if (!(q <= r2)) continue;
          ++co.candidates;
          if (world != nullptr && cand.index != row) {
            double dist2 = 0;
            for (int i = 0; i < d; ++i) dist2 += (xm[i] - xn[i]) * (xm[i] - xn[i]);
            const double reach = clearance[static_cast<std::size_t>(row)] +
                                 clearance[static_cast<std::size_t>(cand.index)];
            if (!(dist2 < reach * reach) && !world->segment_free(xn, xm)) {
              ++co.removed;
              continue;
            }
          }
          other = other || cand.index != row;
          cols.push_back(cand.index);
          vals.push_back(q);
          qmin = std::min(qmin, q);
        }
        if (!other) {
          co.isolated.push_back(static_cast<std::int32_t>(row));
          cols.resize(start);
          vals.resize(start);
          if (options.allow_self_loops) {
            cols.push_back(static_cast<std::int32_t>(row));
            vals.push_back(1.0);
            row_nnz[static_cast<std::size_t>(row)] = 1;
          }
          continue;
        }
        // Weights exp(−(q − q_min)/2) / Ψ(x_m); drop exact zeros (only when r is huge), sum in
        // column order, normalize.
        std::size_t w = start;
        double sum = 0;
        for (std::size_t k = start; k < cols.size(); ++k) {
          double weight = std::exp(-0.5 * (vals[k] - qmin));
          if (dens) weight /= dens[cols[k]];
          if (weight == 0) continue;
          cols[w] = cols[k];
          vals[w] = weight;
          sum += weight;
          ++w;
        }
        DWPLAN_DEMAND(sum > 0 && std::isfinite(sum), "row " << row << " weight sum " << sum);
        cols.resize(w);
        vals.resize(w);
        for (std::size_t k = start; k < w; ++k) vals[k] /= sum;
        row_nnz[static_cast<std::size_t>(row)] = static_cast<std::int32_t>(w - start);
      }
      co.block.assign(vals, cols);
    }
  });

  // Errors, in row order (deterministic messages).
  AssemblyResult result;
  std::int64_t isolated = 0;
  std::vector<std::int32_t> first_isolated;
  for (const ChunkOut& co : out) {
    DWPLAN_REQUIRE(co.first_bad_cov < 0,
                   "assemble_transitions: the one-step covariance of state "
                       << co.first_bad_cov
                       << " is not positive definite or its mean is not finite (the diffusion "
                          "must be nondegenerate, e.g. a controllable (A, B))");
    isolated += static_cast<std::int64_t>(co.isolated.size());
    for (std::int32_t i : co.isolated)
      if (first_isolated.size() < 10) first_isolated.push_back(i);
    result.candidates += co.candidates;
    result.removed_by_obstacles += co.removed;
  }
  if (isolated > 0 && !options.allow_self_loops) {
    std::ostringstream msg;
    msg << isolated << " of " << n
        << " states have no admissible neighbour but themselves (within Mahalanobis radius " << r
        << ", collision-free); first indices:";
    for (std::int32_t i : first_isolated) msg << ' ' << i;
    msg << ". Sample more densely, raise the radius, or allow self-loops";
    throw InputError(msg.str());
  }
  result.self_loops_added = options.allow_self_loops ? isolated : 0;

  // Row pointers by prefix sum, then copy each chunk into place and free it.
  std::vector<std::int64_t> chunk_offset(static_cast<std::size_t>(chunks) + 1, 0);
  for (std::int64_t c = 0; c < chunks; ++c)
    chunk_offset[static_cast<std::size_t>(c) + 1] =
        chunk_offset[static_cast<std::size_t>(c)] +
        static_cast<std::int64_t>(out[static_cast<std::size_t>(c)].block.size());
  const std::int64_t nnz = chunk_offset.back();
  DWPLAN_REQUIRE(nnz < std::numeric_limits<std::int32_t>::max(),
                 "assemble_transitions: " << nnz << " nonzeros exceed the 32-bit sparse index");
  auto& p = result.P;
  p.resize(n, n);
  p.resizeNonZeros(nnz);
  std::int32_t* outer = p.outerIndexPtr();
  outer[0] = 0;
  for (std::int64_t row = 0; row < n; ++row)
    outer[row + 1] = outer[row] + row_nnz[static_cast<std::size_t>(row)];
  DWPLAN_DEMAND(outer[n] == nnz, "row counts " << outer[n] << " vs chunk sizes " << nnz);
  std::vector<std::int32_t>().swap(row_nnz);
  std::int32_t* inner = p.innerIndexPtr();
  double* values = p.valuePtr();
  advise_huge_pages(inner, static_cast<std::size_t>(nnz) * sizeof(std::int32_t));
  advise_huge_pages(values, static_cast<std::size_t>(nnz) * sizeof(double));
  parallel_for_chunks(chunks, 1, options.threads, [&](std::int64_t c_begin, std::int64_t c_end) {
    for (std::int64_t c = c_begin; c < c_end; ++c) {
      ChunkBlock& block = out[static_cast<std::size_t>(c)].block;
      const std::int64_t off = chunk_offset[static_cast<std::size_t>(c)];
      std::copy(block.cols(), block.cols() + block.size(), inner + off);
      std::copy(block.vals(), block.vals() + block.size(), values + off);
      block.release();
    }
  });
  return result;
}

}  // namespace dwplan::kernels
