// The live host's I/O seam: file descriptors watched beside the bus and the timers (memq://: an
// in-process LCM, no network needed).
#include <tandem/channels.hpp>
#include <tandem/live_host.hpp>
#include <tandem/loop_host.hpp>

#include <catch2/catch.hpp>

#include <unistd.h>

#include <atomic>
#include <stdexcept>
#include <string>
#include <vector>

namespace {

struct Pipe {
  int fd[2] = {-1, -1};
  Pipe() { REQUIRE(::pipe(fd) == 0); }
  ~Pipe() {
    if (fd[0] >= 0) ::close(fd[0]);
    if (fd[1] >= 0) ::close(fd[1]);
  }
};

// Writes one byte to a pipe every 10 ms from a timer and reads them through watch_fd; after
// `unwatch_after` reads it unwatches, after `throw_at` it throws from the callback.
class PipeReader : public tandem::Node {
 public:
  PipeReader(Pipe& p, std::atomic<bool>& stop, int unwatch_after, int throw_at)
      : pipe_(p), stop_(stop), unwatch_after_(unwatch_after), throw_at_(throw_at) {}
  void start(tandem::NodeContext& ctx) override {
    ctx_ = &ctx;
    id_ = ctx.watch_fd(pipe_.fd[0], [this](tandem::Utime now) {
      char c;
      REQUIRE(::read(pipe_.fd[0], &c, 1) == 1);
      received += c;
      stamps_ok = stamps_ok && now > 0;
      if (static_cast<int>(received.size()) == throw_at_) throw std::runtime_error("device gone");
      if (static_cast<int>(received.size()) == unwatch_after_) ctx_->unwatch_fd(id_);
    });
    ctx.every(10'000, [this](tandem::Utime) {
      const char c = static_cast<char>('a' + written_ % 26);
      REQUIRE(::write(pipe_.fd[1], &c, 1) == 1);
      if (++written_ >= 8) stop_ = true;
    });
  }
  std::string received;
  bool stamps_ok = true;
  tandem::NodeContext* ctx_ = nullptr;

 private:
  Pipe& pipe_;
  std::atomic<bool>& stop_;
  int unwatch_after_, throw_at_;
  int id_ = -1;
  int written_ = 0;
};

}  // namespace

// Runs a PipeReader (unwatch after / throw at) alone in a live host until it stops it; the
// reader stays with the returned host.
struct ReaderRun {
  Pipe p;
  std::atomic<bool> stop{false};
  tandem::LiveHost host{"memq://"};
  PipeReader* reader = nullptr;
  ReaderRun(int unwatch_after, int throw_at) {
    auto node = std::make_unique<PipeReader>(p, stop, unwatch_after, throw_at);
    reader = node.get();
    host.add_node("reader", std::move(node));
    REQUIRE(host.run(stop) == 0);
  }
};

TEST_CASE("live host: a watched fd's bytes reach the node on the host's thread, in order", "[live_host]") {
  ReaderRun run(100, -1);
  PipeReader* reader = run.reader;
  // the 8th byte is written as the stop is set: 7 or 8 are read
  CHECK(reader->received.substr(0, 7) == "abcdefg");
  CHECK(reader->stamps_ok);
}

TEST_CASE("live host: unwatch_fd from inside the callback stops delivery", "[live_host]") {
  ReaderRun run(3, -1);
  CHECK(run.reader->received == "abc");
}

TEST_CASE("live host: a failing fd callback is counted and reported, the host goes on", "[live_host]") {
  ReaderRun run(100, 2);
  PipeReader* reader = run.reader;
  CHECK(reader->received.size() >= 7);
  const tandem::status_t s = reader->ctx_->status().to_message(0);
  CHECK(s.state == tandem::status_t::DEGRADED);
  CHECK(std::string(s.message).find("device gone") != std::string::npos);
}

TEST_CASE("loop host: a node that watches an fd is refused with a clear error", "[live_host]") {
  Pipe p;
  std::atomic<bool> stop{false};
  tandem::LoopHost host;
  host.add_node("reader", std::make_unique<PipeReader>(p, stop, 100, -1));
  CHECK_THROWS_WITH(host.start(0), Catch::Contains("no file descriptors"));
}

