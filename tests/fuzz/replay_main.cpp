// Replays a fuzz target's seed corpus and regression inputs without libFuzzer (the normal test
// suite, gcc, with or without the sanitize preset): every file of the directories given is fed
// to the target's parse_input, as libFuzzer would. A crash, a sanitizer report or an escaping
// exception fails the run and names the file. Corpus files named valid_* must be accepted and
// bad_* refused (InputError), so a parser change that makes the seeds stale is noticed.
//   fuzz_replay_<target> DIR...   (a missing directory is skipped; at least one file is needed)
#include <algorithm>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "fuzz_target.hpp"

namespace fs = std::filesystem;

namespace {

std::string read_bytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

bool starts_with(const std::string& text, const char* prefix) { return text.rfind(prefix, 0) == 0; }

}  // namespace

int main(int argc, char** argv) {
  std::vector<fs::path> files;
  for (int a = 1; a < argc; ++a) {
    if (!fs::is_directory(argv[a])) continue;
    for (const fs::directory_entry& e : fs::directory_iterator(argv[a]))
      if (e.is_regular_file() && e.path().filename().string()[0] != '.') files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  if (files.empty()) {
    std::fprintf(stderr, "fuzz replay: no input files in the directories given\n");
    return 1;
  }
  int failures = 0, accepted = 0;
  for (const fs::path& path : files) {
    const std::string bytes = read_bytes(path);
    const std::string name = path.filename().string();
    std::printf("replay %s (%zu bytes)\n", path.string().c_str(), bytes.size());
    std::fflush(stdout);  // a crash below then still names the file
    try {
      const bool ok = dwplan::fuzz::parse_input(reinterpret_cast<const std::uint8_t*>(bytes.data()),
                                                bytes.size());
      accepted += ok ? 1 : 0;
      if (starts_with(name, "valid_") && !ok) {
        std::fprintf(stderr, "fuzz replay: %s: a valid_ seed was refused\n", path.c_str());
        ++failures;
      } else if (starts_with(name, "bad_") && ok) {
        std::fprintf(stderr, "fuzz replay: %s: a bad_ seed was accepted\n", path.c_str());
        ++failures;
      }
    } catch (const std::exception& e) {
      std::fprintf(stderr, "fuzz replay: %s: escaped exception: %s\n", path.c_str(), e.what());
      ++failures;
    }
  }
  std::printf("fuzz replay: %zu inputs, %d accepted, %d failures\n", files.size(), accepted,
              failures);
  return failures == 0 ? 0 : 1;
}
