#include "progress.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>

#include "dwplan/error.hpp"

namespace dwplan::cli {

Progress::Progress(std::vector<Stage> stages, bool quiet)
    : Progress(std::move(stages), std::cerr, !quiet && ::isatty(STDERR_FILENO) == 1, 500) {}

Progress::Progress(std::vector<Stage> stages, std::ostream& sink, bool enabled, int redraw_ms)
    : stages_(std::move(stages)),
      sink_(&sink),
      enabled_(enabled),
      redraw_ms_(redraw_ms),
      start_(std::chrono::steady_clock::now()),
      stage_start_(start_) {
  for (const Stage& s : stages_) {
    DWPLAN_REQUIRE(s.weight > 0,
                   "progress stage '" << s.name << "': weight " << s.weight << " must be > 0");
    total_weight_ += s.weight;
  }
  if (enabled_ && redraw_ms_ > 0) {
    redraw_ = std::thread([this] {
      std::unique_lock<std::mutex> lock(mutex_);
      while (!stop_) {
        wake_.wait_for(lock, std::chrono::milliseconds(redraw_ms_));
        if (!stop_ && current_ >= 0) draw_locked(false);
      }
    });
  }
}

Progress::~Progress() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  if (redraw_.joinable()) redraw_.join();
  std::lock_guard<std::mutex> lock(mutex_);
  if (enabled_ && current_ >= 0) {  // a stage was interrupted (exception): end its line
    *sink_ << "\n";
    sink_->flush();
  }
}

double Progress::elapsed() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

double Progress::percent_locked() const {
  if (total_weight_ <= 0) return 100;
  double w = done_weight_;
  if (current_ >= 0) w += fraction_ * stages_[current_].weight;
  return std::clamp(100 * w / total_weight_, 0.0, 100.0);
}

double Progress::percent() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return percent_locked();
}

void Progress::draw_locked(bool final_line) {
  if (!enabled_ || current_ < 0) return;
  const double stage_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - stage_start_).count();
  char line[512];
  if (final_line) {
    std::snprintf(line, sizeof line, "\r\x1b[2K[%3.0f%%] %s done in %.1f s (elapsed %.1f s)\n",
                  percent_locked(), stages_[current_].name.c_str(), stage_s, elapsed());
  } else {
    std::snprintf(line, sizeof line, "\r\x1b[2K[%3.0f%%] %s%s%s ... %.1f s (elapsed %.1f s)",
                  percent_locked(), stages_[current_].name.c_str(), detail_.empty() ? "" : ": ",
                  detail_.c_str(), stage_s, elapsed());
  }
  *sink_ << line;
  sink_->flush();
}

void Progress::begin(const std::string& name, const std::string& detail) {
  const auto it =
      std::find_if(stages_.begin(), stages_.end(), [&](const Stage& s) { return s.name == name; });
  DWPLAN_REQUIRE(it != stages_.end(), "progress: unknown stage '" << name << "'");
  if (current_ >= 0) end();
  std::lock_guard<std::mutex> lock(mutex_);
  current_ = static_cast<int>(it - stages_.begin());
  fraction_ = 0;
  detail_ = detail;
  stage_start_ = std::chrono::steady_clock::now();
  draw_locked(false);
}

void Progress::set_fraction(double fraction) {
  std::lock_guard<std::mutex> lock(mutex_);
  fraction_ = std::clamp(std::isnan(fraction) ? 0.0 : fraction, 0.0, 1.0);
}

void Progress::end() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (current_ < 0) return;
  fraction_ = 1;
  draw_locked(true);
  done_weight_ += stages_[current_].weight;
  fraction_ = 0;
  current_ = -1;
}

}  // namespace dwplan::cli
