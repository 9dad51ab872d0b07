#include "tandem/log_io.hpp"

#include <lcm/lcm-cpp.hpp>

#include <endian.h>
#include <fcntl.h>
#include <sched.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <cstring>
#include <mutex>
#include <stdexcept>
#include <system_error>
#include <thread>

namespace tandem {

bool message_utime(const std::vector<uint8_t>& data, Utime* out) {
  if (data.size() < 16) return false;
  uint64_t v;
  std::memcpy(&v, data.data() + 8, 8);
  *out = static_cast<Utime>(be64toh(v));
  return true;
}

namespace {
uint64_t be64(const uint8_t* p) {
  uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v = (v << 8) | p[i];
  return v;
}
uint32_t be32(const uint8_t* p) {
  return (uint32_t(p[0]) << 24) | (uint32_t(p[1]) << 16) | (uint32_t(p[2]) << 8) | p[3];
}
constexpr uint32_t kMagic = 0xEDA1DA01u;
constexpr size_t kHeader = 4 + 8 + 8 + 4 + 4;
// 256 KiB: the 1 MiB buffer was zero-filled and page-faulted anew by every writer (perf: ~5 % of
// a replay); much smaller writes cost the kernel more per byte (64 KiB: ~15 % slower)
constexpr size_t kWriteBuffer = size_t(256) << 10;
}  // namespace

// The lcm-logger format (what lcm::LogFile reads): per event a big-endian header
// [magic 0xEDA1DA01, int64 eventnum, int64 timestamp, int32 channel length, int32 data length],
// then the channel and the data. LCM 1.3.1's reader seeks back after every magic word, one
// lseek syscall per event, which caps replay near 1000x real time; this reads the file in large
// chunks through a bounded window (a 500 MB log costs the window, not 500 MB) and parses them in
// memory; after damage it scans on for the next magic word (LCM 1.3.1 gives up)
// (tests/test_log_io.cpp checks both give the same events).
namespace {

// Random access to the bytes of a log, as the parser below walks it: forward, with a look at
// the 4 bytes after a candidate event.
class ByteSource {
 public:
  virtual ~ByteSource() = default;
  size_t size() const { return size_; }
  // [off, off + len), off + len <= size(); valid until the next call
  virtual const uint8_t* at(size_t off, size_t len) = 0;
  // copies [off, off + len) to out without moving the window
  virtual void peek(size_t off, size_t len, uint8_t* out) = 0;

 protected:
  size_t size_ = 0;
};

class MemorySource : public ByteSource {
 public:
  explicit MemorySource(const std::vector<uint8_t>& b) : b_(b) { size_ = b.size(); }
  const uint8_t* at(size_t off, size_t) override { return b_.data() + off; }
  void peek(size_t off, size_t len, uint8_t* out) override { std::memcpy(out, b_.data() + off, len); }

 private:
  const std::vector<uint8_t>& b_;
};

// A file through one window: kWindow bytes, or the largest event asked for.
class FileSource : public ByteSource {
 public:
  static constexpr size_t kWindow = size_t(1) << 20;
  explicit FileSource(const std::string& path) : path_(path) {
    fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    struct stat st {};
    if (fd_ < 0 || ::fstat(fd_, &st) != 0 || !S_ISREG(st.st_mode)) {
      if (fd_ >= 0) ::close(fd_);
      throw std::runtime_error("cannot read log '" + path + "'");
    }
    size_ = static_cast<size_t>(st.st_size);
  }
  ~FileSource() override { ::close(fd_); }
  FileSource(const FileSource&) = delete;
  FileSource& operator=(const FileSource&) = delete;

