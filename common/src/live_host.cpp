#include "tandem/live_host.hpp"

#include <tandem/channels.hpp>

#include <spdlog/spdlog.h>

#include <poll.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <stdexcept>

namespace tandem {

Utime wall_utime() {
  using namespace std::chrono;
  return duration_cast<microseconds>(system_clock::now().time_since_epoch()).count();
}

class LiveHost::Context : public NodeContext {
 public:
  Context(LiveHost& host, std::string name) : NodeContext(std::move(name)), host_(host) {}
  Utime now() const override { return wall_utime(); }
  void every(Utime period, std::function<void(Utime)> fn) override {
    if (period <= 0) throw std::invalid_argument("timer period must be positive");
    host_.add_timer(this, wall_utime() + period, period, std::move(fn));
  }
  void at(Utime when, std::function<void(Utime)> fn) override { host_.add_timer(this, when, 0, std::move(fn)); }
  int watch_fd(int fd, std::function<void(Utime)> on_ready) override {
    return host_.add_watch(fd, this, std::move(on_ready));
  }
  void unwatch_fd(int id) override { host_.remove_watch(id); }

 protected:
  void publish_raw(std::string_view channel, const std::vector<uint8_t>& bytes) override {
    if (host_.lcm_.publish(std::string(channel), bytes.data(), static_cast<unsigned>(bytes.size())) != 0) {
      status().count("publish_error");
    }
  }
  void subscribe_raw(const std::string& channel, std::function<void(const uint8_t*, size_t)> fn) override {
    auto& subs = host_.subscribers_[channel];
    if (subs.empty()) {
      // LCM keeps 30 messages per subscription by default and drops the rest unseen: a node
      // descheduled for 150 ms at 200 Hz would lose data. Room for ~5 s of any 200 Hz stream,
      // a few camera frames (300 KB each).
      lcm::Subscription* s = host_.lcm_.subscribe(channel, &LiveHost::on_message, &host_);
      if (s) s->setQueueCapacity(channel == channel::kCameraImage ? 8 : 1000);
    }
    subs.push_back(std::move(fn));
  }

 private:
  LiveHost& host_;
};

LiveHost::LiveHost(const std::string& lcm_url) : lcm_(lcm_url) {
  if (!lcm_.good()) throw std::runtime_error("cannot open LCM URL '" + lcm_url + "'");
}

LiveHost::~LiveHost() = default;

void LiveHost::add_node(const std::string& name, std::unique_ptr<Node> node) {
  add(std::make_unique<Context>(*this, name), std::move(node));
}

void LiveHost::on_message(const lcm::ReceiveBuffer* rbuf, const std::string& channel) {
  auto it = subscribers_.find(channel);
  if (it == subscribers_.end()) return;
  for (auto& fn : it->second) fn(static_cast<const uint8_t*>(rbuf->data), rbuf->data_size);
}

void LiveHost::add_timer(NodeContext* ctx, Utime due, Utime period, std::function<void(Utime)> fn) {
  timers_.push_back(Timer{due, seq_++, period, ctx, std::make_shared<std::function<void(Utime)>>(std::move(fn))});
  std::push_heap(timers_.begin(), timers_.end(), Later{});
}

int LiveHost::add_watch(int fd, NodeContext* ctx, std::function<void(Utime)> fn) {
  if (fd < 0) throw std::invalid_argument("watch_fd: negative file descriptor");
  const int id = next_watch_id_++;
  watches_.push_back(FdWatch{id, fd, ctx, std::make_shared<std::function<void(Utime)>>(std::move(fn))});
  return id;
}

void LiveHost::remove_watch(int id) {
  watches_.erase(std::remove_if(watches_.begin(), watches_.end(), [id](const FdWatch& w) { return w.id == id; }),
                 watches_.end());
}

int LiveHost::wait_and_handle(int timeout_ms) {
  if (watches_.empty()) return lcm_.handleTimeout(timeout_ms);
  std::vector<pollfd> fds;
  fds.reserve(watches_.size() + 1);
  fds.push_back(pollfd{lcm_.getFileno(), POLLIN, 0});
  for (const FdWatch& w : watches_) fds.push_back(pollfd{w.fd, POLLIN, 0});
  const std::vector<FdWatch> polled = watches_;  // callbacks may watch or unwatch
  if (::poll(fds.data(), fds.size(), timeout_ms) < 0) return errno == EINTR ? 0 : -1;
  for (size_t i = 0; i < polled.size(); ++i) {
    if (fds[i + 1].revents == 0) continue;
    const int id = polled[i].id;
    if (std::none_of(watches_.begin(), watches_.end(), [id](const FdWatch& w) { return w.id == id; })) continue;
    polled[i].ctx->guarded("fd_handler_error", "device read", [&] { (*polled[i].fn)(wall_utime()); });
  }
  if (fds[0].revents != 0) return lcm_.handleTimeout(0);
  return 0;
}

int LiveHost::run(const std::atomic<bool>& stop) {
  start_nodes();
  while (!stop.load()) {
    Utime now = wall_utime();
    while (!timers_.empty() && timers_.front().due <= now) {
      std::pop_heap(timers_.begin(), timers_.end(), Later{});
      Timer t = timers_.back();
      timers_.pop_back();
      if (!t.ctx->guarded("timer_error", "timer", [&] { (*t.fn)(now); }))
        spdlog::error("{}: {}", t.ctx->status().service(), t.ctx->status().to_message(now).message);
      if (t.period > 0) {
        // Keep the cadence; if we fell far behind, skip ahead rather than burst.
        Utime next = t.due + t.period;
        if (next < now - 10 * t.period) next = now + t.period;
        t.due = next;
        timers_.push_back(t);
        std::push_heap(timers_.begin(), timers_.end(), Later{});
      }
      now = wall_utime();
    }
    int timeout_ms = 100;
    if (!timers_.empty()) {
      Utime wait = timers_.front().due - wall_utime();
      timeout_ms = static_cast<int>(std::clamp<Utime>((wait + 999) / 1000, 0, 100));
    }
    if (wait_and_handle(timeout_ms) < 0) {
      if (stop.load()) break;  // interrupted by the stop signal
      spdlog::error("LCM handle failed");
      return 1;
    }
  }
  return 0;
}

}  // namespace tandem
