// Binary save/load of the diffusion wavelet trees (dwplan/tree/tree_io.hpp): the file framing
// shared by both kinds (tree_file_codec.hpp), the chain fingerprint, and the orthonormal tree's
// payload. The localized tree's payload: localized_tree_io.cpp.
#include "dwplan/tree/tree_io.hpp"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>

#include <cerrno>
#include <fstream>

#include "dwplan/error.hpp"
#include "dwplan/io/atomic_output.hpp"
#include "tree_file_codec.hpp"

namespace dwplan {
namespace detail {
namespace {

constexpr char kMagic[8] = {'D', 'W', 'P', 'T', 'R', 'E', 'E', '\0'};
constexpr std::size_t kHeaderSize = 8 + 4 + 8 + 8 + 8;

// Asks for transparent huge pages under a large fresh buffer before it is first written. A
// depth-4 tree copies 1.6 GB into new memory; with 4 KiB pages that is ~400,000 page faults,
// which on a virtual machine cost more than the copy (measured on a 2-core VM: tree load 22 s,
// 12 s with huge pages). Only a hint: the bits are the same with or without it.
void advise_huge_pages(void* data, std::size_t bytes) {
#ifdef MADV_HUGEPAGE
  constexpr std::uintptr_t kHuge = std::uintptr_t{2} << 20;
  if (bytes < 2 * kHuge) return;
  const auto begin = (reinterpret_cast<std::uintptr_t>(data) + kHuge - 1) & ~(kHuge - 1);
  const auto end = (reinterpret_cast<std::uintptr_t>(data) + bytes) & ~(kHuge - 1);
  if (end > begin) ::madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);
#else
  (void)data;
  (void)bytes;
#endif
}

/// The `dwplan tree` option that builds a tree of this kind (named by the wrong-kind errors).
std::string build_option(TreeBasis basis) {
  return std::string("`dwplan tree --basis ") + to_string(basis) + "`";
}

/// Magic and version of the header at `bytes` (at least 12 bytes).
void check_magic_and_version(const std::string& path, const char* bytes) {
  DWPLAN_REQUIRE(std::memcmp(bytes, kMagic, sizeof(kMagic)) == 0,
                 "tree file " << path << ": not a dwplan tree file (bad magic)");
  std::uint32_t version;
  std::memcpy(&version, bytes + 8, 4);
  DWPLAN_REQUIRE(version == kTreeFileVersion,
                 "tree file " << path << ": version " << version << " is not supported (expected "
                              << kTreeFileVersion << "; rebuild the tree with this dwplan)");
}

TreeBasis basis_from_code(const std::string& path, std::uint8_t code) {
  DWPLAN_REQUIRE(code == static_cast<std::uint8_t>(TreeBasis::orthonormal) ||
                     code == static_cast<std::uint8_t>(TreeBasis::localized),
                 "tree file " << path << ": unknown basis kind code " << static_cast<int>(code));
  return static_cast<TreeBasis>(code);
}

}  // namespace

void TreeFileWriter::put_matrix(const SparseMatrixD& A) {
  // A stored matrix is compressed already; a copy only for one that is not.
  SparseMatrixD copy;
  if (!A.isCompressed()) {
    copy = A;
    copy.makeCompressed();
  }
  const SparseMatrixD& M = A.isCompressed() ? A : copy;
  put<std::int64_t>(M.rows());
  put<std::int64_t>(M.cols());
  put_array(M.outerIndexPtr(), static_cast<std::size_t>(M.cols()) + 1);
  put_array(M.innerIndexPtr(), static_cast<std::size_t>(M.nonZeros()));
  put_array(M.valuePtr(), static_cast<std::size_t>(M.nonZeros()));
}

void TreeFileReader::append_matrix(std::vector<SparseMatrixD>& to) {
  SparseMatrixD m = get_matrix();
  to.emplace_back();
  to.back().swap(m);
}

SparseMatrixD TreeFileReader::get_matrix() {
  const auto rows = get<std::int64_t>();
  const auto cols = get<std::int64_t>();
  DWPLAN_REQUIRE(rows >= 0 && cols >= 0 && rows < (1ll << 31) && cols < (1ll << 31),
                 "tree file " << path_ << ": malformed matrix size " << rows << " x " << cols);
  // Copied once, straight into the matrix's compressed storage, then checked there.
  std::size_t n_outer = 0, nnz = 0, n_values = 0;
  const char* outer_bytes = get_raw<int>(static_cast<std::size_t>(cols) + 1, n_outer);
  const char* inner_bytes = get_raw<int>(SIZE_MAX, nnz);
  const char* value_bytes = get_raw<double>(nnz, n_values);
  SparseMatrixD M(rows, cols);
  M.resizeNonZeros(static_cast<Eigen::Index>(nnz));
  std::memcpy(M.outerIndexPtr(), outer_bytes, n_outer * sizeof(int));
  if (nnz > 0) {
    advise_huge_pages(M.innerIndexPtr(), nnz * sizeof(int));
    advise_huge_pages(M.valuePtr(), nnz * sizeof(double));
    std::memcpy(M.innerIndexPtr(), inner_bytes, nnz * sizeof(int));
    std::memcpy(M.valuePtr(), value_bytes, nnz * sizeof(double));
  }
  const int* outer = M.outerIndexPtr();
  const int* inner = M.innerIndexPtr();
  const double* values = M.valuePtr();
  DWPLAN_REQUIRE(outer[0] == 0 && outer[cols] == static_cast<int>(nnz),
                 "tree file " << path_ << ": malformed matrix column pointers");
  for (std::int64_t c = 0; c < cols; ++c)
    DWPLAN_REQUIRE(outer[c] <= outer[c + 1],
                   "tree file " << path_ << ": malformed matrix column pointers");
  for (std::size_t t = 0; t < nnz; ++t)
    DWPLAN_REQUIRE(inner[t] >= 0 && inner[t] < rows, "tree file "
                                                         << path_ << ": row index " << inner[t]
                                                         << " out of range [0, " << rows << ")");
  // dwplan never writes NaN or Inf; one in a file (crafted, or a checksum collision) would reach
  // the planners' products and exponentials, and from there a written plan.
  for (std::size_t k = 0; k < nnz; ++k)
    DWPLAN_REQUIRE(std::isfinite(values[k]), "tree file " << path_ << ": non-finite value "
                                                          << values[k] << " in a stored matrix");
  for (std::int64_t c = 0; c < cols; ++c)
    for (int t = outer[c] + 1; t < outer[c + 1]; ++t)
      DWPLAN_REQUIRE(inner[t] > inner[t - 1],
                     "tree file " << path_ << ": unsorted row indices in column " << c);
  return M;
}

MappedFile::MappedFile(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  DWPLAN_REQUIRE(fd >= 0, "tree file " << path << ": cannot open for reading ("
                                       << std::strerror(errno) << ")");
  struct stat st {};
  const bool stat_ok = ::fstat(fd, &st) == 0;
  const int stat_errno = errno;
  if (!stat_ok || !S_ISREG(st.st_mode)) {
    ::close(fd);
    DWPLAN_REQUIRE(stat_ok,
                   "tree file " << path << ": cannot stat (" << std::strerror(stat_errno) << ")");
    DWPLAN_REQUIRE(false, "tree file " << path << ": not a regular file");
  }
  size_ = static_cast<std::size_t>(st.st_size);
  if (size_ > 0) {
    void* p = ::mmap(nullptr, size_, PROT_READ, MAP_PRIVATE, fd, 0);
    const int map_errno = errno;
    ::close(fd);
    DWPLAN_REQUIRE(p != MAP_FAILED, "tree file " << path << ": cannot map " << size_ << " bytes ("
                                                 << std::strerror(map_errno) << ")");
    ::madvise(p, size_, MADV_SEQUENTIAL);  // read once, front to back
    data_ = static_cast<const char*>(p);
  } else {
    ::close(fd);
  }
}

MappedFile::MappedFile(MappedFile&& other) noexcept : data_(other.data_), size_(other.size_) {
  other.data_ = nullptr;
  other.size_ = 0;
}

MappedFile::~MappedFile() {
  if (data_ != nullptr) ::munmap(const_cast<char*>(data_), size_);
}

void write_tree_file(const std::string& path, const std::function<void(TreeFileWriter&)>& payload,
                     std::uint64_t fingerprint) {
  TreeFileWriter counter;
  payload(counter);
  const std::uint64_t size = counter.size();
  const std::uint64_t checksum = counter.checksum();
  // Hidden temporary, fsync, rename; removed on failure and on SIGINT/SIGTERM (atomic_output.hpp).
  write_file_atomically(path, [&](std::ostream& out) {
    out.write(kMagic, sizeof(kMagic));
    out.write(reinterpret_cast<const char*>(&kTreeFileVersion), sizeof(kTreeFileVersion));
    out.write(reinterpret_cast<const char*>(&size), sizeof(size));
    out.write(reinterpret_cast<const char*>(&fingerprint), sizeof(fingerprint));
    out.write(reinterpret_cast<const char*>(&checksum), sizeof(checksum));
    TreeFileWriter writer(&out);
    payload(writer);
    DWPLAN_DEMAND(writer.size() == size && writer.checksum() == checksum,
                  "tree file " << path << ": the payload changed between counting and writing");
  });
}

TreeFileContents read_tree_file(const std::string& path, TreeBasis expected,
                                std::uint64_t expected_fingerprint) {
  TreeFileContents file{MappedFile(path)};
  const MappedFile& bytes = file.bytes;
  DWPLAN_REQUIRE(bytes.size() >= kHeaderSize, "tree file "
                                                  << path << ": truncated (" << bytes.size()
                                                  << " bytes, header needs " << kHeaderSize << ")");
  check_magic_and_version(path, bytes.data());
  std::uint64_t size, checksum;
  std::memcpy(&size, bytes.data() + 12, 8);
  std::memcpy(&file.fingerprint, bytes.data() + 20, 8);
  std::memcpy(&checksum, bytes.data() + 28, 8);
  DWPLAN_REQUIRE(bytes.size() - kHeaderSize >= size,
                 "tree file " << path << ": truncated (payload has " << bytes.size() - kHeaderSize
                              << " of " << size << " bytes)");
  DWPLAN_REQUIRE(bytes.size() - kHeaderSize == size,
                 "tree file " << path << ": " << bytes.size() - kHeaderSize - size
                              << " unexpected bytes after the payload");
  const std::uint64_t actual = fnv1a(bytes.data() + kHeaderSize, size);
  DWPLAN_REQUIRE(actual == checksum, "tree file " << path << ": corrupted (checksum " << std::hex
                                                  << actual << " != stored " << checksum << ")");
  DWPLAN_REQUIRE(size >= 1, "tree file " << path << ": malformed payload (no basis kind)");
  const TreeBasis held =
      basis_from_code(path, static_cast<std::uint8_t>(bytes.data()[kHeaderSize]));
  DWPLAN_REQUIRE(
      held == expected, "tree file "
                            << path << " holds " << (held == TreeBasis::orthonormal ? "an " : "a ")
                            << to_string(held) << " tree, not the " << to_string(expected)
                            << " tree asked for (build one with " << build_option(expected) << ")");
  DWPLAN_REQUIRE(expected_fingerprint == 0 || file.fingerprint == expected_fingerprint,
                 "tree file " << path << ": built for a different chain (fingerprint " << std::hex
                              << file.fingerprint << ", this chain has " << expected_fingerprint
                              << ")");
  file.payload_begin = kHeaderSize + 1;
  return file;
}

}  // namespace detail

