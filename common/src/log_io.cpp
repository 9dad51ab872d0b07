#include "tandem/log_io.hpp"

#include <lcm/lcm-cpp.hpp>

#include <algorithm>
#include <fstream>
#include <iterator>
#include <stdexcept>

namespace tandem {

bool message_utime(const std::vector<uint8_t>& data, Utime* out) {
  if (data.size() < 16) return false;
  uint64_t v = 0;
  for (int i = 8; i < 16; ++i) v = (v << 8) | data[i];
  *out = static_cast<Utime>(v);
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
}  // namespace

// The lcm-logger format (what lcm::LogFile reads): per event a big-endian header
// [magic 0xEDA1DA01, int64 eventnum, int64 timestamp, int32 channel length, int32 data length],
// then the channel and the data. LCM 1.3.1's reader seeks back after every magic word, one
// lseek syscall per event, which caps replay near 1000x real time; this reads the file once
// and parses it in memory; after damage it scans on for the next magic word (LCM 1.3.1 gives up)
// (tests/test_log_io.cpp checks both give the same events).
void read_log(const std::string& path, const std::function<void(const LogEvent&)>& fn, LogReadStats* stats) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read log '" + path + "'");
  in.seekg(0, std::ios::end);
  std::vector<uint8_t> buf(static_cast<size_t>(in.tellg()));
  in.seekg(0);
  in.read(reinterpret_cast<char*>(buf.data()), static_cast<std::streamsize>(buf.size()));
  read_log_bytes(buf, fn, stats, path);
}

void read_log_bytes(const std::vector<uint8_t>& buf, const std::function<void(const LogEvent&)>& fn,
                    LogReadStats* stats, const std::string& path) {
  LogEvent ev;
  size_t pos = 0;
  LogReadStats st;
  bool in_damage = false;
  auto skip = [&] {  // resynchronise: one byte on
    ++st.bytes_skipped;
    if (!in_damage) ++st.damaged_regions;
    in_damage = true;
    ++pos;
  };
  // the magic word with at most one damaged byte (where an event is expected: right after a
  // good one, or as the word that must follow one)
  auto near_magic = [&](size_t at) {
    int same = 0;
    for (int i = 0; i < 4; ++i) same += buf[at + i] == static_cast<uint8_t>(kMagic >> (24 - 8 * i));
    return same >= 3;
  };
  bool expected = true;  // pos is where the previous good event ended (or the file's start)
  while (pos + kHeader <= buf.size()) {
    if (be32(&buf[pos]) != kMagic && !(expected && near_magic(pos))) {
      expected = false;
      skip();
      continue;
    }
    const uint8_t* h = &buf[pos];
    const int32_t chlen = static_cast<int32_t>(be32(h + 20)), datalen = static_cast<int32_t>(be32(h + 24));
    // A damaged event (lengths out of range, running past the file, or not followed by the next
    // event: e.g. a recorder killed mid-write, then appended to) is skipped by scanning on for
    // the next magic word, where lcm::LogFile would end the log.
    const size_t end =
        pos + kHeader + static_cast<size_t>(std::max(chlen, 0)) + static_cast<size_t>(std::max(datalen, 0));
    bool plausible =
        chlen > 0 && chlen < 1000 && datalen >= 0 && end <= buf.size() && (end + 4 > buf.size() || near_magic(end));
    for (int32_t i = 0; plausible && i < chlen; ++i) plausible = h[kHeader + i] >= 0x20 && h[kHeader + i] < 0x7f;
    if (!plausible) {
      expected = false;
      skip();
      continue;
    }
    in_damage = false;
    expected = true;
    if (be32(h) != kMagic) ++st.repaired_headers;
    ev.eventnum = static_cast<int64_t>(be64(h + 4));
    ev.timestamp = static_cast<int64_t>(be64(h + 12));
    ev.channel.assign(reinterpret_cast<const char*>(h + kHeader), chlen);
    ev.data.assign(h + kHeader + chlen, h + kHeader + chlen + datalen);
    pos += kHeader + chlen + datalen;
    ++st.events;
    fn(ev);
  }
  if (pos < buf.size()) {  // a tail too short for a header: a recorder stopped mid-write
    st.bytes_skipped += static_cast<int64_t>(buf.size() - pos);
    if (!in_damage) ++st.damaged_regions;
  }
  if (stats) *stats = st;
  // bytes but not one event: not a log (a wrong file given), which must not read as an empty run
  if (st.events == 0 && !buf.empty())
    throw std::runtime_error("'" + path + "' is not an lcm-logger log (no event in " + std::to_string(buf.size()) +
                             " bytes)");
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

LogWriter::LogWriter(const std::string& path) : file_(std::make_unique<lcm::LogFile>(path, "w")) {
  if (!file_->good()) throw std::runtime_error("cannot write log '" + path + "'");
}

LogWriter::~LogWriter() = default;

void LogWriter::write(const std::string& channel, const std::vector<uint8_t>& data, Utime timestamp) {
  lcm::LogEvent e;
  e.eventnum = eventnum_++;
  e.timestamp = timestamp;
  e.channel = channel;
  e.datalen = static_cast<int32_t>(data.size());
  e.data = const_cast<uint8_t*>(data.data());
  if (file_->writeEvent(&e) != 0) throw std::runtime_error("log write failed");
}

}  // namespace tandem
