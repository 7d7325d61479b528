#pragma once
// Private to core/tree: the byte-level pieces of the tree file (dwplan/tree/tree_io.hpp) shared by
// the orthonormal payload (tree_io.cpp) and the localized one (localized_tree_io.cpp) — the
// FNV-1a hash, a little-endian payload writer and a bounds-checked reader, and the framing
// (header, checksum, basis kind, fingerprint) around a payload.
#include <cstdint>
#include <cstring>
#include <functional>
#include <ostream>
#include <string>
#include <type_traits>
#include <vector>

#include "dwplan/error.hpp"
#include "dwplan/tree/tree_io.hpp"

namespace dwplan::detail {

/// FNV-1a 64-bit, continuing from h.
inline std::uint64_t fnv1a(const void* data, std::size_t size,
                           std::uint64_t h = 1469598103934665603ull) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (std::size_t i = 0; i < size; ++i) {
    h ^= p[i];
    h *= 1099511628211ull;
  }
  return h;
}

/// Emits trivially copyable values, arrays (u64 length + elements) and CSC matrices: the payload.
/// It never holds the payload (at depth 5 it is ~8 GB): it counts the bytes and their FNV-1a
/// checksum and, when given a stream, writes them to it. write_tree_file runs the payload twice,
/// first to count (the header holds size and checksum), then to write.
class TreeFileWriter {
 public:
  explicit TreeFileWriter(std::ostream* out = nullptr) : out_(out) {}
  template <class T>
  void put(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    bytes(reinterpret_cast<const char*>(&v), sizeof(T));
  }
  template <class T>
  void put_array(const T* p, std::size_t n) {
    put<std::uint64_t>(n);
    bytes(reinterpret_cast<const char*>(p), n * sizeof(T));
  }
  template <class T>
  void put_vector(const std::vector<T>& v) {
    put_array(v.data(), v.size());
  }
  void put_string(const std::string& s) { put_array(s.data(), s.size()); }
  /// rows, cols (i64), then the compressed column pointers, row indices and values.
  void put_matrix(const SparseMatrixD& A);
  std::uint64_t size() const { return size_; }          ///< bytes emitted so far
  std::uint64_t checksum() const { return checksum_; }  ///< FNV-1a of those bytes

 private:
  void bytes(const char* p, std::size_t n) {
    size_ += n;
    checksum_ = fnv1a(p, n, checksum_);
    if (out_ != nullptr && n > 0) out_->write(p, static_cast<std::streamsize>(n));
  }
  std::ostream* out_;
  std::uint64_t size_ = 0;
  std::uint64_t checksum_ = fnv1a(nullptr, 0);
};

/// Reads what TreeFileWriter wrote; every malformed or short field is an InputError naming the
/// file (the checksum catches corruption first; these checks keep a crafted file from crashing).
class TreeFileReader {
 public:
  TreeFileReader(const std::string& path, const char* data, std::size_t size)
      : path_(path), p_(data), end_(data + size) {}
  template <class T>
  T get() {
    static_assert(std::is_trivially_copyable_v<T>);
    T v;
    need(sizeof(T));
    std::memcpy(&v, p_, sizeof(T));
    p_ += sizeof(T);
    return v;
  }
  /// An array; with `expected` ≠ SIZE_MAX its length must be exactly that.
  template <class T>
  std::vector<T> get_array(std::size_t expected = SIZE_MAX) {
    const auto n = get<std::uint64_t>();
    DWPLAN_REQUIRE(
        expected == SIZE_MAX || n == expected,
        "tree file " << path_ << ": malformed array of " << n << " entries, expected " << expected);
    DWPLAN_REQUIRE(n <= static_cast<std::uint64_t>(end_ - p_) / sizeof(T),
                   "tree file " << path_ << ": malformed array length " << n);
    std::vector<T> v(n);
    if (n > 0) std::memcpy(v.data(), p_, n * sizeof(T));
    p_ += n * sizeof(T);
    return v;
  }
  /// An array's elements left in place: its length n (exactly `expected` unless SIZE_MAX) and a
  /// pointer to its n · sizeof(T) bytes (unaligned: copy them out with memcpy).
  template <class T>
  const char* get_raw(std::size_t expected, std::size_t& n) {
    const auto length = get<std::uint64_t>();
    DWPLAN_REQUIRE(expected == SIZE_MAX || length == expected,
                   "tree file " << path_ << ": malformed array of " << length
                                << " entries, expected " << expected);
    DWPLAN_REQUIRE(length <= static_cast<std::uint64_t>(end_ - p_) / sizeof(T),
                   "tree file " << path_ << ": malformed array length " << length);
    n = static_cast<std::size_t>(length);
    const char* at = p_;
    p_ += n * sizeof(T);
    return at;
  }
  std::string get_string() {
    const std::vector<char> c = get_array<char>();
    return std::string(c.begin(), c.end());
  }
  /// A matrix with validated sizes, column pointers and sorted, in-range row indices.
  SparseMatrixD get_matrix();
  /// get_matrix() swapped onto the end of `to`. Eigen 3.4's SparseMatrix has no move
  /// constructor, so push_back(get_matrix()) would copy each matrix once more (1.6 GB at depth 4,
  /// into new memory whose page faults cost more than the copy: tree load 19 -> 8.7 s).
  void append_matrix(std::vector<SparseMatrixD>& to);
  bool at_end() const { return p_ == end_; }
  const std::string& path() const { return path_; }

 private:
  void need(std::size_t n) const {
    DWPLAN_REQUIRE(static_cast<std::size_t>(end_ - p_) >= n,
                   "tree file " << path_ << ": malformed payload (ends early)");
  }
  std::string path_;
  const char* p_;
  const char* end_;
};

/// Writes header + payload to `path` atomically (temporary file + rename). `payload` emits the
/// payload into the writer it is given, the same bytes on both of its calls (counting, then
/// writing); its first byte must be its basis kind (tree_io.hpp's format).
void write_tree_file(const std::string& path, const std::function<void(TreeFileWriter&)>& payload,
                     std::uint64_t fingerprint);

/// A file mapped read-only (mmap): its bytes are the page cache's, neither copied nor zeroed
/// (a depth-4 tree file is 1.58 GB). Move-only; unmapped on destruction.
class MappedFile {
 public:
  /// InputError naming `path` when it cannot be opened, is not a regular file, or cannot be
  /// mapped. An empty file maps to size() == 0.
  explicit MappedFile(const std::string& path);
  MappedFile(MappedFile&& other) noexcept;
  MappedFile& operator=(MappedFile&&) = delete;
  MappedFile(const MappedFile&) = delete;
  ~MappedFile();
  const char* data() const { return data_; }
  std::size_t size() const { return size_; }

 private:
  const char* data_ = nullptr;
  std::size_t size_ = 0;
};

/// A tree file read and checked: magic, version (old ones: "rebuild"), size, checksum, basis
/// kind = `expected` (else an InputError naming the kind it holds and the `dwplan tree --basis`
/// option that builds the expected one), then the fingerprint (if expected_fingerprint ≠ 0).
struct TreeFileContents {
  MappedFile bytes;               ///< the whole file
  std::size_t payload_begin = 0;  ///< first byte after the basis kind
  std::uint64_t fingerprint = 0;
  TreeFileReader reader(const std::string& path) const {
    return TreeFileReader(path, bytes.data() + payload_begin, bytes.size() - payload_begin);
  }
};
TreeFileContents read_tree_file(const std::string& path, TreeBasis expected,
                                std::uint64_t expected_fingerprint);

}  // namespace dwplan::detail