namespace {

void put_level(detail::TreeFileWriter& w, const TreeLevelSummary& s) {
  w.put<std::int32_t>(s.level);
  w.put<std::uint8_t>(s.identity_basis ? 1 : 0);
  for (std::int64_t v :
       {s.dim, s.next_dim, s.wavelet_dim, s.nnz_operator, s.nnz_basis_change, s.nnz_wavelets,
        s.nnz_scaling, s.blocks, s.separator_columns, s.rank_count})
    w.put(v);
  for (double v : {s.tolerance, s.precision, s.orthonormality_error, s.scaling_orthonormality_error,
                   s.wavelet_orthonormality_error, s.wavelet_scaling_error, s.qr_seconds,
                   s.operator_seconds, s.wavelet_seconds, s.check_seconds, s.seconds})
    w.put(v);
}

TreeLevelSummary get_level(detail::TreeFileReader& r) {
  TreeLevelSummary s;
  s.level = r.get<std::int32_t>();
  s.identity_basis = r.get<std::uint8_t>() != 0;
  for (std::int64_t* v : {&s.dim, &s.next_dim, &s.wavelet_dim, &s.nnz_operator, &s.nnz_basis_change,
                          &s.nnz_wavelets, &s.nnz_scaling, &s.blocks, &s.separator_columns})
    *v = r.get<std::int64_t>();
  s.rank_count = r.get<std::int64_t>();
  for (double* v :
       {&s.tolerance, &s.precision, &s.orthonormality_error, &s.scaling_orthonormality_error,
        &s.wavelet_orthonormality_error, &s.wavelet_scaling_error, &s.qr_seconds,
        &s.operator_seconds, &s.wavelet_seconds, &s.check_seconds, &s.seconds})
    *v = r.get<double>();
  return s;
}

}  // namespace