  const uint8_t* at(size_t off, size_t len) override {
    if (off >= base_ && off + len <= base_ + len_) return buf_.get() + (off - base_);
    const size_t want = std::min(std::max(len, kWindow), size_ - off);
    size_t keep = 0;  // the part already in the window moves to its front
    if (off >= base_ && off < base_ + len_) keep = base_ + len_ - off;
    if (capacity_ < want) {  // grown (not zero-filled: the read fills it), what is kept moved along
      std::unique_ptr<uint8_t[]> grown(new uint8_t[want]);
      if (keep) std::memcpy(grown.get(), buf_.get() + (off - base_), keep);
      buf_ = std::move(grown);
      capacity_ = want;
    } else if (keep) {
      std::memmove(buf_.get(), buf_.get() + (off - base_), keep);
    }
    read_exact(off + keep, want - keep, buf_.get() + keep);
    base_ = off;
    len_ = want;
    return buf_.get();
  }
  void peek(size_t off, size_t len, uint8_t* out) override {
    if (off >= base_ && off + len <= base_ + len_)
      std::memcpy(out, buf_.get() + (off - base_), len);
    else
      read_exact(off, len, out);
  }

 private:
  void read_exact(size_t off, size_t len, uint8_t* out) {
    while (len > 0) {
      const ssize_t n = ::pread(fd_, out, len, static_cast<off_t>(off));
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) throw std::runtime_error("cannot read log '" + path_ + "' at byte " + std::to_string(off));
      out += n;
      off += static_cast<size_t>(n);
      len -= static_cast<size_t>(n);
    }
  }
  std::string path_;
  int fd_ = -1;
  std::unique_ptr<uint8_t[]> buf_;
  size_t capacity_ = 0, base_ = 0, len_ = 0;
};

void parse_log(ByteSource& src, const std::function<void(const LogEvent&)>& fn, LogReadStats* stats,
               const std::string& path) {
  const size_t size = src.size();
  LogEvent ev;
  size_t pos = 0;
  LogReadStats st;
  st.file_bytes = static_cast<int64_t>(size);
  bool in_damage = false;
  auto damage = [&](size_t n) {  // n bytes at pos are not part of an event
    st.bytes_skipped += static_cast<int64_t>(n);
    if (!in_damage) {
      ++st.damaged_regions;
      if (st.regions.size() < LogReadStats::kMaxListed) st.regions.push_back({static_cast<int64_t>(pos), 0});
    }
    if (st.damaged_regions <= static_cast<int64_t>(LogReadStats::kMaxListed))
      st.regions.back().bytes += static_cast<int64_t>(n);
    in_damage = true;
  };
  auto skip = [&] {  // resynchronise: one byte on
    damage(1);
    ++pos;
  };
  // the magic word with at most one damaged byte (where an event is expected: right after a
  // good one, or as the word that must follow one)
  auto near_magic = [&](const uint8_t* p) {
    int same = 0;
    for (int i = 0; i < 4; ++i) same += p[i] == static_cast<uint8_t>(kMagic >> (24 - 8 * i));
    return same >= 3;
  };
  bool expected = true;  // pos is where the previous good event ended (or the file's start)
  while (pos + kHeader <= size) {
    const uint8_t* h = src.at(pos, kHeader);
    if (be32(h) != kMagic && !(expected && near_magic(h))) {
      expected = false;
      skip();
      continue;
    }
    const int32_t chlen = static_cast<int32_t>(be32(h + 20)), datalen = static_cast<int32_t>(be32(h + 24));
    // A damaged event (lengths out of range, running past the file, or not followed by the next
    // event: e.g. a recorder killed mid-write, then appended to) is skipped by scanning on for
    // the next magic word, where lcm::LogFile would end the log.
    const size_t end =
        pos + kHeader + static_cast<size_t>(std::max(chlen, 0)) + static_cast<size_t>(std::max(datalen, 0));
    bool plausible = chlen > 0 && chlen < 1000 && datalen >= 0 && end <= size;
    if (plausible) {
      h = src.at(pos, kHeader + static_cast<size_t>(chlen));
      for (int32_t i = 0; plausible && i < chlen; ++i) plausible = h[kHeader + i] >= 0x20 && h[kHeader + i] < 0x7f;
    }
    if (plausible && end + 4 <= size) {
      uint8_t next[4];
      src.peek(end, 4, next);
      plausible = near_magic(next);
    }
    if (!plausible) {
      expected = false;
      skip();
      continue;
    }
    h = src.at(pos, end - pos);
    in_damage = false;
    expected = true;
    if (be32(h) != kMagic) {
      ++st.repaired_headers;
      if (st.repaired_offsets.size() < LogReadStats::kMaxListed)
        st.repaired_offsets.push_back(static_cast<int64_t>(pos));
    }
    ev.eventnum = static_cast<int64_t>(be64(h + 4));
    ev.timestamp = static_cast<int64_t>(be64(h + 12));
    ev.offset = static_cast<int64_t>(pos);
    ev.channel.assign(reinterpret_cast<const char*>(h + kHeader), chlen);
    ev.data.assign(h + kHeader + chlen, h + kHeader + chlen + datalen);
    pos = end;
    ++st.events;
    fn(ev);
  }
  if (pos < size) {  // a tail too short for a header: a recorder stopped mid-write
    damage(size - pos);
    st.truncated = true;
  } else if (in_damage) {
    st.truncated = true;  // the file ends in skipped bytes: its last event was cut off
  }
  if (stats) *stats = st;
  // bytes but not one event: not a log (a wrong file given), which must not read as an empty run
  if (st.events == 0 && size > 0)
    throw NotALogError("'" + path + "' is not an lcm-logger log (no event in " + std::to_string(size) + " bytes)");
}

}  // namespace

