#pragma once
// Which BLAS / LAPACK this process actually runs on. SuiteSparse (UMFPACK, CHOLMOD, SPQR) and
// ARPACK run their dense kernels through libblas.so.3 / liblapack.so.3, which Debian resolves at
// load time through update-alternatives (reference BLAS by default, OpenBLAS when
// libopenblas0-pthread is installed): the link line does not say which one a run used, so
// benchmarks (bench/blas_context.hpp) and `dwplan solve` record what was loaded.
//
// Header-only (glibc's dl_iterate_phdr and dlsym, no library to link) so that the benchmarks,
// which do not link the command-line tool, share the one implementation.
#include <dlfcn.h>
#include <link.h>

#include <climits>
#include <cstdlib>
#include <string>
#include <vector>

namespace dwplan::cli {

struct BlasLibrary {
  /// "openblas" (openblas_get_config is loaded), "reference" (Debian's netlib libblas.so.3 in
  /// .../blas/), "mkl", "blis", "none" (no BLAS loaded) or "unknown".
  std::string name;
  std::string config;  ///< openblas_get_config(), e.g. "OpenBLAS 0.3.21 DYNAMIC_ARCH ...", else ""
  int threads = 0;     ///< openblas_get_num_threads(); 1 for the (serial) reference BLAS; 0 unknown
  std::vector<std::string> libraries;  ///< resolved paths of the loaded BLAS / LAPACK libraries

  /// One line: "openblas (OpenBLAS 0.3.21 ..., 2 threads): /usr/lib/.../libblas.so.3, ...".
  std::string describe() const {
    std::string out = name;
    if (!config.empty() || threads > 0) {
      out += " (";
      if (!config.empty()) out += config;
      if (!config.empty() && threads > 0) out += ", ";
      if (threads > 0) out += std::to_string(threads) + (threads == 1 ? " thread" : " threads");
      out += ")";
    }
    for (std::size_t i = 0; i < libraries.size(); ++i) out += (i == 0 ? ": " : ", ") + libraries[i];
    return out;
  }
};

namespace blas_detail {

inline bool contains(const std::string& text, const char* needle) {
  return text.find(needle) != std::string::npos;
}

// Collects the loaded shared objects whose file name names a BLAS or LAPACK, resolved through
// their symbolic links (the alternatives' /usr/lib/x86_64-linux-gnu/libblas.so.3 is one).
inline int collect(dl_phdr_info* info, std::size_t, void* data) {
  const std::string path = info->dlpi_name ? info->dlpi_name : "";
  const std::string file = path.substr(path.find_last_of('/') + 1);
  if (contains(file, "blas") || contains(file, "lapack") || contains(file, "mkl_rt")) {
    char resolved[PATH_MAX];
    auto& out = *static_cast<std::vector<std::string>*>(data);
    out.push_back(realpath(path.c_str(), resolved) ? std::string(resolved) : path);
  }
  return 0;
}

}  // namespace blas_detail

/// The BLAS of this process, as loaded (see BlasLibrary).
inline BlasLibrary loaded_blas() {
  BlasLibrary b;
  dl_iterate_phdr(blas_detail::collect, &b.libraries);
  using ConfigFn = char* (*)();
  using ThreadsFn = int (*)();
  const auto config = reinterpret_cast<ConfigFn>(dlsym(RTLD_DEFAULT, "openblas_get_config"));
  const auto threads = reinterpret_cast<ThreadsFn>(dlsym(RTLD_DEFAULT, "openblas_get_num_threads"));
  bool reference = false, mkl = false, blis = false;
  for (const std::string& path : b.libraries) {
    reference = reference || blas_detail::contains(path, "/blas/libblas");
    mkl = mkl || blas_detail::contains(path, "mkl");
    blis = blis || blas_detail::contains(path, "blis");
  }
  if (config != nullptr) {
    b.name = "openblas";
    b.config = config();
    if (threads != nullptr) b.threads = threads();
  } else if (mkl) {
    b.name = "mkl";
  } else if (blis) {
    b.name = "blis";
  } else if (reference) {
    b.name = "reference";
    b.threads = 1;
  } else {
    b.name = b.libraries.empty() ? "none" : "unknown";
  }
  return b;
}

}  // namespace dwplan::cli