/// Serialization access to the tree's private members.
struct TreeAccess {
  static void payload(const DiffusionWaveletTree& t, detail::TreeFileWriter& w) {
    w.put<std::uint8_t>(static_cast<std::uint8_t>(TreeBasis::orthonormal));
    const TreeOptions& o = t.options_;
    w.put(o.precision);
    w.put<std::int32_t>(o.max_levels);
    w.put<std::int64_t>(o.stop_dim);
    w.put<std::int32_t>(static_cast<std::int32_t>(o.engine));
    w.put<std::int32_t>(o.threads);
    w.put(o.drop_threshold);
    w.put<std::int64_t>(o.block_size);
    w.put<std::uint8_t>(o.compute_wavelets ? 1 : 0);
    w.put(o.identity_rank_ratio);
    w.put<std::uint8_t>(o.count_rank_first ? 1 : 0);
    const TreeSummary& s = t.summary_;
    w.put_string(s.engine);
    w.put_string(s.stop_reason);
    w.put<std::int32_t>(s.threads);
    for (double v : {s.precision, s.drop_threshold, s.max_precision_error,
                     s.max_orthonormality_error, s.seconds})
      w.put(v);
    w.put<std::int64_t>(s.total_nnz);
    w.put<std::uint64_t>(s.levels.size());
    for (const auto& l : s.levels) put_level(w, l);
    w.put_array(t.dims_.data(), t.dims_.size());
    const int J = t.levels();
    for (int j = 0; j <= J; ++j) {
      w.put_matrix(t.operators_[j]);
      w.put_matrix(t.scaling_[j]);
      if (j < J) {
        w.put_matrix(t.basis_change_[j]);
        w.put_matrix(t.wavelets_[j]);
        w.put_array(t.pivots_[j].data(), t.pivots_[j].size());
      }
    }
  }