void read_log(const std::string& path, const std::function<void(const LogEvent&)>& fn, LogReadStats* stats) {
  FileSource src(path);
  parse_log(src, fn, stats, path);
}

void read_log_bytes(const std::vector<uint8_t>& buf, const std::function<void(const LogEvent&)>& fn,
                    LogReadStats* stats, const std::string& path) {
  MemorySource src(buf);
  parse_log(src, fn, stats, path);
}

void read_log_with_lcm(const std::string& path, const std::function<void(const LogEvent&)>& fn) {
  lcm::LogFile log(path, "r");
  if (!log.good()) throw std::runtime_error("cannot read log '" + path + "'");
  LogEvent ev;
  while (const lcm::LogEvent* e = log.readNextEvent()) {
    ev.eventnum = e->eventnum;
    ev.timestamp = e->timestamp;
    ev.channel = e->channel;
    const auto* p = static_cast<const uint8_t*>(e->data);
    ev.data.assign(p, p + e->datalen);
    fn(ev);
  }
}

namespace {

// Gives the CPU to another runnable thread, if there is one (on a loaded machine a pure spin
// would hold it from the thread that is to hand over); with none, returns at once.
void spin_pause() { std::this_thread::yield(); }

// A spin for the other side longer than this costs more CPU than a wake (below) costs time.
constexpr auto kSpin = std::chrono::microseconds(1000);

// Waits until ready() holds: spins up to `spin`, then parks on cv (parked tells the other side to
// notify). Waking a parked thread costs the thread that wakes it ~20 us on a VM (an IPI through
// the hypervisor): a replay hands over a buffer every ~0.2 ms, and notifying each one cost it as
// much as the write it moved away.
template <class Ready>
void spin_then_park(std::mutex& m, std::condition_variable& cv, std::atomic<bool>& parked,
                    std::chrono::steady_clock::duration spin, Ready ready) {
  using Clock = std::chrono::steady_clock;
  const auto until = Clock::now() + spin;
  while (!ready()) {
    if (Clock::now() >= until) {
      std::unique_lock<std::mutex> lock(m);
      parked.store(true);
      cv.wait(lock, ready);
      parked.store(false);
      return;
    }
    spin_pause();
  }
}

// Spinning only helps when the other side runs on another CPU at the same time.
bool several_cpus() {
  cpu_set_t set;
  CPU_ZERO(&set);
  return ::sched_getaffinity(0, sizeof set, &set) == 0 ? CPU_COUNT(&set) > 1 : std::thread::hardware_concurrency() > 1;
}

// Wakes the other side if it parked. The flag is set before parked is read (both seq_cst): either
// the parked side sees the flag before it sleeps, or this side sees it parked and notifies under
// the mutex, after it has entered its wait.
void wake(std::mutex& m, std::condition_variable& cv, const std::atomic<bool>& parked) {
  if (parked.load()) {
    std::lock_guard<std::mutex> lock(m);
    cv.notify_all();
  }
}

// Writes n bytes at `off` (pwrite: the caller and the writer thread may each write a buffer at
// once, each at its own place in the file), or where the file stands if off < 0 (a pipe or a
// device, which has no places). Returns "" or why it failed.
std::string write_at(int fd, const uint8_t* p, size_t n, int64_t off, const std::string& path) {
  for (size_t done = 0; done < n;) {
    const ssize_t w = off < 0 ? ::write(fd, p + done, n - done)
                              : ::pwrite(fd, p + done, n - done, static_cast<off_t>(off + static_cast<int64_t>(done)));
    const int e = w < 0 ? errno : ENOSPC;  // write() returning 0: no room
    if (w < 0 && e == EINTR) continue;
    if (w <= 0) return "writing log '" + path + "' failed: " + std::generic_category().message(e);
    done += static_cast<size_t>(w);
  }
  return {};
}

}  // namespace

