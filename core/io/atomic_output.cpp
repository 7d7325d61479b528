#include "dwplan/io/atomic_output.hpp"

#include <unistd.h>

#include <array>
#include <atomic>
#include <csignal>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>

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

}  // namespace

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
  const fs::path final_path = fs::path(path_) / name;
  const fs::path temp_path =
      fs::path(path_) / ("." + name + ".tmp." + std::to_string(static_cast<long>(::getpid())));
  const int slot = claim_slot(temp_path.string());
  try {
    {
      std::ofstream out(temp_path, std::ios::binary | std::ios::trunc);
      DWPLAN_REQUIRE(out.good(), "cannot open '" << temp_path.string() << "' for writing");
      writer(out);
      out.flush();
      DWPLAN_REQUIRE(out.good(), "write error on '" << final_path.string() << "' (disk full?)");
    }
    std::error_code ec;
    fs::rename(temp_path, final_path, ec);
    DWPLAN_REQUIRE(!ec, "cannot move '" << temp_path.string() << "' to '" << final_path.string()
                                        << "': " << ec.message());
  } catch (...) {
    std::error_code ignored;
    fs::remove(temp_path, ignored);
    release_slot(slot);
    throw;
  }
  release_slot(slot);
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
