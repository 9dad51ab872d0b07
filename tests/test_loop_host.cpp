// LoopHost: ordering by (time, sequence), timers, STATUS heartbeat, bad bytes counted.
#include <tandem/channels.hpp>
#include <tandem/image_t.hpp>
#include <tandem/loop_host.hpp>
#include <tandem/mobile_command_t.hpp>

#include <catch2/catch.hpp>

using namespace tandem;

namespace {
class Echo : public Node {
 public:
  std::vector<std::pair<Utime, bool>> seen;
  int ticks = 0;
  void start(NodeContext& ctx) override {
    ctx.advertise("OUT");
    ctx.subscribe<mobile_command_t>("IN", [this, &ctx](const mobile_command_t& m) {
      seen.push_back({ctx.now(), m.stop});
      ctx.publish("OUT", m);
    });
    ctx.every(100000, [this](Utime) { ++ticks; });
  }
};
std::vector<uint8_t> encode(const mobile_command_t& m) {
  std::vector<uint8_t> b(m.getEncodedSize());
  m.encode(b.data(), 0, static_cast<int>(b.size()));
  return b;
}
}  // namespace

TEST_CASE("loop host: events in time order, time never goes back, heartbeat at 1 Hz") {
  LoopHost host;
  auto echo = std::make_unique<Echo>();
  Echo* e = echo.get();
  host.add_node("echo", std::move(echo));
  std::vector<std::string> tapped;
  host.set_tap([&](const std::string& ch, const std::vector<uint8_t>&, Utime) { tapped.push_back(ch); });
  host.start(1000000);
  mobile_command_t m{};
  m.utime = 1500000;
  m.stop = true;
  host.push("IN", encode(m), 1500000);
  host.push("IN", encode(m), 1200000);  // late: delivered at the current time, not before it
  host.push("IN", {1, 2, 3}, 1600000);  // undecodable
  host.run_until(3000000);
  REQUIRE(e->seen.size() == 2);
  CHECK(e->seen[0].first == 1500000);
  CHECK(e->seen[1].first == 1500000);
  CHECK(e->ticks == 20);
  CHECK(host.status_of("echo")->dropped_bad_input() == 1);
  CHECK(host.status_of("echo")->in() == 2);
  CHECK(std::count(tapped.begin(), tapped.end(), std::string(channel::kStatus)) == 2);
  CHECK(std::count(tapped.begin(), tapped.end(), std::string("OUT")) == 2);
  CHECK(host.advertised().count("OUT") == 1);
}

TEST_CASE("loop host: push by channel number (delivered straight away) gives what push by name (queued) gives") {
  // the same inputs, with timers and the node's outputs in between, through both kinds of push
  auto run = [](bool by_number) {
    LoopHost host;
    host.add_node("echo", std::make_unique<Echo>());
    std::vector<std::pair<std::string, Utime>> tapped;
    host.set_tap([&](const std::string& ch, const std::vector<uint8_t>&, Utime t) { tapped.push_back({ch, t}); });
    host.start(1000000);
    const int32_t in = host.channel_number("IN");
    mobile_command_t m{};
    for (int i = 0; i < 50; ++i) {
      m.utime = 1000000 + 37000 * (i % 17 == 3 ? i - 2 : i);  // some late
      m.stop = i % 2;
      const std::vector<uint8_t> b = i % 13 == 5 ? std::vector<uint8_t>{1, 2} : encode(m);  // some undecodable
      if (by_number)
        host.push(in, b, m.utime);
      else
        host.push("IN", b, m.utime);
    }
    host.drain();
    return std::make_pair(tapped, host.status_of("echo")->in());
  };
  const auto queued = run(false), direct = run(true);
  CHECK(queued.first.size() > 60);  // inputs, outputs, heartbeats
  CHECK(queued.second == 46);
  CHECK(direct.first == queued.first);
  CHECK(direct.second == queued.second);
  LoopHost host;
  CHECK_THROWS_AS(host.push(7, std::vector<uint8_t>{1}, 0), std::out_of_range);
}

namespace {
// IN -> MID (subscribed, by Relay) and OUT (nobody's) in the order given; MID -> LAST (nobody's)
class Fork : public Node {
 public:
  explicit Fork(bool out_first) : out_first_(out_first) {}
  void start(NodeContext& ctx) override {
    ctx.subscribe<mobile_command_t>("IN", [this, &ctx](const mobile_command_t& m) {
      if (out_first_) ctx.publish("OUT", m);
      ctx.publish("MID", m);
      if (!out_first_) ctx.publish("OUT", m);
    });
  }

