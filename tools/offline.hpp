#pragma once
// In-process runs of service nodes: replay over a recorded log and simulated time. Both use the
// same node objects as the live executables, on a LoopHost.
#include "node_registry.hpp"

#include <tandem/time.hpp>

#include <tandem/log_io.hpp>

#include <string>
#include <vector>

namespace tandem {

struct ReplayOptions {
  std::string in, out;
  std::string config;
  std::vector<std::string> overrides;  // "section.key=value"
  std::string nodes = "ekf,wheel_odometry";
};

struct ReplaySummary {
  int64_t events_in = 0, events_passed = 0, events_replaced = 0, events_out = 0;
  double log_seconds = 0;
  LogReadStats read;            // damage the reader skipped
  int64_t time_outliers = 0;    // events whose time was far from the log's (delivered at the current time)
  int64_t clock_reanchors = 0;  // gaps in the log closed up (a run of events agreeing on a new time)
};

// Throws ConfigError (bad config) or std::runtime_error (unreadable log, unknown node).
ReplaySummary replay_log(const ReplayOptions& o);

struct SimOptions {
  std::string config;
  std::vector<std::string> overrides;
  std::string nodes = kCellNodes;
  double duration_s = 50;
  Utime start_utime = 1700000000000000;  // 2023-11-14, fixed so runs repeat exactly
  std::string out;                       // log path
};

struct SimSummary {
  int64_t events_out = 0;
};

SimSummary run_simulation(const SimOptions& o);

}  // namespace tandem
