#pragma once
// A node is the thin bus side of a service: it subscribes, decodes, validates, calls its core
// and publishes. It sees the world only through a NodeContext, so the same node object runs
// live (LCM, wall clock), in replay (events from a log, time from their utime) and in
// simulated time (virtual clock), unchanged.
#include <tandem/bounded_decode.hpp>
#include <tandem/channels.hpp>
#include <tandem/config.hpp>
#include <tandem/status.hpp>
#include <tandem/time.hpp>

#include <cstdint>
#include <exception>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace tandem {

class NodeContext {
 public:
  virtual ~NodeContext() = default;

  // Host time: wall clock live; the newest event's utime in replay; virtual in simulation.
  virtual Utime now() const = 0;
  StatusCounters& status() { return status_; }

  // Declares that this node publishes `channel` (replay uses it to replace recorded copies).
  void advertise(const std::string& channel) {
    advertised_.push_back(channel);
    on_advertise(channel);
  }
  const std::vector<std::string>& advertised() const { return advertised_; }
  // Channels this node takes input from (replay warns when none of them was in the log).
  const std::vector<std::string>& subscribed() const { return subscribed_; }

  // (a string_view: a node's channel constant is passed on as it is, no std::string per message)
  template <class T>
  void publish(std::string_view channel, const T& msg) {
    // encoded into one buffer kept for the next message, sized to it (no allocation once it has
    // held the largest): the host copies, taps or sends the bytes
    const int size = msg.getEncodedSize();
    scratch_.resize(static_cast<size_t>(size));
    msg.encode(scratch_.data(), 0, size);
    publish_raw(channel, scratch_);
    if (channel != channel::kStatus) status_.count_out();  // the heartbeat itself is no output
  }

  // Decoded delivery. Bytes that do not decode as T are counted as bad input and dropped; no
  // exception from decoding or from the handler ever leaves (live, it would cross LCM's C callback).
  template <class T>
  void subscribe(const std::string& channel, std::function<void(const T&)> handler) {
    subscribe_while<T>(channel, nullptr, std::move(handler));
  }
  // The same for a handler that needs the channel only while wanted() (wheel_odometry: its start
  // pose from GROUND_TRUTH, then nothing of the 100 Hz stream). A message that arrives while it is
  // not wanted is not decoded: a fixed-size T is checked as decoding would check it
  // (decodes_whole) and counted alike, so STATUS says the same. wanted() must not throw.
  template <class T>
  void subscribe_while(const std::string& channel, std::function<bool()> wanted,
                       std::function<void(const T&)> handler) {
    if (wanted && !fixed_size_message<T>::value)
      throw std::logic_error(channel + ": subscribe_while needs a fixed-size message type");
    subscribed_.push_back(channel);
    auto deliver = [this, channel, wanted, handler, what = channel + " handler"](const uint8_t* data, size_t size) {
      if constexpr (fixed_size_message<T>::value) {
        if (wanted && !wanted()) {
          if (!decodes_whole<T>(data, size)) return status_.drop_bad_input(channel + ": undecodable");
          return status_.count_in();
        }
      }
      T msg;
      if (!decode_bounded(msg, data, size)) {
        status_.drop_bad_input(channel + ": undecodable");
        return;
      }
      status_.count_in();
      // never thrown through LCM's C callbacks; counted and reported instead
      guarded("handler_error", what, [&] { handler(msg); });
    };
    subscribe_raw(channel, std::move(deliver));
  }

  // Runs fn(); an exception from it is counted under `counter` and reported on STATUS (DEGRADED,
  // "<what> failed: <reason>"), never thrown on: the one rule for the hosts' calls into a node
  // (message handlers, timers, fd callbacks). Returns false if fn threw.
  template <class F>
  bool guarded(std::string_view counter, std::string_view what, F&& fn) {
    try {
      fn();
      return true;
    } catch (const std::exception& e) {
      status_.count(counter);
      status_.fail(std::string(what) + " failed: " + e.what());
      return false;
    }
  }

  // Calls fn(now) every `period` from now on (first call at now()+period).
  virtual void every(Utime period, std::function<void(Utime)> fn) = 0;
  // Calls fn(now) once at `when` (or at once if that has passed).
  virtual void at(Utime when, std::function<void(Utime)> fn) = 0;

  // The I/O seam for device sources (serial, sockets, a reader thread's eventfd): calls
  // on_ready(now) on the host's thread whenever `fd` is readable, has hung up or failed, beside
  // the bus and the timers. The callback must read, or unwatch (a hung-up fd stays ready).
  // Returns an id for unwatch_fd. Exceptions from on_ready are counted ("fd_handler_error") and
  // reported (guarded), never thrown out of the host. Hosts without descriptors (replay, simulated time)
  // throw std::logic_error: there a device source is fed its recorded bytes instead.
  virtual int watch_fd(int fd, std::function<void(Utime)> on_ready) {
    (void)fd;
    (void)on_ready;
    throw std::logic_error(status_.service() + ": this host has no file descriptors (feed recorded bytes)");
  }
  // Stops watching; safe from inside the fd's own callback and for an unknown id.
  virtual void unwatch_fd(int id) { (void)id; }

 protected:
  explicit NodeContext(std::string service) : status_(std::move(service)) {}
  // the bytes are valid during the call only
  virtual void publish_raw(std::string_view channel, const std::vector<uint8_t>& bytes) = 0;
  virtual void subscribe_raw(const std::string& channel, std::function<void(const uint8_t*, size_t)> fn) = 0;
  virtual void on_advertise(const std::string&) {}

 private:
  StatusCounters status_;
  std::vector<std::string> advertised_, subscribed_;
  std::vector<uint8_t> scratch_;
};

class Node {
 public:
  virtual ~Node() = default;
  // Subscribe, advertise and set timers here; called once, with host time already set.
  virtual void start(NodeContext& ctx) = 0;
};

// Builds a node from its config section (and, for shared sections such as `cell`, the whole
// profile); throws ConfigError on a bad key.
using NodeFactory = std::function<std::unique_ptr<Node>(const Config& section, const Config& profile)>;

struct NodeSpec {
  std::string name;  // service name, also its config section and STATUS name
  NodeFactory make;
};

}  // namespace tandem
