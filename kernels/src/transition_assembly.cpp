// Parallel assembly of the truncated, importance-weighted Gaussian Markov chain
// (paper eq. approx_Gaussian). See transition_assembly.hpp for the algorithm and
// truncated_gaussian.hpp for the pieces of one row.
#include "dwplan/kernels/transition_assembly.hpp"

#include <tbb/parallel_pipeline.h>
#include <tbb/task_arena.h>
#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <vector>

#if defined(__linux__)
#include <sys/mman.h>
#endif

#include "dwplan/error.hpp"
#include "dwplan/kernels/parallel.hpp"
#include "dwplan/kernels/truncated_gaussian.hpp"

namespace dwplan::kernels {

namespace {

using StackMatrix =
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxStateDim, kMaxStateDim>;

// One pipeline token's buffers, reused for every chunk the token carries.
struct ChunkWork {
  std::int64_t chunk = 0;
  std::vector<std::int32_t> cols;
  std::vector<double> vals;
  std::vector<std::int32_t> row_nnz;
  std::vector<std::int32_t> isolated;
  std::int64_t candidates = 0, removed = 0;
  std::int64_t first_bad_cov = -1;
  std::vector<Neighbour> nb;
};

// The final arrays are written once, front to back: ask for transparent huge pages (fewer page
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
                                    const Eigen::VectorXd* density, const FreeSpace* world,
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
  const double r2 = r * r;
  const double* dens = density ? density->data() : nullptr;
  const int threads = resolve_threads(options.threads);

  // Segment tests are skipped for pairs the clearance balls prove free: with c = clearance,
  // ‖x_n − x_m‖ < c_n + c_m puts the segment inside B(x_n, c_n) ∪ B(x_m, c_m), which holds no
  // obstacle (clearance is a lower bound on the distance to anything not free).
  std::vector<double> clearance;
  if (world != nullptr) {
    clearance.resize(static_cast<std::size_t>(n));
    parallel_for_chunks(n, 4096, threads, [&](std::int64_t begin, std::int64_t end) {
      for (std::int64_t i = begin; i < end; ++i)
        clearance[static_cast<std::size_t>(i)] = world->clearance(x.row(i).data());
    });
  }

  // Row n's candidates (within the Mahalanobis radius) as (column, q), columns ascending.
  // Returns false when Σ_n is not positive definite or μ_n is not finite.
  auto candidates_of = [&](std::int64_t row, std::vector<Neighbour>& nb, auto&& emit) {
    double l[kMaxStateDim * kMaxStateDim];
    const double* mu = means.row(row).data();
    const double* cov = covariances.row(row).data();
    bool usable = true;
    for (int i = 0; i < d; ++i) usable = usable && std::isfinite(mu[i]);
    std::copy(cov, cov + d * d, l);
    if (!usable || !cholesky_lower(l, d)) return false;
    index.radius_search(mu, search_radius(cov, d, r), nb, NeighbourIndex::Order::by_index);
    for (const Neighbour& cand : nb) {
      const double q = mahalanobis2(l, d, x.row(cand.index).data(), mu);
      if (q <= r2) emit(cand.index, q);
    }
    return true;
  };

  // Capacity of P's arrays: the candidate count of every 64th row (or so), scaled, plus 5 %
  // (candidates bound the nonzeros). Exceeding it only costs a reallocation.
  std::int64_t capacity = 0;
  {
    const std::int64_t stride = std::max<std::int64_t>(1, n / 4096);
    const std::int64_t samples = (n + stride - 1) / stride;
    std::vector<std::int64_t> count(static_cast<std::size_t>(samples), 0);
    parallel_for_chunks(samples, 64, threads, [&](std::int64_t begin, std::int64_t end) {
      std::vector<Neighbour> nb;
      for (std::int64_t s = begin; s < end; ++s)
        candidates_of(s * stride, nb, [&](std::int32_t, double) { ++count[s]; });
    });
    std::int64_t total = 0;
    for (std::int64_t c : count) total += c;
    capacity = static_cast<std::int64_t>(1.05 * static_cast<double>(total) *
                                         static_cast<double>(n) / static_cast<double>(samples)) +
               1024;
    capacity = std::min<std::int64_t>(capacity, std::numeric_limits<std::int32_t>::max() - 1);
  }

  AssemblyResult result;
  auto& p = result.P;
  p.resize(n, n);
  p.data().resize(capacity);
  advise_huge_pages(p.innerIndexPtr(), static_cast<std::size_t>(capacity) * sizeof(std::int32_t));
  advise_huge_pages(p.valuePtr(), static_cast<std::size_t>(capacity) * sizeof(double));
  std::int32_t* outer = p.outerIndexPtr();
  outer[0] = 0;
  std::int64_t nnz = 0;
  std::int64_t isolated = 0;
  std::vector<std::int32_t> first_isolated;
  std::int64_t first_bad_cov = -1;

  // Ordered pipeline: chunks are computed in parallel into a token's buffers and appended to
  // P's arrays strictly in chunk order, so the bits never depend on scheduling.
  const std::int64_t chunk_rows = options.rows_per_chunk;
  const std::int64_t chunks = (n + chunk_rows - 1) / chunk_rows;
  const std::size_t tokens = static_cast<std::size_t>(2 * threads);
  std::vector<ChunkWork> work(tokens);
  std::int64_t next_chunk = 0;

