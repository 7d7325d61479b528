#pragma once
// Every benchmark binary records which BLAS it ran on (issue 15): SuiteSparse's and ARPACK's
// dense kernels, hence shift-invert and the sparse QR / Cholesky times, depend on it, and Debian
// picks libblas.so.3 at load time (update-alternatives). Including this header adds the context
// entry "blas" (apps/blas_library.hpp, e.g. "openblas (OpenBLAS 0.3.21 ..., 2 threads):
// /usr/lib/x86_64-linux-gnu/openblas-pthread/libblas.so.3, ...") to the benchmark's context, at
// static initialization — before main, after every dependency was loaded — so it appears in the
// console header and the JSON "context" of every run.
#include <benchmark/benchmark.h>

#include <string>

#include "../apps/blas_library.hpp"

namespace dwplan::bench {

/// The one-line description of the loaded BLAS (dwplan::cli::BlasLibrary::describe).
inline std::string blas_context() { return cli::loaded_blas().describe(); }

/// Registers blas_context() as the benchmark context "blas"; idempotent. Returns true.
inline bool add_blas_context() {
  static const bool added = [] {
    benchmark::AddCustomContext("blas", blas_context());
    return true;
  }();
  return added;
}

/// The registration itself: one per program (an inline variable), run before main.
inline const bool blas_context_registered = add_blas_context();

}  // namespace dwplan::bench
