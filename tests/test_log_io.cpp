// The in-memory log reader agrees with lcm::LogFile, also on damaged files.
#include "test_support.hpp"

#include <tandem/log_io.hpp>
#include <tandem/process_memory.hpp>

#include <lcm/lcm-cpp.hpp>

#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <thread>

#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/stat.h>

using namespace tandem;

namespace {
std::vector<LogEvent> all(const std::string& path, bool with_lcm) {
  std::vector<LogEvent> out;
  auto fn = [&](const LogEvent& e) { out.push_back(e); };
  with_lcm ? read_log_with_lcm(path, fn) : read_log(path, fn);
  return out;
}
bool same(const std::vector<LogEvent>& a, const std::vector<LogEvent>& b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i)
    if (a[i].eventnum != b[i].eventnum || a[i].timestamp != b[i].timestamp || a[i].channel != b[i].channel ||
        a[i].data != b[i].data)
      return false;
  return true;
}
std::vector<char> file_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::vector<char>(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}
// lcm::LogFile's bytes for the events (the reference writer)
std::vector<char> lcm_bytes(const std::vector<LogEvent>& events, const std::string& path) {
  std::filesystem::remove(path);
  {
    lcm::LogFile f(path, "w");
    REQUIRE(f.good());
    for (const auto& e : events) {
      lcm::LogEvent le{};
      le.eventnum = e.eventnum;
      le.timestamp = e.timestamp;
      le.channel = e.channel;
      le.datalen = static_cast<int32_t>(e.data.size());
      le.data = const_cast<uint8_t*>(e.data.data());
      REQUIRE(f.writeEvent(&le) == 0);
    }
  }
  return file_bytes(path);
}
std::vector<LogEvent> numbered(int n, size_t size) {
  std::vector<LogEvent> events;
  for (int i = 0; i < n; ++i) {
    LogEvent e{};
    e.eventnum = i;
    e.timestamp = 1000 + i;
    e.channel = i % 2 ? "CAMERA_IMAGE" : "IMU";
    e.data.assign(i % 2 ? size : 40, static_cast<uint8_t>(i));
    events.push_back(std::move(e));
  }
  return events;
}
}  // namespace

TEST_CASE("log reader: same events as lcm::LogFile on the committed recording") {
  const std::string log = TANDEM_SOURCE_DIR "/logs/dynamic_live.lcm";
  const auto a = all(log, false), b = all(log, true);
  CHECK(a.size() > 19000);
  CHECK(same(a, b));
}

