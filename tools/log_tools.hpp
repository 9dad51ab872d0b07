#pragma once
// tandem info (what a log holds, like `rosbag info`) and tandem export (one channel as CSV, every
// field of its type). Both stream the log (common/log_io) and know the types from their .lcm
// definitions (common/lcm_schema), so a field added to a type appears without a change here.
#include <tandem/log_io.hpp>
#include <tandem/time.hpp>

#include <cstdint>
#include <ostream>
#include <string>
#include <vector>

namespace tandem {

struct ChannelInfo {
  std::string channel;
  std::string type;  // lcmtype name, "unknown (fingerprint 0x…)", or "mixed: a, b"
  int64_t count = 0;
  int64_t bytes = 0;  // bytes its events take in the file
  Utime first = 0, last = 0;
  double rate_hz = 0;           // (count - 1) over the span of its timestamps
  double gap_threshold_s = 0;   // an interval longer than this is a gap
  double largest_gap_s = 0;     // the longest interval between two consecutive events
  double largest_gap_at_s = 0;  // s after the log's start, where that interval ended
  int64_t gaps = 0;             // intervals longer than gap_threshold_s
};

struct LogInfo {
  std::string path;
  int64_t events = 0;
  Utime start = 0, end = 0;           // the logger's timestamps: earliest and latest
  std::vector<ChannelInfo> channels;  // by name
  LogReadStats read;
};

// gap_s > 0: every channel's gap threshold; else 5x the channel's median interval (of those > 0).
// Throws NotALogError (not a log) or std::runtime_error (unreadable).
LogInfo log_info(const std::string& path, double gap_s = 0);
std::string to_text(const LogInfo& info);

// Writes `channel` of the log as CSV: a header row, then per message the logger's timestamp
// (log_timestamp, µs) and every field of its type (lcm_schema::columns). Returns the rows
// written. Throws std::runtime_error if the channel has no message of a known type; messages that
// do not decode as the channel's type are skipped and counted in *skipped.
struct ExportSummary {
  int64_t rows = 0, skipped = 0;
  std::string type;
  LogReadStats read;
};
ExportSummary export_csv(const std::string& path, const std::string& channel, std::ostream& out);

// A CSV cell: quoted if it holds a comma, a quote or a line break.
std::string csv_cell(const std::string& s);

}  // namespace tandem
