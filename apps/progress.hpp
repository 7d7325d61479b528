#pragma once
// Progress of a long command on stderr: the stage, an overall percentage and the elapsed time,
// redrawn in place every half second while a stage runs. Shown only when stderr is a terminal
// (isatty) and the command is not --quiet, so logs and pipes stay clean.
//
// The percentage is over stages weighted by their expected cost (the library calls give no
// finer progress); within a stage, set_fraction() can move it when a loop knows how far it is.
#include <chrono>
#include <condition_variable>
#include <iosfwd>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace dwplan::cli {

class Progress {
 public:
  struct Stage {
    std::string name;
    double weight = 1;  ///< expected share of the total time (any positive scale)
  };

  /// Enabled when !quiet and stderr is a terminal; writes to std::cerr.
  Progress(std::vector<Stage> stages, bool quiet);
  /// For tests: writes to `sink` when `enabled`, regardless of the terminal; `redraw_ms` is the
  /// period of the in-place redraw (0 = none: lines only at stage boundaries).
  Progress(std::vector<Stage> stages, std::ostream& sink, bool enabled, int redraw_ms);
  ~Progress();
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  bool enabled() const { return enabled_; }
  /// Starts the named stage (one of the constructor's; InputError otherwise), ending the current
  /// one. `detail` is shown after the name.
  void begin(const std::string& name, const std::string& detail = "");
  /// Fraction in [0, 1] of the current stage done (clamped).
  void set_fraction(double fraction);
  /// Ends the current stage: one line "[ pp%] name done in s" stays on screen.
  void end();
  /// Overall percentage now, 0 … 100.
  double percent() const;
  /// Seconds since construction.
  double elapsed() const;

 private:
  std::vector<Stage> stages_;
  std::ostream* sink_;
  bool enabled_;
  int redraw_ms_;
  double total_weight_ = 0;
  std::chrono::steady_clock::time_point start_, stage_start_;
  int current_ = -1;
  double done_weight_ = 0;  // weight of the finished stages
  double fraction_ = 0;
  std::string detail_;
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  bool stop_ = false;
  std::thread redraw_;

  void draw_locked(bool final_line);
  double percent_locked() const;
};

/// Runs one stage of a command under the progress line (begin, body, end) and returns its wall
/// time in seconds, for the command's summary.
template <class F>
double run_stage(Progress& progress, const std::string& name, const std::string& detail, F&& body) {
  progress.begin(name, detail);
  const auto t0 = std::chrono::steady_clock::now();
  body();
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  progress.end();
  return seconds;
}

}  // namespace dwplan::cli