TEST_CASE("log reader: after garbage inside an event it resynchronises where lcm::LogFile gives up") {
  const std::string log = TANDEM_SOURCE_DIR "/logs/dynamic_live.lcm";
  std::ifstream in(log, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  bytes = bytes.substr(0, 200000);
  std::ofstream(test::out_path("intact.lcm"), std::ios::binary) << bytes;
  bytes.insert(5000, "garbage!");   // inside an event: that event is lost, reading resumes
  bytes.resize(bytes.size() - 37);  // a cut-off last event
  const std::string damaged = test::out_path("damaged.lcm");
  std::ofstream(damaged, std::ios::binary) << bytes;
  const auto a = all(damaged, false), b = all(damaged, true);
  INFO("ours " << a.size() << " lcm " << b.size());
  REQUIRE(a.size() > b.size());  // LCM 1.3.1 stops at the damaged event
  CHECK(same(std::vector<LogEvent>(a.begin(), a.begin() + static_cast<long>(b.size())), b));
  // everything after the damage is recovered: all but the damaged event and the cut-off tail
  const auto intact = all(test::out_path("intact.lcm"), false);
  CHECK(a.size() >= intact.size() - 2);
}

TEST_CASE("log reader: a recording cut mid-event (recorder killed) and then appended to: both parts are read") {
  const std::string log = TANDEM_SOURCE_DIR "/logs/dynamic_live.lcm";
  std::ifstream in(log, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string first = bytes.substr(0, 100000), second = bytes.substr(0, 150000);
  const std::string part1 = test::out_path("part1.lcm"), part2 = test::out_path("part2.lcm");
  std::ofstream(part1, std::ios::binary) << first;
  std::ofstream(part2, std::ios::binary) << second;
  const size_t n1 = all(part1, false).size(), n2 = all(part2, false).size();
  // the first part ends inside an event whose header claims more bytes than were written
  const std::string joined = test::out_path("appended.lcm");
  std::ofstream(joined, std::ios::binary) << first << second;
  const auto a = all(joined, false);
  INFO("part 1 " << n1 << ", part 2 " << n2 << ", read " << a.size());
  CHECK(a.size() == n1 + n2);
}

TEST_CASE("log reader: events larger than its window, and many around the window's edges, read as lcm::LogFile does") {
  const std::string log = test::out_path("big_events.lcm");
  std::filesystem::remove(log);
  {
    LogWriter w(log);
    // sizes from a few bytes to 2.5 MiB (the window is 1 MiB), so events straddle every refill
    const size_t sizes[] = {20, 1u << 20, 70000, 5, (5u << 19), 333333, 1048549, 17, 2u << 20, 999999};
    for (int rep = 0; rep < 3; ++rep)
      for (size_t k = 0; k < std::size(sizes); ++k) {
        std::vector<uint8_t> data(sizes[k]);
        for (size_t i = 0; i < data.size(); ++i) data[i] = static_cast<uint8_t>((i * 131 + k * 7 + rep) & 0xff);
        w.write(k % 2 ? "CAMERA_IMAGE" : "X", data, 1000 + Utime{rep} * 100 + static_cast<Utime>(k));
      }
  }
  const auto a = all(log, false), b = all(log, true);
  CHECK(a.size() == 30);
  CHECK(same(a, b));
  LogReadStats st;
  read_log(
      log, [](const LogEvent&) {}, &st);
  CHECK_FALSE(st.damaged());
  CHECK(st.file_bytes == static_cast<int64_t>(std::filesystem::file_size(log)));
}

TEST_CASE("log writer: a failed write() is thrown (by write or close), not lost") {
  REQUIRE(std::filesystem::exists("/dev/full"));  // Linux: every write() fails with ENOSPC
  LogWriter w("/dev/full");
  const std::vector<uint8_t> data(1000, 7);
  bool threw = false;
  try {
    for (int i = 0; i < 2000; ++i) w.write("X", data, i);  // 2 MB: several buffers written
  } catch (const std::runtime_error& e) {
    threw = std::string(e.what()).find("failed") != std::string::npos;
  }
  try {
    w.close();
  } catch (const std::runtime_error& e) {
    threw = threw || std::string(e.what()).find("failed") != std::string::npos;
  }
  CHECK(threw);
}

TEST_CASE("log writer: replacing a file leaves a hard link to the old one as it was") {
  const std::string log = test::out_path("replaced.lcm"), link = test::out_path("replaced_link.lcm");
  std::filesystem::remove(log);
  std::filesystem::remove(link);
  const std::vector<uint8_t> old_data(300000, 1), new_data(500, 2);
  {
    LogWriter w(log);
    w.write("OLD", old_data, 1);
    w.close();
  }
  std::filesystem::create_hard_link(log, link);
  {
    LogWriter w(log);
    for (int i = 0; i < 1000; ++i) w.write("NEW", new_data, i);
    w.close();
  }
  const auto kept = all(link, true), written = all(log, true);
  REQUIRE(kept.size() == 1);
  CHECK(kept[0].channel == "OLD");
  CHECK(kept[0].data == old_data);
  REQUIRE(written.size() == 1000);
  CHECK(written.back().channel == "NEW");
  CHECK(written.back().eventnum == 999);
  CHECK(written.back().data == new_data);
}

TEST_CASE(
    "log writer: buffers handed to its writer thread reach the file whole and in order, as lcm::LogFile writes them") {
  const std::string ours = test::out_path("writer_ours.lcm"), theirs = test::out_path("writer_lcm.lcm");
  {
    std::ofstream old(ours, std::ios::binary);  // a file to replace, larger than what replaces it
    old << std::string(6u << 20, 'x');
  }
  // ~4 MB in events of 1 byte to 300 kB (over a buffer), so many buffers go to the writer thread
  // and events straddle their ends
  std::vector<LogEvent> events;
  uint32_t r = 12345;
  for (int i = 0; i < 3000; ++i) {
    r = r * 1103515245u + 12345u;
    const size_t size = i % 500 == 7 ? 300000 : (r >> 8) % 1400 + 1;
    LogEvent e{};
    e.eventnum = i;
    e.timestamp = 1'000'000 + Utime{i} * 5000;
    e.channel = (r >> 4) % 3 == 0 ? "IMU" : (r >> 4) % 3 == 1 ? "EKF_STATE" : "CAMERA_IMAGE";
    e.data.resize(size);
    for (size_t k = 0; k < size; ++k) e.data[k] = static_cast<uint8_t>((k * 31 + static_cast<size_t>(i)) & 0xff);
    events.push_back(std::move(e));
  }
  {
    LogWriter w(ours);
    for (const auto& e : events) w.write(e.channel, e.data, e.timestamp);
    w.close();
  }
  const auto a = file_bytes(ours), b = lcm_bytes(events, theirs);
  CHECK(a.size() == b.size());
  CHECK(a == b);
  // a writer destroyed without close() still writes everything (its destructor waits for the thread)
  {
    LogWriter w(ours);
    for (const auto& e : events) w.write(e.channel, e.data, e.timestamp);
  }
  CHECK(file_bytes(ours) == b);
}

TEST_CASE("log writer: a failed write() of the last, partly filled buffer is thrown by close()") {
  REQUIRE(std::filesystem::exists("/dev/full"));
  LogWriter w("/dev/full");
  const std::vector<uint8_t> data(1000, 7);
  w.write("X", data, 1);  // ~1 kB: nothing is written before close()
  bool threw = false;
  try {
    w.close();
  } catch (const std::runtime_error& e) {
    threw = std::string(e.what()).find("failed") != std::string::npos;
  }
  CHECK(threw);
  CHECK_NOTHROW(w.close());  // closed: a second close() has nothing to do
}

TEST_CASE(
    "log writer: buffers filled faster than the thread writes them (the caller writes those itself) land in place") {
  // 1 MB events fill a buffer in a memcpy, far faster than write() takes: most buffers find the
  // thread still busy and are written by the caller at their offset, around the thread's
  const auto events = numbered(60, 1u << 20);
  const std::string ours = test::out_path("writer_fast.lcm");
  {
    LogWriter w(ours);
    for (const auto& e : events) w.write(e.channel, e.data, e.timestamp);
    w.close();
  }
  CHECK(file_bytes(ours) == lcm_bytes(events, test::out_path("writer_fast_lcm.lcm")));
}

TEST_CASE("log writer: to a pipe the events go in order (written on the caller's thread)") {
  const std::string fifo = test::out_path("writer_fifo");
  std::filesystem::remove(fifo);
  REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
  const auto events = numbered(200, 50000);
  std::vector<char> got;
  std::thread reader([&] {
    std::ifstream in(fifo, std::ios::binary);
    got.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  });
  {
    LogWriter w(fifo);
    for (const auto& e : events) w.write(e.channel, e.data, e.timestamp);
    w.close();
  }
  reader.join();
  CHECK(got == lcm_bytes(events, test::out_path("writer_fifo_lcm.lcm")));
  std::filesystem::remove(fifo);
}

// A sanitizer's allocator (ASan, TSan, MSan: quarantined frees, mallopt ignored) is not glibc's:
// nothing of glibc's to check there.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define TANDEM_GLIBC_MALLOC 0
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer) || __has_feature(memory_sanitizer)
#define TANDEM_GLIBC_MALLOC 0
#endif
#endif
#ifndef TANDEM_GLIBC_MALLOC
#define TANDEM_GLIBC_MALLOC 1
#endif

#if TANDEM_GLIBC_MALLOC
// The pattern of a replay pass done again and again in one process: large buffers built, filled
// and dropped. glibc's defaults give the top of the heap back once twice the largest freed block
// is free, so each pass page-faults its buffers in anew (~8 us a fault on a VM).
TEST_CASE("process memory: buffers dropped and built again reuse the kept heap, not new pages") {
  // transparent huge pages (THP "always") would fault 2 MiB at a time and hide the re-faulting
  ::prctl(PR_SET_THP_DISABLE, 1, 0, 0, 0);
  tandem::keep_freed_memory();
  constexpr size_t kBlock = size_t(3) << 20;  // below kHeapBlockMax; two of them over glibc's trim point
  auto minor_faults = [] {
    rusage u{};
    getrusage(RUSAGE_SELF, &u);
    return static_cast<long>(u.ru_minflt);
  };
  auto pass = [&] {
    std::unique_ptr<uint8_t[]> a(new uint8_t[kBlock]), b(new uint8_t[kBlock]);
    // every page touched through volatile stores, which no compiler may drop with the allocation
    volatile uint8_t* va = a.get();
    volatile uint8_t* vb = b.get();
    for (size_t i = 0; i < kBlock; i += 4096) va[i] = vb[i] = static_cast<uint8_t>(i >> 12);
    return va[kBlock / 2] + vb[kBlock / 3];
  };
  int sum = pass() + pass();  // the first passes may map the heap
  const long before = minor_faults();
  for (int i = 0; i < 10; ++i) sum += pass();
  const long faults = minor_faults() - before;
  INFO("minor faults over 10 passes of 2 x 3 MiB (1536 pages a pass): " << faults << " (" << sum << ")");
  CHECK(faults < 200);
}
#endif
