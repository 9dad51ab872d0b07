#include "tandem/loop_host.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace tandem {

class LoopHost::Context : public NodeContext {
 public:
  Context(LoopHost& host, std::string name) : NodeContext(std::move(name)), host_(host) {}
  Utime now() const override { return host_.now_; }
  void every(Utime period, std::function<void(Utime)> fn) override {
    if (period <= 0) throw std::invalid_argument("timer period must be positive");
    auto tick = std::make_shared<std::function<void(Utime)>>();
    *tick = [this, period, fn, tick_weak = std::weak_ptr<std::function<void(Utime)>>(tick)](Utime due) {
      guarded("timer_error", "timer", [&] { fn(host_.now_); });
      auto self = tick_weak.lock();
      if (self) host_.schedule(due + period, [self, due, period] { (*self)(due + period); });
    };
    timers_.push_back(tick);
    Utime first = host_.now_ + period;
    host_.schedule(first, [tick, first] { (*tick)(first); });
  }
  void at(Utime when, std::function<void(Utime)> fn) override {
    host_.schedule(std::max(when, host_.now_),
                   [this, fn] { guarded("timer_error", "timer", [&] { fn(host_.now_); }); });
  }

 protected:
  void publish_raw(std::string_view channel, const std::vector<uint8_t>& bytes) override {
    // a node publishes one or two channels: the last one's number is kept, no hash per message
    if (last_number_ < 0 || channel != last_channel_) {
      last_channel_ = channel;
      last_number_ = host_.channel_id(last_channel_);
    }
    host_.publish_from(last_number_, bytes);
  }
  void subscribe_raw(const std::string& channel, std::function<void(const uint8_t*, size_t)> fn) override {
    host_.subscribers_[static_cast<size_t>(host_.channel_id(channel))].push_back(std::move(fn));
  }

 private:
  LoopHost& host_;
  std::string last_channel_;
  int32_t last_number_ = -1;
  std::vector<std::shared_ptr<std::function<void(Utime)>>> timers_;
};

LoopHost::LoopHost() = default;
LoopHost::~LoopHost() = default;

void LoopHost::add_node(const std::string& name, std::unique_ptr<Node> node) {
  if (started_) throw std::logic_error("add_node after start");
  add(std::make_unique<Context>(*this, name), std::move(node));
}

void LoopHost::start(Utime t0) {
  now_ = t0;
  started_ = true;
  start_nodes();
}

void LoopHost::schedule(Utime time, std::function<void()> fn) {
  Callback c;
  c.time = time;
  c.seq = seq_++;
  c.fn = std::move(fn);
  callbacks_.push_back(std::move(c));
  std::push_heap(callbacks_.begin(), callbacks_.end(), Later{});
}

int32_t LoopHost::channel_id(const std::string& channel) {
  auto it = channel_ids_.find(channel);
  if (it != channel_ids_.end()) return it->second;
  const auto id = static_cast<int32_t>(channel_names_.size());
  channel_ids_.emplace(channel, id);
  channel_names_.push_back(channel);
  subscribers_.emplace_back();
  return id;
}

void LoopHost::publish_from(int32_t channel, const std::vector<uint8_t>& bytes) {
  // Nothing queued and nobody subscribed: its delivery would be the next one and only the tap's,
  // at this time (messages are delivered in the order published, at the time published), so
  // the tap has it now, from the publisher's buffer: no copy, no queue. A replay's outputs
  // (EKF_STATE, WHEEL_ODOMETRY, STATUS) all go this way.
  if (messages_.empty() && subscribers_[static_cast<size_t>(channel)].empty()) {
    ++seq_;  // the sequence number it would have had
    if (tap_) tap_(channel_names_[static_cast<size_t>(channel)], bytes, now_);
    return;
  }
  publish_from(channel, bytes.data(), bytes.size());
}

void LoopHost::publish_from(int32_t channel, const uint8_t* data, size_t size) {
  uint32_t slot;
  if (!free_payloads_.empty()) {
    slot = free_payloads_.back();
    free_payloads_.pop_back();
  } else {
    slot = static_cast<uint32_t>(payloads_.size());
    payloads_.emplace_back();
  }
  payloads_[slot].assign(data, data + size);
  messages_.push_back(Message{now_, seq_++, channel, slot});
}

void LoopHost::deliver(int32_t channel, uint32_t payload) {
  deliver_bytes(channel, payloads_[payload]);  // a deque: the buffer stays put while others are added
  free_payloads_.push_back(payload);
}

void LoopHost::deliver_bytes(int32_t channel, const std::vector<uint8_t>& bytes) {
  if (tap_) tap_(channel_names_[static_cast<size_t>(channel)], bytes, now_);
  // by index: a subscriber may subscribe or publish (new channels) while this runs
  const size_t n = subscribers_[static_cast<size_t>(channel)].size();
  for (size_t i = 0; i < n; ++i) subscribers_[static_cast<size_t>(channel)][i](bytes.data(), bytes.size());
}

void LoopHost::push(const std::string& channel, const uint8_t* data, size_t size, Utime time) {
  run_until(std::max(time, now_));
  publish_from(channel, data, size);
}

void LoopHost::push(int32_t channel, const std::vector<uint8_t>& bytes, Utime time) {
  if (channel < 0 || static_cast<size_t>(channel) >= channel_names_.size())
    throw std::out_of_range("LoopHost::push: no channel number " + std::to_string(channel));
  run_until(std::max(time, now_));
  // run_until has delivered every message (all are at times <= now): queued, this one would be
  // the next delivery anyway (callbacks left are later), so it is delivered now, from `bytes`
  if (!messages_.empty()) return publish_from(channel, bytes.data(), bytes.size());
  ++seq_;  // the sequence number it would have had
  deliver_bytes(channel, bytes);
}

void LoopHost::run_until(Utime t) {
  for (;;) {
    const bool have_msg = !messages_.empty(), have_cb = !callbacks_.empty();
    if (!have_msg && !have_cb) break;
    // the earlier of the two queues' heads by (time, seq)
    bool msg = have_msg;
    if (have_msg && have_cb) {
      const Message& m = messages_.front();
      const Callback& c = callbacks_.front();
      msg = m.time != c.time ? m.time < c.time : m.seq < c.seq;
    }
    const Utime time = msg ? messages_.front().time : callbacks_.front().time;
    if (time > t) break;
    if (time > now_) now_ = time;
    if (msg) {
      const Message m = messages_.front();
      messages_.pop_front();
      deliver(m.channel, m.payload);
    } else {
      std::pop_heap(callbacks_.begin(), callbacks_.end(), Later{});
      Callback c = std::move(callbacks_.back());
      callbacks_.pop_back();
      c.fn();
    }
  }
  if (t > now_) now_ = t;
}

void LoopHost::drain() { run_until(now_); }

std::set<std::string> LoopHost::advertised() const {
  std::set<std::string> out;
  for (const auto& c : contexts())
    for (const auto& ch : c->advertised()) out.insert(ch);
  return out;
}

std::vector<std::pair<std::string, std::vector<std::string>>> LoopHost::starved() const {
  std::vector<std::pair<std::string, std::vector<std::string>>> out;
  for (const auto& c : contexts())
    if (!c->subscribed().empty() && c->status().in() == 0 && c->status().dropped_bad_input() == 0)
      out.emplace_back(c->status().service(), c->subscribed());
  return out;
}

const StatusCounters* LoopHost::status_of(const std::string& name) const {
  for (const auto& c : contexts())
    if (c->status().service() == name) return &c->status();
  return nullptr;
}

}  // namespace tandem
