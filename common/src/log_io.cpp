#include "tandem/log_io.hpp"

#include <lcm/lcm-cpp.hpp>

#include <stdexcept>

namespace tandem {

bool message_utime(const std::vector<uint8_t>& data, Utime* out) {
  if (data.size() < 16) return false;
  uint64_t v = 0;
  for (int i = 8; i < 16; ++i) v = (v << 8) | data[i];
  *out = static_cast<Utime>(v);
  return true;
}

void read_log(const std::string& path, const std::function<void(const LogEvent&)>& fn) {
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
