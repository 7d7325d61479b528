#include "dwplan/io/atomic_output.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <ostream>
#include <streambuf>
#include <vector>

#include "dwplan/error.hpp"

namespace dwplan {
namespace {

namespace fs = std::filesystem;

// Temporaries in progress, readable from a signal handler: fixed slots of C strings, each slot
// claimed by an atomic flag. Few files are ever written at once, so 16 slots are plenty.
constexpr int kSlots = 16;
constexpr std::size_t kPathMax = 4096;
std::array<std::atomic<bool>, kSlots> slot_used{};
std::array<std::array<char, kPathMax>, kSlots> slot_path{};

int claim_slot(const std::string& path) {
  if (path.size() + 1 > kPathMax) return -1;
  for (int i = 0; i < kSlots; ++i) {
    bool expected = false;
    if (slot_used[i].compare_exchange_strong(expected, true)) {
      std::memcpy(slot_path[i].data(), path.c_str(), path.size() + 1);
      return i;
    }
  }
  return -1;  // untracked: still removed on exceptions, just not on signals
}

void release_slot(int slot) {
  if (slot >= 0) slot_used[slot].store(false);
}

extern "C" void remove_temporaries_and_exit(int signal_number) {
  for (int i = 0; i < kSlots; ++i) {
    if (slot_used[i].load()) ::unlink(slot_path[i].data());
  }
  ::_exit(128 + signal_number);
}

// --- The fault-injection hook of the header ---------------------------------------------------

/// A positive integer from the environment, 0 when unset or not one; `rest` gets what follows it.
long env_number(const char* name, std::string* rest = nullptr) {
  const char* text = std::getenv(name);
  if (text == nullptr || *text == '\0') return 0;
  char* end = nullptr;
  const long n = std::strtol(text, &end, 10);
  if (rest != nullptr) *rest = end;
  return (end != text && n > 0) ? n : 0;
}

struct FaultHook {
  long fail_at = 0, kill_at = 0;
  int kill_signal = SIGKILL;
  bool log = false;
  std::atomic<long> count{0};
  FaultHook() {
    fail_at = env_number("DWPLAN_FAULT_WRITE");
    std::string signal_name;
    kill_at = env_number("DWPLAN_FAULT_KILL", &signal_name);
    if (signal_name == ":INT") kill_signal = SIGINT;
    if (signal_name == ":TERM") kill_signal = SIGTERM;
    log = env_number("DWPLAN_FAULT_LOG") > 0;
  }
};

FaultHook& fault_hook() {
  static FaultHook hook;
  return hook;
}

/// Numbers one output operation; false when the hook makes it fail. May not return (a signal).
bool output_operation(const char* kind, const std::string& path) {
  FaultHook& hook = fault_hook();
  const long n = ++hook.count;
  if (hook.log)
    std::fprintf(stderr, "dwplan: output operation %ld: %s %s\n", n, kind, path.c_str());
  if (n == hook.kill_at) std::raise(hook.kill_signal);
  return n != hook.fail_at;
}

// --- A file behind an ostream, every write(2) of it one output operation ----------------------

/// std::filebuf hides the system calls (and their errno); this buffer issues them itself, so a
/// failure carries its reason and the hook sees each one.
class FileSink : public std::streambuf {
 public:
  explicit FileSink(const std::string& path)
      : path_(path), fd_(::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0666)) {
    if (fd_ < 0) error_ = errno;
    buffer_.resize(kBufferSize);
    setp(buffer_.data(), buffer_.data() + buffer_.size());
  }
  ~FileSink() override {
    if (fd_ >= 0) ::close(fd_);
  }
  FileSink(const FileSink&) = delete;
  FileSink& operator=(const FileSink&) = delete;

  bool opened() const { return fd_ >= 0; }
  int error() const { return error_; }  ///< errno of the first failure, 0 if none

  /// Writes what is buffered, fsyncs and closes; false (error() set) on any failure.
  bool finish() {
    if (!drain()) return false;
    if (!output_operation("fsync", path_)) return fail(ENOSPC);
    if (::fsync(fd_) != 0) return fail(errno);
    const int fd = fd_;
    fd_ = -1;
    if (::close(fd) != 0) return fail(errno);
    return error_ == 0;
  }

 protected:
  int_type overflow(int_type c) override {
    if (!drain()) return traits_type::eof();
    if (!traits_type::eq_int_type(c, traits_type::eof())) {
      *pptr() = traits_type::to_char_type(c);
      pbump(1);
    }
    return traits_type::not_eof(c);
  }
  int sync() override { return drain() ? 0 : -1; }

 private:
  static constexpr std::size_t kBufferSize = 64 * 1024;
  std::string path_;
  int fd_;
  int error_ = 0;
  std::vector<char> buffer_;

  bool fail(int error) {
    if (error_ == 0) error_ = error;
    return false;
  }

