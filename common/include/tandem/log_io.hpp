#pragma once
// Reading and writing lcm-logger files with lcm::LogFile (never the file:// provider, which
// stamps events with wall time).
#include <tandem/time.hpp>

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace lcm {
class LogFile;
}

namespace tandem {

struct LogEvent {
  int64_t eventnum;
  Utime timestamp;  // the logger's timestamp
  std::string channel;
  std::vector<uint8_t> data;
};

// Every tandem message starts with its 8-byte type hash, then `int64 utime` big-endian.
// Returns false if the message is too short to hold one.
bool message_utime(const std::vector<uint8_t>& data, Utime* out);

// What reading a log found: events delivered and the damage skipped on the way.
struct LogReadStats {
  int64_t events = 0;
  int64_t bytes_skipped = 0;     // bytes that were not part of a plausible event
  int64_t damaged_regions = 0;   // runs of such bytes (each a damaged event, or garbage)
  int64_t repaired_headers = 0;  // events read although their magic word had one damaged byte
  bool damaged() const { return bytes_skipped > 0 || repaired_headers > 0; }
};

// Calls fn for each event in file order, resynchronising past damaged events (see log_io.cpp).
// Throws std::runtime_error if unreadable, or if the file has bytes but not one event.
void read_log(const std::string& path, const std::function<void(const LogEvent&)>& fn, LogReadStats* stats = nullptr);
// The same over bytes already in memory (`origin` names them in errors).
void read_log_bytes(const std::vector<uint8_t>& buf, const std::function<void(const LogEvent&)>& fn,
                    LogReadStats* stats = nullptr, const std::string& origin = "<bytes>");
// The same through lcm::LogFile (the reference reader; slower, see log_io.cpp).
void read_log_with_lcm(const std::string& path, const std::function<void(const LogEvent&)>& fn);

class LogWriter {
 public:
  explicit LogWriter(const std::string& path);  // throws std::runtime_error
  ~LogWriter();
  void write(const std::string& channel, const std::vector<uint8_t>& data, Utime timestamp);

 private:
  std::unique_ptr<lcm::LogFile> file_;
  int64_t eventnum_ = 0;
};

}  // namespace tandem
