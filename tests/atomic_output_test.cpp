// write_file_atomically (dwplan/io/atomic_output.hpp, issue 16): large files through its own
// buffer, the previous file kept when a write fails, stale temporaries of dead processes removed
// and those of live ones kept, and errors naming the file; the fault-injection hook (full disk,
// SIGKILL, SIGINT at a numbered operation) in a fresh process, since the hook reads the
// environment once per process: this executable re-runs itself with
// --gtest_filter=AtomicOutputChild.* (tests/fault_injection_test.sh does the same on the tool).
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <cstdlib>

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "dwplan/error.hpp"
#include "dwplan/io/atomic_output.hpp"

namespace fs = std::filesystem;

namespace {

fs::path fresh_dir(const std::string& name) {
  const fs::path dir = fs::path(DWPLAN_BINARY_DIR) / "atomic_output_test_work" / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

std::string read_all(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

void write_raw(const fs::path& path, const std::string& content) {
  std::ofstream(path, std::ios::binary) << content;
}

// A PID that no longer runs: a child that has exited and been reaped.
long dead_pid() {
  const pid_t child = fork();
  if (child == 0) _exit(0);
  int status = 0;
  waitpid(child, &status, 0);
  return static_cast<long>(child);
}

TEST(AtomicOutput, LargeFileRoundTripsThroughTheBuffer) {
  const fs::path dir = fresh_dir("large");
  std::string content(5 * 64 * 1024 + 123, '\0');  // several buffers and a partial one
  for (std::size_t i = 0; i < content.size(); ++i) content[i] = static_cast<char>(i * 31 % 251);
  dwplan::write_file_atomically((dir / "big.bin").string(), [&](std::ostream& out) {
    out.write(content.data(), content.size());
  });
  EXPECT_EQ(read_all(dir / "big.bin"), content);
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 1);
}

TEST(AtomicOutput, FailingWriterKeepsThePreviousFile) {
  const fs::path dir = fresh_dir("previous");
  dwplan::write_file_atomically((dir / "f.txt").string(),
                                [](std::ostream& out) { out << "old\n"; });
  EXPECT_THROW(dwplan::write_file_atomically((dir / "f.txt").string(),
                                             [](std::ostream& out) {
                                               out << std::string(200000, 'x');
                                               throw std::runtime_error("writer failed midway");
                                             }),
               std::runtime_error);
  EXPECT_EQ(read_all(dir / "f.txt"), "old\n");
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 1);
}

TEST(AtomicOutput, MissingDirectoryIsAnErrorNamingTheFile) {
  const fs::path dir = fresh_dir("missing");
  const std::string path = (dir / "no_such_dir" / "f.txt").string();
  try {
    dwplan::write_file_atomically(path, [](std::ostream& out) { out << "x"; });
    FAIL() << "no error";
  } catch (const dwplan::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no_such_dir"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(path));
}

TEST(AtomicOutput, StaleTemporariesOfDeadProcessesAreRemoved) {
  const fs::path dir = fresh_dir("stale");
  const fs::path stale = dir / (".f.txt.tmp." + std::to_string(dead_pid()));
  const fs::path live = dir / (".f.txt.tmp." + std::to_string(static_cast<long>(getppid())));
  const fs::path other = dir / (".g.txt.tmp." + std::to_string(dead_pid()));
  const fs::path not_ours = dir / ".f.txt.tmp.notapid";
  for (const fs::path& p : {stale, live, other, not_ours}) write_raw(p, "partial");
  dwplan::OutputDirectory out(dir.string());
  out.write_text("f.txt", "new\n");
  EXPECT_EQ(read_all(dir / "f.txt"), "new\n");
  EXPECT_FALSE(fs::exists(stale)) << "a dead process's temporary of f.txt stays";
  EXPECT_TRUE(fs::exists(live)) << "a running process's temporary was removed";
  EXPECT_TRUE(fs::exists(other)) << "only temporaries of the file written are touched";
  EXPECT_TRUE(fs::exists(not_ours));
}

// --- The hook, in a child process ------------------------------------------------------------

constexpr std::size_t kHookFileSize = 200 * 1024;  // 4 buffers: operations 1-4 write, 5 fsync

// Run only as the child of InjectedFaults (DWPLAN_TEST_HOOK_DIR set): one write of f.bin under the
// hook the parent put in the environment.
TEST(AtomicOutputChild, WriteUnderTheHook) {
  const char* dir = std::getenv("DWPLAN_TEST_HOOK_DIR");
  if (dir == nullptr) GTEST_SKIP() << "run by AtomicOutput.InjectedFaults*";
  dwplan::install_interrupt_cleanup();
  const std::string path = std::string(dir) + "/f.bin";
  try {
    dwplan::write_file_atomically(
        path, [](std::ostream& out) { out << std::string(kHookFileSize, 'n'); });
    FAIL() << "the injected failure did not fail the write";
  } catch (const dwplan::InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(path), std::string::npos) << what;
    EXPECT_NE(what.find("No space left on device"), std::string::npos) << what;
  }
}

// Runs the child test with `variable=value`; returns its wait status.
int run_child(const fs::path& dir, const char* variable, const char* value) {
  const pid_t child = fork();
  if (child == 0) {
    setenv("DWPLAN_TEST_HOOK_DIR", dir.c_str(), 1);
    setenv(variable, value, 1);
    execl("/proc/self/exe", "atomic_output_tests", "--gtest_filter=AtomicOutputChild.*",
          static_cast<char*>(nullptr));
    _exit(127);
  }
  int status = 0;
  waitpid(child, &status, 0);
  return status;
}

std::size_t temporaries(const fs::path& dir) {
  std::size_t n = 0;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().filename().string().rfind(".f.bin.tmp.", 0) == 0) ++n;
  return n;
}

TEST(AtomicOutput, InjectedFaultsKeepThePreviousFile) {
  const fs::path dir = fresh_dir("hook");
  const std::string old(1000, 'o');
  dwplan::write_file_atomically((dir / "f.bin").string(), [&](std::ostream& out) { out << old; });
  // A full disk at the 2nd write, at the fsync (5), at the rename (6): exit 0 (the child checked
  // the message), the previous file, no temporary.
  for (const char* n : {"2", "5", "6"}) {
    SCOPED_TRACE(n);
    const int status = run_child(dir, "DWPLAN_FAULT_WRITE", n);
    ASSERT_TRUE(WIFEXITED(status));
    EXPECT_EQ(WEXITSTATUS(status), 0);
    EXPECT_EQ(read_all(dir / "f.bin"), old);
    EXPECT_EQ(temporaries(dir), 0u);
  }
  // SIGINT at the 3rd write: the handler removes the temporary and exits with 130.
  int status = run_child(dir, "DWPLAN_FAULT_KILL", "3:INT");
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 128 + SIGINT);
  EXPECT_EQ(read_all(dir / "f.bin"), old);
  EXPECT_EQ(temporaries(dir), 0u);
  // SIGKILL at the 3rd write: the previous file, a stale temporary that the next write removes.
  status = run_child(dir, "DWPLAN_FAULT_KILL", "3");
  ASSERT_TRUE(WIFSIGNALED(status));
  EXPECT_EQ(WTERMSIG(status), SIGKILL);
  EXPECT_EQ(read_all(dir / "f.bin"), old);
  EXPECT_EQ(temporaries(dir), 1u);
  dwplan::write_file_atomically((dir / "f.bin").string(), [](std::ostream& out) { out << "new"; });
  EXPECT_EQ(read_all(dir / "f.bin"), "new");
  EXPECT_EQ(temporaries(dir), 0u);
}

}  // namespace
