#pragma once
// A progress line on stderr for long replay and simulation runs: only when stderr is a terminal,
// only after the first ~2 s of wall time (TANDEM_PROGRESS_AFTER=S changes that, e.g. for tests),
// at most 4 updates a second, erased when the run ends. Wall time is read here, in the tool,
// never in the run itself: the results do not depend on it.
#include "offline.hpp"

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>

namespace tandem {

class ProgressLine {
 public:
  explicit ProgressLine(std::string what) : what_(std::move(what)), enabled_(isatty(STDERR_FILENO) == 1) {
    if (const char* s = std::getenv("TANDEM_PROGRESS_AFTER")) after_s_ = std::atof(s);
  }
  ~ProgressLine() { finish(); }
  ProgressLine(const ProgressLine&) = delete;
  ProgressLine& operator=(const ProgressLine&) = delete;

  void operator()(const Progress& p) {
    if (!enabled_) return;
    const double wall = seconds_since(t0_);
    if (wall < after_s_ || (shown_ && wall - last_ < 0.25)) return;
    last_ = wall;
    shown_ = true;
    const double eta = p.fraction > 0 ? wall * (1 - p.fraction) / p.fraction : 0;
    std::fprintf(stderr,
                 "\r%s: %lld events, %.1f s simulated, %.0f events/s (%.0fx real time), %3.0f%%, ETA %.0f s\033[K",
                 what_.c_str(), static_cast<long long>(p.events), p.sim_seconds,
                 wall > 0 ? static_cast<double>(p.events) / wall : 0, wall > 0 ? p.sim_seconds / wall : 0,
                 100 * p.fraction, eta);
    std::fflush(stderr);
  }
  // erases the line (so the tool's own summary starts on a clean line)
  void finish() {
    if (!shown_) return;
    std::fprintf(stderr, "\r\033[K");
    std::fflush(stderr);
    shown_ = false;
  }

 private:
  using Clock = std::chrono::steady_clock;
  static double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }
  std::string what_;
  bool enabled_;
  double after_s_ = 2.0;
  Clock::time_point t0_ = Clock::now();
  double last_ = 0;
  bool shown_ = false;
};

}  // namespace tandem