  /// Writes the put area out (one output operation), retrying partial writes and EINTR.
  bool drain() {
    if (error_ != 0 || fd_ < 0) return fail(error_ != 0 ? error_ : EBADF);
    const char* p = pbase();
    std::size_t left = static_cast<std::size_t>(pptr() - pbase());
    if (left == 0) return true;
    if (!output_operation("write", path_)) return fail(ENOSPC);
    while (left > 0) {
      const ssize_t n = ::write(fd_, p, left);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) return fail(n < 0 ? errno : EIO);
      p += n;
      left -= static_cast<std::size_t>(n);
    }
    setp(buffer_.data(), buffer_.data() + buffer_.size());
    return true;
  }
};

/// Removes DIR/.NAME.tmp.PID left by a process that no longer runs (a SIGKILL mid-write).
void remove_stale_temporaries(const fs::path& directory, const std::string& name) {
  const std::string prefix = "." + name + ".tmp.";
  std::error_code ec;
  for (fs::directory_iterator it(directory, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string entry = it->path().filename().string();
    if (entry.size() <= prefix.size() || entry.compare(0, prefix.size(), prefix) != 0) continue;
    const std::string pid_text = entry.substr(prefix.size());
    if (pid_text.find_first_not_of("0123456789") != std::string::npos || pid_text.size() > 9)
      continue;
    const long pid = std::stol(pid_text);
    if (pid <= 0 || pid == static_cast<long>(::getpid())) continue;
    if (::kill(static_cast<pid_t>(pid), 0) != 0 && errno == ESRCH) {
      std::error_code ignored;
      fs::remove(it->path(), ignored);
    }
  }
}

}  // namespace

void write_file_atomically(const std::string& path,
                           const std::function<void(std::ostream&)>& writer) {
  const fs::path final_path(path);
  const fs::path directory =
      final_path.has_parent_path() ? final_path.parent_path() : fs::path(".");
  const std::string name = final_path.filename().string();
  DWPLAN_REQUIRE(!name.empty(), "cannot write '" << path << "': no file name");
  remove_stale_temporaries(directory, name);
  const fs::path temp_path =
      directory / ("." + name + ".tmp." + std::to_string(static_cast<long>(::getpid())));
  const int slot = claim_slot(temp_path.string());
  try {
    {
      FileSink sink(temp_path.string());
      DWPLAN_REQUIRE(sink.opened(), "cannot open '" << temp_path.string() << "' for writing: "
                                                    << std::strerror(sink.error()));
      std::ostream out(&sink);
      writer(out);
      out.flush();
      const bool ok = out.good() && sink.finish();
      DWPLAN_REQUIRE(ok, "write error on '" << path << "': "
                                            << std::strerror(sink.error() != 0 ? sink.error() : EIO)
                                            << " (the previous file, if any, is left as it was)");
    }
    std::error_code ec;
    if (!output_operation("rename", path)) ec = std::make_error_code(std::errc::no_space_on_device);
    if (!ec) fs::rename(temp_path, final_path, ec);
    DWPLAN_REQUIRE(
        !ec, "cannot move '" << temp_path.string() << "' to '" << path << "': " << ec.message());
  } catch (...) {
    std::error_code ignored;
    fs::remove(temp_path, ignored);
    release_slot(slot);
    throw;
  }
  release_slot(slot);
  // Make the rename itself durable (best effort: a directory that cannot be opened is not an
  // error, the file is complete either way).
  const int dir_fd = ::open(directory.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dir_fd >= 0) {
    ::fsync(dir_fd);
    ::close(dir_fd);
  }
}

OutputDirectory::OutputDirectory(std::string path) : path_(std::move(path)) {
  DWPLAN_REQUIRE(!path_.empty(), "output directory: empty path");
  std::error_code ec;
  if (fs::exists(path_, ec)) {
    DWPLAN_REQUIRE(fs::is_directory(path_, ec),
                   "output directory '" << path_ << "' exists and is not a directory");
    return;
  }
  fs::create_directories(path_, ec);
  DWPLAN_REQUIRE(!ec, "output directory '" << path_ << "' cannot be created: " << ec.message());
}

void OutputDirectory::write(const std::string& name,
                            const std::function<void(std::ostream&)>& writer) const {
  write_file_atomically((fs::path(path_) / name).string(), writer);
}

void OutputDirectory::write_text(const std::string& name, const std::string& content) const {
  write(name, [&](std::ostream& out) { out << content; });
}

void install_interrupt_cleanup() {
  static std::once_flag once;
  std::call_once(once, [] {
    struct sigaction action {};
    action.sa_handler = remove_temporaries_and_exit;
    sigemptyset(&action.sa_mask);
    sigaction(SIGINT, &action, nullptr);
    sigaction(SIGTERM, &action, nullptr);
  });
}

}  // namespace dwplan
