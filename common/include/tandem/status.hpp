#pragma once
// Per-node health counters, published on STATUS at 1 Hz by the host. Pure data: no clock.
#include <tandem/status_t.hpp>

#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <string_view>

namespace tandem {

class StatusCounters {
 public:
  explicit StatusCounters(std::string service) : service_(std::move(service)) {}

  void count_in() { ++in_; }
  void count_out() { ++out_; }
  // A message that was dropped because it was undecodable or invalid; `what` is kept as the
  // last reason and counted under its own name too.
  void drop_bad_input(const std::string& what);
  // by string_view: a counter that exists costs a lookup, no string built (nodes set them per message)
  void count(std::string_view name, int64_t n = 1) { slot(name) += n; }
  void set(std::string_view name, int64_t v) { slot(name) = v; }
  // Called first thing in report(): a node sets its summary counters and state there, at the
  // report rate, instead of on every message.
  void on_report(std::function<void(StatusCounters&)> fn) { on_report_ = std::move(fn); }
  // Health as the node sees it; the message says why.
  void set_state(int8_t state, const std::string& message);
  // A call into the node failed (NodeContext::guarded): DEGRADED with `message` now, and the next
  // heartbeat says so even if the node has set itself OK again in between (nodes that set their
  // state on every report would otherwise hide it); then it is the node's state again.
  void fail(const std::string& message);

  int64_t in() const { return in_; }
  int64_t out() const { return out_; }
  int64_t dropped_bad_input() const { return dropped_; }
  int64_t counter(const std::string& name) const;
  const std::string& service() const { return service_; }

  status_t to_message(int64_t utime) const;
  // The heartbeat: to_message, with the watchdog applied first — a node whose outputs stopped,
  // or all of whose inputs are rejected, for `watchdog_us`, is DEGRADED with that reason, whatever
  // it last said of itself (it may no longer be called to say otherwise).
  status_t report(int64_t utime);
  int64_t watchdog_us = 3'000'000;

 private:
  std::string service_;
  int64_t in_ = 0, out_ = 0, dropped_ = 0;
  int8_t state_ = status_t::OK;
  std::string message_ = "ok";
  std::string last_bad_;
  int64_t& slot(std::string_view name) {
    auto it = counters_.find(name);
    if (it == counters_.end()) it = counters_.emplace(std::string(name), 0).first;
    return it->second;
  }
  std::map<std::string, int64_t, std::less<>> counters_;
  std::function<void(StatusCounters&)> on_report_;
  std::string failure_;  // the latest failure since the last heartbeat ("": none)
  // watchdog: the counters at the last heartbeat, and when outputs / accepted inputs last moved
  bool watching_ = false;
  int64_t seen_out_ = 0, seen_in_ = 0, seen_dropped_ = 0, out_moved_ = 0, input_ok_ = 0;
};

}  // namespace tandem
