#include "tandem/status.hpp"

#include <cstdio>

namespace tandem {

void StatusCounters::drop_bad_input(const std::string& what) {
  ++dropped_;
  last_bad_ = what;
  slot("bad:" + what) += 1;
}

void StatusCounters::set_state(int8_t state, const std::string& message) {
  state_ = state;
  message_ = message;
}

void StatusCounters::fail(const std::string& message) {
  set_state(status_t::DEGRADED, message);
  failure_ = message;
}

int64_t StatusCounters::counter(const std::string& name) const {
  auto it = counters_.find(name);
  return it == counters_.end() ? 0 : it->second;
}

status_t StatusCounters::to_message(int64_t utime) const {
  status_t m;
  m.utime = utime;
  m.service = service_;
  m.state = state_;
  m.message = message_;
  if (!last_bad_.empty()) m.message += " (last bad input: " + last_bad_ + ")";
  m.messages_in = in_;
  m.messages_out = out_;
  m.dropped_bad_input = dropped_;
  m.num_counters = static_cast<int32_t>(counters_.size());
  for (const auto& kv : counters_) {
    m.counter_names.push_back(kv.first);
    m.counter_values.push_back(kv.second);
  }
  return m;
}

status_t StatusCounters::report(int64_t utime) {
  if (on_report_) on_report_(*this);
  if (!failure_.empty()) {
    if (state_ == status_t::OK) set_state(status_t::DEGRADED, failure_);
    failure_.clear();
  }
  if (!watching_) {
    watching_ = true;
    out_moved_ = input_ok_ = utime;
    seen_out_ = out_;
    seen_in_ = in_;
    seen_dropped_ = dropped_;
  }
  if (out_ != seen_out_) out_moved_ = utime;
  const int64_t arrived = in_ - seen_in_, rejected = dropped_ - seen_dropped_;
  // fine when nothing was rejected (also when nothing arrived), or some arrived and were kept
  if (rejected == 0 || arrived > rejected) input_ok_ = utime;
  seen_out_ = out_;
  seen_in_ = in_;
  seen_dropped_ = dropped_;
  status_t m = to_message(utime);
  if (m.state == status_t::ERROR) return m;
  char b[96];
  if (utime - input_ok_ >= watchdog_us) {
    std::snprintf(b, sizeof b, "all inputs rejected for %.1f s", 1e-6 * static_cast<double>(utime - input_ok_));
    m.state = status_t::DEGRADED;
    m.message = b + (last_bad_.empty() ? std::string() : " (last: " + last_bad_ + ")");
  } else if (out_ > 0 && utime - out_moved_ >= watchdog_us) {
    std::snprintf(b, sizeof b, "no output for %.1f s", 1e-6 * static_cast<double>(utime - out_moved_));
    m.state = status_t::DEGRADED;
    m.message = b + std::string(" (was: ") + m.message + ")";
  }
  return m;
}

}  // namespace tandem
