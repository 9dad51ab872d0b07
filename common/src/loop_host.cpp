#include "tandem/loop_host.hpp"

#include <tandem/channels.hpp>

#include <spdlog/spdlog.h>

namespace tandem {

class LoopHost::Context : public NodeContext {
 public:
  Context(LoopHost& host, std::string name) : NodeContext(std::move(name)), host_(host) {}
  Utime now() const override { return host_.now_; }
  void every(Utime period, std::function<void(Utime)> fn) override {
    if (period <= 0) throw std::invalid_argument("timer period must be positive");
    auto tick = std::make_shared<std::function<void(Utime)>>();
    *tick = [this, period, fn, tick_weak = std::weak_ptr<std::function<void(Utime)>>(tick)](Utime due) {
      fn(host_.now_);
      auto self = tick_weak.lock();
      if (self) host_.schedule(due + period, [self, due, period] { (*self)(due + period); });
    };
    timers_.push_back(tick);
    Utime first = host_.now_ + period;
    host_.schedule(first, [tick, first] { (*tick)(first); });
  }
  void at(Utime when, std::function<void(Utime)> fn) override {
    host_.schedule(std::max(when, host_.now_), [this, fn] { fn(host_.now_); });
  }

 protected:
  void publish_raw(const std::string& channel, std::vector<uint8_t> bytes) override {
    host_.publish_from(channel, std::move(bytes));
  }
  void subscribe_raw(const std::string& channel, std::function<void(const uint8_t*, size_t)> fn) override {
    host_.subscribers_[channel].push_back(std::move(fn));
  }

 private:
  LoopHost& host_;
  std::vector<std::shared_ptr<std::function<void(Utime)>>> timers_;
};

LoopHost::LoopHost() = default;
LoopHost::~LoopHost() = default;

void LoopHost::add_node(const std::string& name, std::unique_ptr<Node> node) {
  if (started_) throw std::logic_error("add_node after start");
  contexts_.push_back(std::make_unique<Context>(*this, name));
  nodes_.push_back(std::move(node));
}

void LoopHost::start(Utime t0) {
  now_ = t0;
  started_ = true;
  for (size_t i = 0; i < nodes_.size(); ++i) {
    Context* ctx = contexts_[i].get();
    nodes_[i]->start(*ctx);
    ctx->every(kMicrosPerSecond, [this, ctx](Utime t) {
      status_t m = ctx->status().report(t);
      std::vector<uint8_t> bytes(static_cast<size_t>(m.getEncodedSize()));
      m.encode(bytes.data(), 0, static_cast<int>(bytes.size()));
      publish_from(channel::kStatus, std::move(bytes));
    });
  }
}

void LoopHost::schedule(Utime time, std::function<void()> fn) { queue_.push(Event{time, seq_++, std::move(fn)}); }

void LoopHost::deliver(const std::string& channel, const std::vector<uint8_t>& bytes) {
  if (tap_) tap_(channel, bytes, now_);
  auto it = subscribers_.find(channel);
  if (it == subscribers_.end()) return;
  for (auto& fn : it->second) fn(bytes.data(), bytes.size());
}

void LoopHost::publish_from(const std::string& channel, std::vector<uint8_t> bytes) {
  auto shared = std::make_shared<std::vector<uint8_t>>(std::move(bytes));
  schedule(now_, [this, channel, shared] { deliver(channel, *shared); });
}

void LoopHost::push(const std::string& channel, std::vector<uint8_t> bytes, Utime time) {
  run_until(std::max(time, now_));
  publish_from(channel, std::move(bytes));
}

void LoopHost::run_event(const Event& e) {
  if (e.time > now_) now_ = e.time;
  e.fn();
}

void LoopHost::run_until(Utime t) {
  while (!queue_.empty() && queue_.top().time <= t) {
    Event e = queue_.top();
    queue_.pop();
    run_event(e);
  }
  if (t > now_) now_ = t;
}

void LoopHost::drain() { run_until(now_); }

std::set<std::string> LoopHost::advertised() const {
  std::set<std::string> out;
  for (const auto& c : contexts_)
    for (const auto& ch : c->advertised()) out.insert(ch);
  return out;
}

const StatusCounters* LoopHost::status_of(const std::string& name) const {
  for (const auto& c : contexts_)
    if (c->status().service() == name) return &c->status();
  return nullptr;
}

}  // namespace tandem
