#pragma once
// Output files that appear complete or not at all.
//
// Every file dwplan writes goes to a hidden temporary DIR/.NAME.tmp.PID in its target directory,
// is flushed and fsync'ed, and is renamed into place only after all of that succeeded. If writing
// throws or fails (a full disk: the message names the file and the system's reason), the temporary
// is removed and the previous file under the final name, if any, is left as it was. If the process
// receives SIGINT/SIGTERM (install_interrupt_cleanup), the temporaries in progress are removed and
// it exits at once with 128+signal. A SIGKILL cannot be caught: it may leave a hidden temporary
// behind, but never a partial file under a final name; the next write of the same NAME into that
// directory removes such stale temporaries (those whose PID no longer runs). Commands write
// DIR/summary.json last: its presence marks a finished run.
//
// Fault injection (a test hook, read once from the environment; tests/fault_injection_*.cmake):
// the output operations of a process are numbered 1, 2, … in the order they happen — each write(2)
// of a file's buffer (at most 64 KiB), each fsync(2) of a finished temporary, each rename(2) into
// place.
//   DWPLAN_FAULT_WRITE=n  operation n fails as a full disk would (ENOSPC for a write or an fsync,
//                         the rename is not done), so the error path runs for real;
//   DWPLAN_FAULT_KILL=n   the process raises SIGKILL just before operation n ("n:INT", "n:TERM":
//                         SIGINT, SIGTERM instead, which install_interrupt_cleanup handles);
//   DWPLAN_FAULT_LOG=1    every operation is listed on stderr as
//                         "dwplan: output operation N: write|fsync|rename PATH", so a test knows
//                         how many there are.
#include <functional>
#include <iosfwd>
#include <string>

namespace dwplan {

/// Writes the file `path` atomically (see above) through `writer`: its directory must exist.
/// Rethrows what `writer` throws after removing the temporary; throws InputError on an I/O
/// failure, naming `path` and the reason.
void write_file_atomically(const std::string& path,
                           const std::function<void(std::ostream&)>& writer);

class OutputDirectory {
 public:
  /// Creates `path` (and its parents) if needed. Throws InputError if it cannot be created or is a
  /// file.
  explicit OutputDirectory(std::string path);

  const std::string& path() const { return path_; }

  /// Writes `name` inside the directory through `writer`, atomically (write_file_atomically).
  void write(const std::string& name, const std::function<void(std::ostream&)>& writer) const;

  /// Convenience: writes `content` as the whole file.
  void write_text(const std::string& name, const std::string& content) const;

 private:
  std::string path_;
};

/// Installs SIGINT/SIGTERM handlers that remove in-progress temporaries and exit with 128+signal.
/// Idempotent; the command-line tool calls it at start-up.
void install_interrupt_cleanup();

}  // namespace dwplan
