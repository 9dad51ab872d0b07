#pragma once
// Reading and writing lcm-logger files with lcm::LogFile (never the file:// provider, which
// stamps events with wall time).
#include <tandem/time.hpp>

#include <cstdint>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace tandem {

struct LogEvent {
  int64_t eventnum;
  Utime timestamp;  // the logger's timestamp
  std::string channel;
  std::vector<uint8_t> data;
  int64_t offset = 0;  // byte offset of the event's header in the file
  // bytes the event takes in the file (header, channel, data)
  int64_t file_bytes() const { return 28 + static_cast<int64_t>(channel.size() + data.size()); }
};

// Thrown when a file has bytes but not one event (a wrong file given, not a damaged log).
struct NotALogError : std::runtime_error {
  using std::runtime_error::runtime_error;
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
  int64_t file_bytes = 0;        // size of the file (or buffer) read
  bool truncated = false;        // the file ends inside an event (a recorder stopped mid-write)
  struct Region {
    int64_t offset = 0, bytes = 0;  // where a run of skipped bytes starts, and its length
  };
  static constexpr size_t kMaxListed = 1000;
  std::vector<Region> regions;            // the first kMaxListed damaged regions, in file order
  std::vector<int64_t> repaired_offsets;  // the first kMaxListed repaired headers' offsets
  bool damaged() const { return bytes_skipped > 0 || repaired_headers > 0; }
};

// Calls fn for each event in file order, resynchronising past damaged events (see log_io.cpp).
// Streams: holds a bounded window of the file (1 MiB, or the largest event), never the whole.
// Throws std::runtime_error if unreadable, NotALogError if the file has bytes but not one event.
void read_log(const std::string& path, const std::function<void(const LogEvent&)>& fn, LogReadStats* stats = nullptr);
// The same over bytes already in memory (`origin` names them in errors).
void read_log_bytes(const std::vector<uint8_t>& buf, const std::function<void(const LogEvent&)>& fn,
                    LogReadStats* stats = nullptr, const std::string& origin = "<bytes>");
// The same through lcm::LogFile (the reference reader; slower, see log_io.cpp).
void read_log_with_lcm(const std::string& path, const std::function<void(const LogEvent&)>& fn);

// Writes the lcm-logger format (byte for byte what lcm::LogFile writes) through 256 KiB buffers:
// one write() per 256 KiB, not stdio's one per 4 KiB. To a regular file, a writer thread of this
// LogWriter writes one buffer while the caller fills the next, so the kernel's copy into the page
// cache (and freeing the pages of a file it replaces) runs beside the caller, on another core
// when there is one: a replay's output cost ~1.5 ms of its ~6 ms on its own thread. A buffer full
// while the thread is still busy (a loaded machine, where the thread may wait for a CPU) is
// written by the caller itself, at its place in the file, rather than waited for. A pipe or a
// device is written on the caller's thread. Replaces an existing file.
// One thread writes to a LogWriter; every event is in the file, in the order written, by the
// time close() (or the destructor) returns. Before that the file lags by up to two buffers
// (512 KiB, which a crash loses) and may have a gap where the thread's buffer is not yet
// written. Not for use across fork(): a child has no writer thread.
class LogWriter {
 public:
  explicit LogWriter(const std::string& path);  // throws std::runtime_error
  ~LogWriter();                                 // flushes (errors there are lost: call close())
  LogWriter(const LogWriter&) = delete;
  LogWriter& operator=(const LogWriter&) = delete;
  // throws std::runtime_error if an earlier buffer's write() failed
  void write(const std::string& channel, const uint8_t* data, size_t size, Utime timestamp);
  void write(const std::string& channel, const std::vector<uint8_t>& data, Utime timestamp) {
    write(channel, data.data(), data.size(), timestamp);
  }
  // Writes what is buffered, waits for the writer thread and closes; throws std::runtime_error if
  // a write failed.
  void close();

 private:
  struct Background;  // the writer thread and the buffer it writes
  void flush();       // hands the filled buffer to the writer thread
  std::string path_;
  int fd_ = -1;
  // a buffer not zero-filled (it is written before it is read): zeroing the two 256 KiB buffers
  // was ~2 % of a replay
  struct Buffer {
    std::unique_ptr<uint8_t[]> data;
    size_t size = 0;  // the capacity
    void grow(size_t n);
  };
  Buffer buf_;  // used_ bytes of it are filled
  size_t used_ = 0;
  int64_t eventnum_ = 0;
  uint64_t offset_ = 0;             // bytes handed on: where the next buffer goes in the file
  std::unique_ptr<Background> bg_;  // the writer thread (none for a pipe or a device)
};

}  // namespace tandem