  static DiffusionWaveletTree from_payload(const std::string& path, detail::TreeFileReader& r,
                                           std::uint64_t fingerprint) {
    DiffusionWaveletTree t;
    t.fingerprint_ = fingerprint;
    TreeOptions& o = t.options_;
    o.precision = r.get<double>();
    o.max_levels = r.get<std::int32_t>();
    o.stop_dim = r.get<std::int64_t>();
    const auto engine = r.get<std::int32_t>();
    DWPLAN_REQUIRE(engine == 0 || engine == 1,
                   "tree file " << path << ": unknown QR engine code " << engine);
    o.engine = static_cast<kernels::QrEngineKind>(engine);
    o.threads = r.get<std::int32_t>();
    o.drop_threshold = r.get<double>();
    o.block_size = r.get<std::int64_t>();
    o.compute_wavelets = r.get<std::uint8_t>() != 0;
    o.identity_rank_ratio = r.get<double>();
    o.count_rank_first = r.get<std::uint8_t>() != 0;
    TreeSummary& s = t.summary_;
    s.engine = r.get_string();
    s.stop_reason = r.get_string();
    s.threads = r.get<std::int32_t>();
    for (double* v : {&s.precision, &s.drop_threshold, &s.max_precision_error,
                      &s.max_orthonormality_error, &s.seconds})
      *v = r.get<double>();
    s.total_nnz = r.get<std::int64_t>();
    const auto nlev = r.get<std::uint64_t>();
    DWPLAN_REQUIRE(nlev >= 1 && nlev <= 65,
                   "tree file " << path << ": malformed level count " << nlev);
    for (std::uint64_t i = 0; i < nlev; ++i) s.levels.push_back(get_level(r));
    t.dims_ = r.get_array<std::int64_t>(nlev);
    const int J = static_cast<int>(nlev) - 1;
    // Reserved: a reallocation would copy every matrix (Eigen 3.4's SparseMatrix cannot move).
    for (auto* v : {&t.operators_, &t.scaling_, &t.basis_change_, &t.wavelets_}) v->reserve(nlev);
    for (int j = 0; j <= J; ++j) {
      r.append_matrix(t.operators_);
      r.append_matrix(t.scaling_);
      const std::int64_t nj = t.dims_[j];
      DWPLAN_REQUIRE(
          t.operators_[j].rows() == nj && t.operators_[j].cols() == nj &&
              t.scaling_[j].rows() == t.dims_[0] && t.scaling_[j].cols() == nj,
          "tree file " << path << ": level " << j << " matrices do not match |X_j| = " << nj);
      if (j < J) {
        r.append_matrix(t.basis_change_);
        r.append_matrix(t.wavelets_);
        t.pivots_.push_back(r.get_array<std::int64_t>(static_cast<std::size_t>(t.dims_[j + 1])));
        DWPLAN_REQUIRE(t.basis_change_[j].rows() == nj &&
                           t.basis_change_[j].cols() == t.dims_[j + 1] &&
                           t.wavelets_[j].rows() == nj,
                       "tree file " << path << ": level " << j << " basis sizes are inconsistent");
      }
    }
    DWPLAN_REQUIRE(r.at_end(), "tree file " << path << ": trailing bytes after the payload");
    return t;
  }
};

