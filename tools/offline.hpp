#pragma once
// In-process runs of service nodes: replay over a recorded log and simulated time. Both use the
// same node objects as the live executables, on a LoopHost.
#include "node_registry.hpp"

#include <tandem/time.hpp>

#include <tandem/log_io.hpp>

#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace tandem {

// How far a replay or simulation has got, for a progress line (reported every few thousand
// events, or every simulated second; never part of the results).
struct Progress {
  int64_t events = 0;      // events read (replay) or written (simulation) so far
  double sim_seconds = 0;  // simulated (log) seconds so far
  double fraction = 0;     // of the whole run, 0..1 (bytes of the log read, or simulated time)
};
using ProgressFn = std::function<void(const Progress&)>;

struct ReplayOptions {
  std::string in, out;
  std::string config;
  std::vector<std::string> overrides;  // "section.key=value"
  std::string nodes = "ekf,wheel_odometry";
  ProgressFn progress;  // optional
};

struct ReplaySummary {
  int64_t events_in = 0, events_passed = 0, events_replaced = 0, events_out = 0;
  double log_seconds = 0;
  LogReadStats read;            // damage the reader skipped
  int64_t time_outliers = 0;    // events whose time was far from the log's (delivered at the current time)
  int64_t clock_reanchors = 0;  // gaps in the log closed up (a run of events agreeing on a new time)
  // nodes that got nothing to work on (e.g. vision over a log without CAMERA_IMAGE): name, inputs
  std::vector<std::pair<std::string, std::vector<std::string>>> starved;
};

// Throws ConfigError (bad config) or std::runtime_error (unreadable log, unknown node).
ReplaySummary replay_log(const ReplayOptions& o);

// replay_log in its two steps: the set-up (the profile read, the nodes built: milliseconds of
// YAML) apart from the run over the log, so each can be timed (tests/bench).
class Replayer {
 public:
  explicit Replayer(ReplayOptions o);  // the set-up; throws as replay_log
  ~Replayer();
  Replayer(const Replayer&) = delete;
  Replayer& operator=(const Replayer&) = delete;
  ReplaySummary run();  // once

 private:
  struct Setup;
  ReplayOptions o_;
  std::unique_ptr<Setup> setup_;
};

struct SimOptions {
  std::string config;
  std::vector<std::string> overrides;
  std::string nodes = kCellNodes;
  double duration_s = 50;
  Utime start_utime = 1700000000000000;  // 2023-11-14, fixed so runs repeat exactly
  std::string out;                       // log path
  std::vector<std::string> exclude;      // channels not written to the log (still delivered to the nodes)
  ProgressFn progress;                   // optional
};

struct SimSummary {
  int64_t events_out = 0;       // published (and delivered) events
  int64_t events_excluded = 0;  // of those, not written to the log
};

SimSummary run_simulation(const SimOptions& o);

}  // namespace tandem
