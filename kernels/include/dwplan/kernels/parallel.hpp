#pragma once
// Deterministic parallel loops on oneTBB.
//
// dwplan's parallel kernels give the same bits for any thread count: each index is computed by
// exactly one task, with no reduction whose order depends on scheduling. `threads` is always a
// user option; 0 means "all cores oneTBB sees".
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <cstdint>

namespace dwplan::kernels {

/// Number of worker threads `threads` resolves to (0 → oneTBB's default concurrency).
inline int resolve_threads(int threads) {
  return threads > 0 ? threads : tbb::this_task_arena::max_concurrency();
}

/// Calls body(begin, end) over [0, n) in chunks of at most `grain` indices, on `threads` threads.
/// Chunks are disjoint, so a body that writes only to its own indices is deterministic.
template <class Body>
void parallel_for_chunks(std::int64_t n, std::int64_t grain, int threads, const Body& body) {
  if (n <= 0) return;
  if (grain < 1) grain = 1;
  tbb::task_arena arena(resolve_threads(threads));
  arena.execute([&] {
    tbb::parallel_for(
        tbb::blocked_range<std::int64_t>(0, n, grain),
        [&](const tbb::blocked_range<std::int64_t>& r) { body(r.begin(), r.end()); },
        tbb::simple_partitioner());
  });
}

}  // namespace dwplan::kernels