const char* to_string(TreeBasis basis) {
  return basis == TreeBasis::localized ? "localized" : "orthonormal";
}

TreeBasis parse_tree_basis(const std::string& name) {
  if (name == "orthonormal") return TreeBasis::orthonormal;
  DWPLAN_REQUIRE(name == "localized",
                 "tree basis '" << name << "' is not one of: localized, orthonormal");
  return TreeBasis::localized;
}

std::uint64_t chain_fingerprint(const TransitionMatrix& P_in) {
  TransitionMatrix P = P_in;
  P.makeCompressed();
  const std::int64_t dims[2] = {P.rows(), P.cols()};
  std::uint64_t h = detail::fnv1a(dims, sizeof(dims));
  h = detail::fnv1a(P.outerIndexPtr(), sizeof(int) * (P.outerSize() + 1), h);
  h = detail::fnv1a(P.innerIndexPtr(), sizeof(int) * P.nonZeros(), h);
  h = detail::fnv1a(P.valuePtr(), sizeof(double) * P.nonZeros(), h);
  return h == 0 ? 1 : h;  // 0 is reserved for "no expectation"
}

TreeBasis tree_file_basis(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  DWPLAN_REQUIRE(in.good(), "tree file " << path << ": cannot open for reading");
  char head[detail::kHeaderSize + 1] = {};
  in.read(head, sizeof(head));
  const auto got = static_cast<std::size_t>(in.gcount());
  DWPLAN_REQUIRE(got >= 12, "tree file " << path << ": truncated (" << got
                                         << " bytes, header needs " << detail::kHeaderSize << ")");
  detail::check_magic_and_version(path, head);
  DWPLAN_REQUIRE(got == sizeof(head), "tree file " << path << ": truncated (" << got
                                                   << " bytes, header and basis kind need "
                                                   << sizeof(head) << ")");
  return detail::basis_from_code(path, static_cast<std::uint8_t>(head[detail::kHeaderSize]));
}

void save_tree(const DiffusionWaveletTree& tree, const std::string& path) {
  detail::write_tree_file(
      path, [&](detail::TreeFileWriter& w) { TreeAccess::payload(tree, w); },
      tree.chain_fingerprint());
}

DiffusionWaveletTree load_tree(const std::string& path, std::uint64_t expected_fingerprint) {
  const detail::TreeFileContents file =
      detail::read_tree_file(path, TreeBasis::orthonormal, expected_fingerprint);
  detail::TreeFileReader reader = file.reader(path);
  return TreeAccess::from_payload(path, reader, file.fingerprint);
}

DiffusionWaveletTree load_tree_for(const std::string& path, const TransitionMatrix& P) {
  return load_tree(path, chain_fingerprint(P));
}

}  // namespace dwplan