  auto compute = [&](ChunkWork* w) -> ChunkWork* {
    const std::int64_t begin = w->chunk * chunk_rows, end = std::min(n, begin + chunk_rows);
    w->cols.clear();
    w->vals.clear();
    w->row_nnz.assign(static_cast<std::size_t>(end - begin), 0);
    w->isolated.clear();
    w->candidates = w->removed = 0;
    w->first_bad_cov = -1;
    for (std::int64_t row = begin; row < end; ++row) {
      const double* xn = x.row(row).data();
      const std::size_t start = w->cols.size();
      double qmin = std::numeric_limits<double>::infinity();
      bool other = false;
      const bool ok = candidates_of(row, w->nb, [&](std::int32_t m, double q) {
        ++w->candidates;
        if (world != nullptr && m != row) {
          const double* xm = x.row(m).data();
          double dist2 = 0;
          for (int i = 0; i < d; ++i) dist2 += (xm[i] - xn[i]) * (xm[i] - xn[i]);
          const double reach =
              clearance[static_cast<std::size_t>(row)] + clearance[static_cast<std::size_t>(m)];
          if (!(dist2 < reach * reach) && !world->segment_free(xn, xm)) {
            ++w->removed;
            return;
          }
        }
        other = other || m != row;
        w->cols.push_back(m);
        w->vals.push_back(q);
        qmin = std::min(qmin, q);
      });
      if (!ok) {
        if (w->first_bad_cov < 0) w->first_bad_cov = row;
        continue;
      }
      if (!other) {
        w->isolated.push_back(static_cast<std::int32_t>(row));
        w->cols.resize(start);
        w->vals.resize(start);
        if (options.allow_self_loops) {
          w->cols.push_back(static_cast<std::int32_t>(row));
          w->vals.push_back(1.0);
          w->row_nnz[static_cast<std::size_t>(row - begin)] = 1;
        }
        continue;
      }
      const GaussianRow g =
          normalize_gaussian_row(w->cols.data(), w->vals.data(), start, w->cols.size(), qmin, dens);
      DWPLAN_DEMAND(g.sum > 0 && std::isfinite(g.sum), "row " << row << " weight sum " << g.sum);
      w->cols.resize(g.end);
      w->vals.resize(g.end);
      w->row_nnz[static_cast<std::size_t>(row - begin)] = static_cast<std::int32_t>(g.end - start);
    }
    return w;
  };

  auto append = [&](ChunkWork* w) {
    const std::int64_t begin = w->chunk * chunk_rows;
    const auto size = static_cast<std::int64_t>(w->cols.size());
    DWPLAN_REQUIRE(nnz + size < std::numeric_limits<std::int32_t>::max(),
                   "assemble_transitions: more than 2^31 - 1 nonzeros");
    if (nnz + size > capacity) {  // under-estimated: grow by half (copies what is written)
      capacity = std::min<std::int64_t>(std::max(nnz + size, capacity + capacity / 2),
                                        std::numeric_limits<std::int32_t>::max() - 1);
      p.data().resize(capacity);
      outer = p.outerIndexPtr();
    }
    std::copy(w->cols.begin(), w->cols.end(), p.innerIndexPtr() + nnz);
    std::copy(w->vals.begin(), w->vals.end(), p.valuePtr() + nnz);
    for (std::size_t i = 0; i < w->row_nnz.size(); ++i)
      outer[begin + static_cast<std::int64_t>(i) + 1] =
          outer[begin + static_cast<std::int64_t>(i)] + w->row_nnz[i];
    nnz += size;
    result.candidates += w->candidates;
    result.removed_by_obstacles += w->removed;
    isolated += static_cast<std::int64_t>(w->isolated.size());
    for (std::int32_t i : w->isolated)
      if (first_isolated.size() < 10) first_isolated.push_back(i);
    if (first_bad_cov < 0) first_bad_cov = w->first_bad_cov;
  };

  tbb::task_arena arena(threads);
  arena.execute([&] {
    tbb::parallel_pipeline(
        tokens,
        tbb::make_filter<void, ChunkWork*>(
            tbb::filter_mode::serial_in_order,
            [&](tbb::flow_control& fc) -> ChunkWork* {
              if (next_chunk >= chunks) {
                fc.stop();
                return nullptr;
              }
              // At most `tokens` chunks are in flight and they
              // leave in order, so this slot is free.
              ChunkWork* w =
                  &work[static_cast<std::size_t>(next_chunk % static_cast<std::int64_t>(tokens))];
              w->chunk = next_chunk++;
              return w;
            }) &
            tbb::make_filter<ChunkWork*, ChunkWork*>(tbb::filter_mode::parallel, compute) &
            tbb::make_filter<ChunkWork*, void>(tbb::filter_mode::serial_in_order, append));
  });
  std::vector<ChunkWork>().swap(work);

  DWPLAN_REQUIRE(first_bad_cov < 0,
                 "assemble_transitions: the one-step covariance of state "
                     << first_bad_cov
                     << " is not positive definite or its mean is not finite (the diffusion "
                        "must be nondegenerate, e.g. a controllable (A, B))");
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
  DWPLAN_DEMAND(outer[n] == nnz, "row pointers end at " << outer[n] << ", nonzeros " << nnz);
  p.data().resize(nnz);  // keeps the allocation; the unused tail was never touched
  return result;
}

}  // namespace dwplan::kernels
