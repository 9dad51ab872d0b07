#include "offline.hpp"

#include "node_registry.hpp"

#include <tandem/bounded_decode.hpp>
#include <tandem/channels.hpp>
#include <tandem/log_io.hpp>
#include <tandem/loop_host.hpp>
#include <tandem/status_t.hpp>

#include <cstdlib>
#include <set>
#include <stdexcept>

namespace tandem {
namespace {

std::vector<std::string> add_nodes(LoopHost& host, const std::string& config, const std::vector<std::string>& overrides,
                                   const std::string& nodes) {
  Config profile = Config::load_file(config, overrides);
  profile.refuse_unknown(profile_sections());
  std::vector<std::string> names;
  for (const NodeSpec& spec : node_specs(nodes)) {
    Config section = profile.section(spec.name);
    auto node = spec.make(section, profile);
    section.finish();
    host.add_node(spec.name, std::move(node));
    names.push_back(spec.name);
  }
  return names;
}

}  // namespace

ReplaySummary replay_log(const ReplayOptions& o) {
  LoopHost host;
  const std::vector<std::string> names = add_nodes(host, o.config, o.overrides, o.nodes);
  const std::set<std::string> hosted(names.begin(), names.end());
  LogWriter writer(o.out);
  ReplaySummary sum;
  host.set_tap([&](const std::string& ch, const std::vector<uint8_t>& bytes, Utime t) {
    writer.write(ch, bytes, t);
    ++sum.events_out;
  });
  std::set<std::string> replaced;
  Utime first = 0, last = 0;
  // The replay clock follows the events' times but never jumps: an event more than kMaxJump from
  // the clock (a damaged stamp, or a gap between appended recordings) is delivered at the clock;
  // three in a row that agree on a new time are a real gap, closed up by an offset. So no damaged
  // byte can make the timers run for years.
  constexpr Utime kMaxJump = 10 * kMicrosPerSecond;
  Utime offset = 0, run_last = 0;
  int run = 0;
  auto on_event = [&](const LogEvent& e) {
    ++sum.events_in;
    // time of the event: the message's own utime when it has a plausible one
    Utime t = e.timestamp;
    Utime u = 0;
    if (message_utime(e.data, &u) && u > e.timestamp - 86400LL * kMicrosPerSecond &&
        u < e.timestamp + 86400LL * kMicrosPerSecond)
      t = u;
    if (!host.started()) {
      host.start(t);
      first = t;
      replaced = host.advertised();
    } else if (t - offset > host.now() + kMaxJump || t - offset < host.now() - kMaxJump) {
      run = run > 0 && std::llabs(t - run_last) <= kMaxJump ? run + 1 : 1;
      run_last = t;
      if (run >= 3) {
        offset = t - host.now();  // a gap: go on from here
        ++sum.clock_reanchors;
        run = 0;
      } else {
        ++sum.time_outliers;
        t = host.now() + offset;
      }
    } else {
      run = 0;
    }
    t -= offset;
    last = std::max(last, t);
    if (replaced.count(e.channel)) {
      ++sum.events_replaced;  // the hosted node produces this channel anew
      return;
    }
    if (e.channel == channel::kStatus) {
      status_t s;
      // a malformed STATUS is passed on like any other input
      const bool hosted_status = decode_bounded(s, e.data.data(), e.data.size()) && hosted.count(s.service);
      if (hosted_status) {
        ++sum.events_replaced;
        return;
      }
    }
    ++sum.events_passed;
    host.push(e.channel, e.data, t);
  };
  read_log(o.in, on_event, &sum.read);
  host.drain();
  sum.log_seconds = to_seconds(last - first);
  return sum;
}

SimSummary run_simulation(const SimOptions& o) {
  LoopHost host;
  add_nodes(host, o.config, o.overrides, o.nodes);
  SimSummary sum;
  std::unique_ptr<LogWriter> writer;
  if (!o.out.empty()) writer = std::make_unique<LogWriter>(o.out);
  host.set_tap([&](const std::string& ch, const std::vector<uint8_t>& bytes, Utime t) {
    if (writer) writer->write(ch, bytes, t);
    ++sum.events_out;
  });
  host.start(o.start_utime);
  host.run_until(o.start_utime + from_seconds(o.duration_s));
  return sum;
}

}  // namespace tandem