// The writer thread: closes the replaced file (the last reference to it: freeing its pages
// happens here), then writes each buffer handed to it, in order.
struct LogWriter::Background {
  std::mutex m;
  std::condition_variable cv;
  Buffer buf;  // the buffer being written (swapped with the caller's)
  size_t used = 0;
  int64_t off = 0;                // where in the file they go
  std::atomic<bool> busy{false};  // buf holds `used` bytes still to write
  std::atomic<bool> stop{false};
  std::atomic<bool> writer_parked{false};
  int fd = -1, replaced_fd = -1;
  std::string path, error;  // error: the first failure, for the caller to throw (under m)
  std::thread thread;

  void run() {
    if (replaced_fd >= 0) ::close(replaced_fd);
    using Clock = std::chrono::steady_clock;
    // The thread spins for the next buffer only while buffers come steadily faster than kSpin
    // apart (a replay: every ~0.2 ms). A writer whose buffers come in bursts or every few ms
    // (the simulated cell logging 300 kB images, two hand-overs a frame) parks at once: a spin
    // would take the renderer's second core, for a wake that costs its caller ~1 %.
    const bool may_spin = several_cpus();
    Clock::time_point last{};
    Clock::duration mean{};  // running mean of the time between hand-overs
    for (;;) {
      const bool steady = mean > Clock::duration::zero() && mean < kSpin / 2;
      spin_then_park(m, cv, writer_parked, may_spin && steady ? kSpin : Clock::duration::zero(),
                     [&] { return busy.load() || stop.load(); });
      if (!busy.load()) return;  // stopped, nothing left
      const auto now = Clock::now();
      if (last != Clock::time_point{})
        mean = mean == Clock::duration::zero() ? now - last : (3 * mean + (now - last)) / 4;
      last = now;
      std::string err = write_at(fd, buf.data.get(), used, off, path);
      if (!err.empty()) {
        std::lock_guard<std::mutex> lock(m);
        if (error.empty()) error = std::move(err);
      }
      busy.store(false);
    }
  }
};

void LogWriter::Buffer::grow(size_t n) {
  if (n <= size) return;
  data.reset(new uint8_t[n]);  // default-initialised: not zeroed
  size = n;
}

LogWriter::LogWriter(const std::string& path) : path_(path) {
  // An old file is removed, not truncated: ext4 flushes a file truncated to 0 and rewritten
  // (auto_da_alloc) when it is closed, which made every replay wait for the disk. It is held
  // open across the unlink, so the writer thread's close of it frees its pages, not this one.
  struct stat st {};
  int replaced = -1;
  if (::lstat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode)) {
    replaced = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    ::unlink(path.c_str());
  }
  fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd_ < 0) {
    if (replaced >= 0) ::close(replaced);
    throw std::runtime_error("cannot write log '" + path + "'");
  }
  // a regular file gets the writer thread; a pipe or a device (no places to pwrite at) is written
  // on the caller's thread, in order
  const bool regular = ::fstat(fd_, &st) == 0 && S_ISREG(st.st_mode);
  try {
    buf_.grow(kWriteBuffer);
    if (!regular) {
      if (replaced >= 0) ::close(replaced);
      return;
    }
    bg_ = std::make_unique<Background>();
    bg_->fd = fd_;
    bg_->replaced_fd = replaced;
    bg_->path = path;
    bg_->thread = std::thread([b = bg_.get()] { b->run(); });
  } catch (const std::exception& e) {  // no memory, no thread: nothing left open
    ::close(fd_);
    if (replaced >= 0) ::close(replaced);
    throw std::runtime_error("cannot write log '" + path + "': " + e.what());
  }
}