 private:
  bool out_first_;
};
class Relay : public Node {
 public:
  void start(NodeContext& ctx) override {
    ctx.subscribe<mobile_command_t>("MID", [&ctx](const mobile_command_t& m) { ctx.publish("LAST", m); });
  }
};
}  // namespace

TEST_CASE("loop host: a message nobody subscribes to is tapped in publishing order, also behind a queued one") {
  for (const bool out_first : {false, true}) {
    LoopHost host;
    host.add_node("fork", std::make_unique<Fork>(out_first));
    host.add_node("relay", std::make_unique<Relay>());
    std::vector<std::pair<std::string, Utime>> tapped;
    host.set_tap([&](const std::string& ch, const std::vector<uint8_t>& b, Utime t) {
      if (ch != channel::kStatus) tapped.push_back({ch, t});
      CHECK(b.size() == static_cast<size_t>(mobile_command_t{}.getEncodedSize()));
    });
    host.start(1000000);
    mobile_command_t m{};
    m.utime = 1200000;
    host.push(host.channel_number("IN"), encode(m), m.utime);
    host.drain();
    // delivery order is publishing order: OUT queued behind MID (it may not overtake it), LAST behind OUT
    const std::vector<std::pair<std::string, Utime>> expected =
        out_first ? std::vector<std::pair<std::string, Utime>>{{"IN", 1200000},
                                                               {"OUT", 1200000},
                                                               {"MID", 1200000},
                                                               {"LAST", 1200000}}
                  : std::vector<std::pair<std::string, Utime>>{
                        {"IN", 1200000}, {"MID", 1200000}, {"OUT", 1200000}, {"LAST", 1200000}};
    CHECK(tapped == expected);
  }
}

namespace {
class ImageSink : public Node {
 public:
  int images = 0;
  void start(NodeContext& ctx) override {
    ctx.subscribe<image_t>("IMG", [this](const image_t&) { ++images; });
  }
};
}  // namespace

TEST_CASE("loop host: a message whose array length is negative is counted as undecodable, not thrown") {
  LoopHost host;
  auto sink = std::make_unique<ImageSink>();
  ImageSink* s = sink.get();
  host.add_node("sink", std::move(sink));
  host.start(1000000);
  image_t m{};
  m.utime = 1000000;
  std::vector<uint8_t> bytes(static_cast<size_t>(m.getEncodedSize()));
  m.encode(bytes.data(), 0, static_cast<int>(bytes.size()));
  // hash 8, utime 8, width, height, row_stride, pixelformat 4 each: `size` at byte 32
  for (int i = 32; i < 36; ++i) bytes[i] = 0xFF;  // size = -1: LCM's decode resizes first
  host.push("IMG", bytes, 1100000);
  CHECK_NOTHROW(host.run_until(1200000));
  CHECK(s->images == 0);
  CHECK(host.status_of("sink")->dropped_bad_input() == 1);
}

TEST_CASE("STATUS watchdog: a node whose output stops, or whose inputs are all rejected, says so") {
  StatusCounters s("n");
  Utime t = 1'000'000;
  s.set_state(status_t::OK, "running");
  for (int i = 0; i < 5; ++i) {  // outputs flowing
    s.count_out();
    t += 1'000'000;
    CHECK(s.report(t).state == status_t::OK);
  }
  for (int i = 0; i < 2; ++i) CHECK(s.report(t += 1'000'000).state == status_t::OK);  // 2 s quiet: still OK
  status_t m = s.report(t += 1'000'000);                                              // 3 s without output
  CHECK(m.state == status_t::DEGRADED);
  CHECK(m.message.find("no output for 3.0 s") != std::string::npos);
  CHECK(m.message.find("running") != std::string::npos);  // what the node last said is kept
  s.count_out();
  CHECK(s.report(t += 1'000'000).state == status_t::OK);
  // every input rejected
  for (int i = 0; i < 4; ++i) {
    s.count_in();
    s.drop_bad_input("IMU: time far ahead");
    s.count_out();
    m = s.report(t += 1'000'000);
  }
  CHECK(m.state == status_t::DEGRADED);
  CHECK(m.message.find("all inputs rejected") != std::string::npos);
  CHECK(m.message.find("IMU: time far ahead") != std::string::npos);
  s.count_in();  // one accepted again
  CHECK(s.report(t += 1'000'000).state == status_t::OK);
}
