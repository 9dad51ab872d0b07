#pragma once
// In-process host with a virtual clock: simulation (timer-driven sources, as fast as the CPU
// allows) and replay (events pushed from a log). Every delivery is ordered by (time, sequence),
// so a run is deterministic.
#include <tandem/host_base.hpp>
#include <tandem/node.hpp>

#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <unordered_map>
#include <vector>

namespace tandem {

class LoopHost : public HostBase {
 public:
  // Called for every message delivered on the in-process bus, in delivery order (one that no node
  // subscribes to when it is published is tapped then: its delivery would be next, at that time).
  using Tap = std::function<void(const std::string& channel, const std::vector<uint8_t>& bytes, Utime time)>;

  LoopHost();
  ~LoopHost();

  void add_node(const std::string& name, std::unique_ptr<Node> node);
  void set_tap(Tap tap) { tap_ = std::move(tap); }
  // Sets the clock and starts the nodes (subscriptions, timers, 1 Hz STATUS).
  void start(Utime t0);
  bool started() const { return started_; }

  // Queues a message from outside (replay input) at max(now, time).
  void push(const std::string& channel, const uint8_t* data, size_t size, Utime time);
  void push(const std::string& channel, const std::vector<uint8_t>& bytes, Utime time) {
    push(channel, bytes.data(), bytes.size(), time);
  }
  // The same by the channel's number (channel_number: made on first use), no name looked up;
  // delivered from `bytes` at once (no copy into the queue) when nothing is queued before it,
  // which is always so after run_until: the same order as queued.
  void push(int32_t channel, const std::vector<uint8_t>& bytes, Utime time);
  int32_t channel_number(const std::string& channel) { return channel_id(channel); }
  // Processes every queued event with time <= t, then sets the clock to t.
  void run_until(Utime t);
  // Processes queued events at the current time only (after the last push).
  void drain();

  Utime now() const { return now_; }
  // Channels published by the hosted nodes.
  std::set<std::string> advertised() const;
  const StatusCounters* status_of(const std::string& name) const;
  // Hosted nodes that subscribe to channels but were delivered no message, each with those channels.
  std::vector<std::pair<std::string, std::vector<std::string>>> starved() const;

 private:
  class Context;
  // Two queues merged by (time, seq): messages, always published at the current time, so a
  // FIFO already in order (channels numbered, payload buffers reused: no allocation), and
  // callbacks (timers, `at`), a heap. Messages are the bulk of a replay.
  struct Message {
    Utime time;
    uint64_t seq;
    int32_t channel;
    uint32_t payload;
  };
  struct Callback {
    Utime time = 0;
    uint64_t seq = 0;
    std::function<void()> fn;
  };
  struct Later {
    bool operator()(const Callback& a, const Callback& b) const {
      return a.time != b.time ? a.time > b.time : a.seq > b.seq;
    }
  };
  using Subscriber = std::function<void(const uint8_t*, size_t)>;
  void schedule(Utime time, std::function<void()> fn);
  int32_t channel_id(const std::string& channel);
  void publish_from(const std::string& channel, const uint8_t* data, size_t size) {
    publish_from(channel_id(channel), data, size);
  }
  void publish_from(int32_t channel, const uint8_t* data, size_t size);   // queued
  void publish_from(int32_t channel, const std::vector<uint8_t>& bytes);  // a node's: tapped at once if it can be
  void deliver(int32_t channel, uint32_t payload);
  void deliver_bytes(int32_t channel, const std::vector<uint8_t>& bytes);

  Utime now_ = 0;
  uint64_t seq_ = 0;
  bool started_ = false;
  std::deque<Message> messages_;
  std::vector<Callback> callbacks_;  // a heap ordered by Later
  std::unordered_map<std::string, int32_t> channel_ids_;
  std::vector<std::string> channel_names_;
  std::vector<std::vector<Subscriber>> subscribers_;  // by channel id
  std::deque<std::vector<uint8_t>> payloads_;         // a deque: a buffer stays put while others are added
  std::vector<uint32_t> free_payloads_;
  Tap tap_;
};

}  // namespace tandem
