#include "tandem/status.hpp"

namespace tandem {

void StatusCounters::drop_bad_input(const std::string& what) {
  ++dropped_;
  last_bad_ = what;
  counters_["bad:" + what] += 1;
}

void StatusCounters::set_state(int8_t state, const std::string& message) {
  state_ = state;
  message_ = message;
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

}  // namespace tandem
