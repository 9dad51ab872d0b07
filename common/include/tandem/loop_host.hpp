#pragma once
// In-process host with a virtual clock: simulation (timer-driven sources, as fast as the CPU
// allows) and replay (events pushed from a log). Every delivery is ordered by (time, sequence),
// so a run is deterministic.
#include <tandem/node.hpp>

#include <functional>
#include <map>
#include <memory>
#include <queue>
#include <set>
#include <string>
#include <vector>

namespace tandem {

class LoopHost {
 public:
  // Called for every message delivered on the in-process bus, in delivery order.
  using Tap = std::function<void(const std::string& channel, const std::vector<uint8_t>& bytes, Utime time)>;

  LoopHost();
  ~LoopHost();
  LoopHost(const LoopHost&) = delete;
  LoopHost& operator=(const LoopHost&) = delete;

  void add_node(const std::string& name, std::unique_ptr<Node> node);
  void set_tap(Tap tap) { tap_ = std::move(tap); }
  // Sets the clock and starts the nodes (subscriptions, timers, 1 Hz STATUS).
  void start(Utime t0);
  bool started() const { return started_; }

  // Queues a message from outside (replay input) at max(now, time).
  void push(const std::string& channel, std::vector<uint8_t> bytes, Utime time);
  // Processes every queued event with time <= t, then sets the clock to t.
  void run_until(Utime t);
  // Processes queued events at the current time only (after the last push).
  void drain();

  Utime now() const { return now_; }
  // Channels published by the hosted nodes.
  std::set<std::string> advertised() const;
  const StatusCounters* status_of(const std::string& name) const;

 private:
  class Context;
  struct Event {
    Utime time;
    uint64_t seq;
    std::function<void()> fn;
  };
  struct Later {
    bool operator()(const Event& a, const Event& b) const { return a.time != b.time ? a.time > b.time : a.seq > b.seq; }
  };
  void schedule(Utime time, std::function<void()> fn);
  void deliver(const std::string& channel, const std::vector<uint8_t>& bytes);
  void publish_from(const std::string& channel, std::vector<uint8_t> bytes);
  void run_event(const Event& e);

  Utime now_ = 0;
  uint64_t seq_ = 0;
  bool started_ = false;
  std::priority_queue<Event, std::vector<Event>, Later> queue_;
  std::map<std::string, std::vector<std::function<void(const uint8_t*, size_t)>>> subscribers_;
  std::vector<std::unique_ptr<Context>> contexts_;
  std::vector<std::unique_ptr<Node>> nodes_;
  Tap tap_;
};

}  // namespace tandem
