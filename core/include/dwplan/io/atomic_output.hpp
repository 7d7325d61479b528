#pragma once
// Output files that appear complete or not at all.
//
// Every file dwplan writes goes to a hidden temporary name in its target directory and is renamed
// into place only after it was written and flushed without error. If writing throws, or the process
// receives SIGINT/SIGTERM, the temporary is removed, so a file under its final name is always
// whole. Commands write DIR/summary.json last: its presence marks a finished run.
#include <functional>
#include <iosfwd>
#include <string>

namespace dwplan {

class OutputDirectory {
 public:
  /// Creates `path` (and its parents) if needed. Throws InputError if it cannot be created or is a
  /// file.
  explicit OutputDirectory(std::string path);

  const std::string& path() const { return path_; }

  /// Writes `name` inside the directory through `writer`, atomically (see above). Rethrows what
  /// `writer` throws after removing the temporary; throws InputError on I/O failure naming the
  /// file.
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