namespace {
// A timer that throws on its 3rd call and a one-shot that throws; stops the live host after 8 ticks.
class FailingTimers : public tandem::Node {
 public:
  explicit FailingTimers(std::atomic<bool>* stop) : stop_(stop) {}
  void start(tandem::NodeContext& ctx) override {
    ctx_ = &ctx;
    ctx.every(10'000, [this](tandem::Utime) {
      if (++ticks == 3) throw std::runtime_error("tick three");
      if (ticks >= 8 && stop_) *stop_ = true;
    });
    ctx.at(ctx.now() + 25'000, [](tandem::Utime) { throw std::runtime_error("one-shot"); });
  }
  int ticks = 0;
  tandem::NodeContext* ctx_ = nullptr;

 private:
  std::atomic<bool>* stop_;
};
void check_failed_timers(const FailingTimers& n) {
  CHECK(n.ticks >= 8);  // the timer went on after it threw
  CHECK(n.ctx_->status().counter("timer_error") == 2);
  const tandem::status_t s = n.ctx_->status().to_message(0);
  CHECK(s.state == tandem::status_t::DEGRADED);
  CHECK(std::string(s.message).find("timer failed: ") == 0);
}
}  // namespace

TEST_CASE("live and loop host: a timer that throws is counted and reported the same way, its ticks go on",
          "[live_host]") {
  std::atomic<bool> stop{false};
  auto live_node = std::make_unique<FailingTimers>(&stop);
  const FailingTimers* live = live_node.get();
  tandem::LiveHost live_host("memq://");
  live_host.add_node("timers", std::move(live_node));
  REQUIRE(live_host.run(stop) == 0);
  check_failed_timers(*live);

  auto loop_node = std::make_unique<FailingTimers>(nullptr);
  const FailingTimers* loop = loop_node.get();
  tandem::LoopHost loop_host;
  loop_host.add_node("timers", std::move(loop_node));
  loop_host.start(1'000'000);
  loop_host.run_until(1'100'000);
  check_failed_timers(*loop);
  CHECK(loop->ticks == 10);
}

namespace {
// Sets itself OK on every report (as device nodes do) and throws from the handler of its input.
class SaysOkOnReport : public tandem::Node {
 public:
  void start(tandem::NodeContext& ctx) override {
    ctx.status().on_report([](tandem::StatusCounters& st) { st.set_state(tandem::status_t::OK, "fine"); });
    ctx.subscribe<tandem::status_t>("POKE", [](const tandem::status_t&) { throw std::runtime_error("bad poke"); });
  }
};
}  // namespace

TEST_CASE("a handler failure shows on the next heartbeat even from a node that sets itself OK on every report",
          "[live_host]") {
  tandem::LoopHost host;
  host.add_node("ok_sayer", std::make_unique<SaysOkOnReport>());
  std::vector<tandem::status_t> beats;
  host.set_tap([&](const std::string& ch, const std::vector<uint8_t>& b, tandem::Utime) {
    if (ch != tandem::channel::kStatus) return;
    tandem::status_t m;
    REQUIRE(m.decode(b.data(), 0, static_cast<int>(b.size())) > 0);
    beats.push_back(m);
  });
  host.start(1'000'000);
  host.run_until(2'100'000);  // one heartbeat: OK
  tandem::status_t poke{};    // lcm types leave their numbers uninitialised otherwise
  poke.service = "test";
  std::vector<uint8_t> bytes(static_cast<size_t>(poke.getEncodedSize()));
  poke.encode(bytes.data(), 0, static_cast<int>(bytes.size()));
  host.push("POKE", bytes, 2'500'000);
  host.run_until(4'100'000);  // the heartbeat after the failure, then one more
  REQUIRE(beats.size() == 3);
  CHECK(beats[0].state == tandem::status_t::OK);
  CHECK(beats[1].state == tandem::status_t::DEGRADED);
  CHECK(std::string(beats[1].message).find("bad poke") != std::string::npos);
  CHECK(beats[2].state == tandem::status_t::OK);  // then the node's own state again
  CHECK(host.status_of("ok_sayer")->counter("handler_error") == 1);
}
