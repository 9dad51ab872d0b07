#include "offline.hpp"

#include "node_registry.hpp"

#include <tandem/bounded_decode.hpp>
#include <tandem/channels.hpp>
#include <tandem/log_io.hpp>
#include <tandem/loop_host.hpp>
#include <tandem/status_t.hpp>

#include <array>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <set>
#include <stdexcept>
#include <unordered_map>

namespace tandem {
namespace {

std::vector<std::string> add_nodes(LoopHost& host, const std::string& config, const std::vector<std::string>& overrides,
                                   const std::string& nodes) {
  const Config profile = load_profile(config, overrides);
  std::vector<std::string> names;
  for (const NodeSpec& spec : node_specs(nodes)) {
    host.add_node(spec.name, make_node(spec, profile));
    names.push_back(spec.name);
  }
  return names;
}

}  // namespace

struct Replayer::Setup {
  LoopHost host;
  std::set<std::string> hosted;
};

Replayer::Replayer(ReplayOptions o) : o_(std::move(o)), setup_(std::make_unique<Setup>()) {
  const std::vector<std::string> names = add_nodes(setup_->host, o_.config, o_.overrides, o_.nodes);
  setup_->hosted.insert(names.begin(), names.end());
}

Replayer::~Replayer() = default;

ReplaySummary replay_log(const ReplayOptions& o) { return Replayer(o).run(); }

ReplaySummary Replayer::run() {
  if (!setup_) throw std::logic_error("Replayer::run called twice");
  const std::unique_ptr<Setup> setup = std::move(setup_);
  const ReplayOptions& o = o_;
  LoopHost& host = setup->host;
  const std::set<std::string>& hosted = setup->hosted;
  LogWriter writer(o.out);
  ReplaySummary sum;
  host.set_tap([&](const std::string& ch, const std::vector<uint8_t>& bytes, Utime t) {
    writer.write(ch, bytes, t);
    ++sum.events_out;
  });
  std::set<std::string> replaced;
  // per channel name, looked up once per event: its number on the host and what replay does with it
  struct Channel {
    int32_t number = 0;
    bool replaced = false, status = false;
  };
  std::unordered_map<std::string, Channel> channels;
  // In front of the map, the channel last seen in each of a few slots chosen by the name's length
  // and its first and last letters: the channels of the design contract (channels.hpp) each have a
  // slot of their own, so an event costs one comparison of its name, not a hash and a bucket walk
  // (other names share slots and fall back to the map). An unordered_map's nodes stay put: the
  // pointers stay valid as channels are added.
  struct Recent {
    const std::string* name = nullptr;
    Channel* channel = nullptr;
  };
  std::array<Recent, 32> recent{};
  auto channel_of = [&](const std::string& name) -> Channel& {
    const size_t first = name.empty() ? 0 : static_cast<unsigned char>(name.front()),
                 last = name.empty() ? 0 : static_cast<unsigned char>(name.back());
    Recent& r = recent[(name.size() + 7 * first + last) % recent.size()];
    if (r.name && *r.name == name) return *r.channel;
    auto ch = channels.find(name);
    if (ch == channels.end()) {
      Channel c;
      c.number = host.channel_number(name);
      c.replaced = replaced.count(name) > 0;
      c.status = name == channel::kStatus;
      ch = channels.emplace(name, c).first;
    }
    r = Recent{&ch->first, &ch->second};
    return ch->second;
  };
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
    const Channel& ch = channel_of(e.channel);
    if (ch.replaced) {
      ++sum.events_replaced;  // the hosted node produces this channel anew
      return;
    }
    if (ch.status) {
      status_t s;
      // a malformed STATUS is passed on like any other input
      const bool hosted_status = decode_bounded(s, e.data.data(), e.data.size()) && hosted.count(s.service);
      if (hosted_status) {
        ++sum.events_replaced;
        return;
      }
    }
    ++sum.events_passed;
    host.push(ch.number, e.data, t);
  };
  std::error_code ec;
  const auto file_bytes = static_cast<double>(std::filesystem::file_size(o.in, ec));
  read_log(
      o.in,
      [&](const LogEvent& e) {
        on_event(e);
        if (o.progress && (sum.events_in & 4095) == 0)
          o.progress({sum.events_in, to_seconds(last - first),
                      file_bytes > 0 ? static_cast<double>(e.offset + e.file_bytes()) / file_bytes : 0});
      },
      &sum.read);
  host.drain();
  writer.close();
  sum.log_seconds = to_seconds(last - first);
  sum.starved = host.starved();
  return sum;
}

SimSummary run_simulation(const SimOptions& o) {
  LoopHost host;
  add_nodes(host, o.config, o.overrides, o.nodes);
  SimSummary sum;
  std::unique_ptr<LogWriter> writer;
  if (!o.out.empty()) writer = std::make_unique<LogWriter>(o.out);
  const std::set<std::string> excluded(o.exclude.begin(), o.exclude.end());
  host.set_tap([&](const std::string& ch, const std::vector<uint8_t>& bytes, Utime t) {
    ++sum.events_out;
    if (!excluded.empty() && excluded.count(ch)) {
      ++sum.events_excluded;
      return;
    }
    if (writer) writer->write(ch, bytes, t);
  });
  host.start(o.start_utime);
  const Utime end = o.start_utime + from_seconds(o.duration_s);
  // in simulated seconds, for the progress line: the same deliveries as one run_until(end)
  for (Utime t = o.start_utime + kMicrosPerSecond; o.progress && t < end; t += kMicrosPerSecond) {
    host.run_until(t);
    o.progress({sum.events_out, to_seconds(t - o.start_utime), to_seconds(t - o.start_utime) / o.duration_s});
  }
  host.run_until(end);
  if (writer) writer->close();
  return sum;
}

}  // namespace tandem