LogWriter::~LogWriter() {
  try {
    close();
  } catch (const std::exception&) {  // close() first to see it
  }
}

void LogWriter::write(const std::string& channel, const uint8_t* data, size_t size, Utime timestamp) {
  if (fd_ < 0) throw std::runtime_error("log '" + path_ + "' written after close");
  const size_t n = kHeader + channel.size() + size;
  if (used_ + n > buf_.size) {
    flush();
    buf_.grow(n);  // an event larger than the buffer
  }
  // the header straight into the buffer, big-endian, one store per field
  uint8_t* p = buf_.data.get() + used_;
  const uint32_t magic = htobe32(kMagic), chlen = htobe32(static_cast<uint32_t>(channel.size())),
                 datalen = htobe32(static_cast<uint32_t>(size));
  const uint64_t num = htobe64(static_cast<uint64_t>(eventnum_++)), stamp = htobe64(static_cast<uint64_t>(timestamp));
  std::memcpy(p, &magic, 4);
  std::memcpy(p + 4, &num, 8);
  std::memcpy(p + 12, &stamp, 8);
  std::memcpy(p + 20, &chlen, 4);
  std::memcpy(p + 24, &datalen, 4);
  p += kHeader;
  std::memcpy(p, channel.data(), channel.size());  // NOLINT(bugprone-not-null-terminated-result): the format has no NUL
  if (size) std::memcpy(p + channel.size(), data, size);
  used_ += n;
}

void LogWriter::flush() {
  if (used_ == 0) return;
  if (!bg_) {
    const std::string err = write_at(fd_, buf_.data.get(), used_, -1, path_);
    used_ = 0;
    if (!err.empty()) throw std::runtime_error(err);
    return;
  }
  {
    std::lock_guard<std::mutex> lock(bg_->m);
    if (!bg_->error.empty()) {
      used_ = 0;
      throw std::runtime_error(bg_->error);
    }
  }
  if (bg_->busy.load()) {
    // the thread is still writing the last buffer: this one is written here, at its place in the
    // file, rather than waited for (on a loaded machine the thread may not get a CPU for ms)
    const std::string err = write_at(fd_, buf_.data.get(), used_, static_cast<int64_t>(offset_), path_);
    offset_ += used_;
    used_ = 0;
    if (!err.empty()) throw std::runtime_error(err);
    return;
  }
  std::swap(buf_, bg_->buf);
  bg_->used = used_;
  bg_->off = static_cast<int64_t>(offset_);
  offset_ += used_;
  used_ = 0;
  bg_->busy.store(true);
  wake(bg_->m, bg_->cv, bg_->writer_parked);
  buf_.grow(kWriteBuffer);  // the first swap hands back an empty one
}

void LogWriter::close() {
  if (fd_ < 0) return;
  const int fd = fd_;
  std::string error;
  try {
    flush();
  } catch (const std::exception& e) {
    error = e.what();
  }
  if (bg_) {
    bg_->stop.store(true);
    wake(bg_->m, bg_->cv, bg_->writer_parked);
    bg_->thread.join();
    if (error.empty()) error = bg_->error;
  }
  fd_ = -1;
  const bool closed = ::close(fd) == 0;
  if (!error.empty()) throw std::runtime_error(error);
  if (!closed) throw std::runtime_error("closing log '" + path_ + "' failed");
}

}  // namespace tandem
