// The per-process input file of fuzz_target.hpp.
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <map>

#include "fuzz_target.hpp"

namespace dwplan::fuzz {
namespace {

// Removes the files at exit, so neither fuzzing nor the replay leaves anything in the temp dir.
struct InputFiles {
  std::map<std::string, std::string> by_extension;
  ~InputFiles() {
    for (const auto& entry : by_extension) std::remove(entry.second.c_str());
  }
};

}  // namespace

const std::string& write_input_file(const std::uint8_t* data, std::size_t size,
                                    const char* extension) {
  static InputFiles files;
  std::string& path = files.by_extension[extension];
  if (path.empty()) {
    // tmpfs when there is one: rewriting a file in /tmp on a disk costs milliseconds (measured
    // 5 ms per write and read on the development VM, 0.1 ms in /dev/shm), which would make the
    // file-reading targets 20 times slower than the in-memory ones.
    std::error_code error;
    const std::filesystem::path dir =
        std::filesystem::is_directory("/dev/shm", error) && ::access("/dev/shm", W_OK) == 0
            ? std::filesystem::path("/dev/shm")
            : std::filesystem::temp_directory_path();
    path = (dir / ("dwplan_fuzz_" + std::to_string(::getpid()) + extension)).string();
  }
  std::FILE* out = std::fopen(path.c_str(), "wb");
  if (out == nullptr) throw std::runtime_error("fuzz: cannot write " + path);
  const bool ok = (size == 0 || std::fwrite(data, 1, size, out) == size);
  if (std::fclose(out) != 0 || !ok) throw std::runtime_error("fuzz: cannot write " + path);
  return path;
}

}  // namespace dwplan::fuzz
