// Log replay: determinism, and regression against the committed live recording.
#include "regression.hpp"
#include "test_support.hpp"

#include <tandem/channels.hpp>
#include <tandem/log_io.hpp>
#include <tandem/rng.hpp>

#include <catch2/catch.hpp>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>

using namespace tandem;
using namespace tandem::test;

namespace {

std::string read_bytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

ReplaySummary replay(const std::string& in, const std::string& out, const std::string& nodes = "ekf,wheel_odometry") {
  ReplayOptions o;
  o.in = in;
  o.out = out;
  o.config = sim_profile();
  o.nodes = nodes;
  return replay_log(o);
}

const std::string kLiveLog = TANDEM_SOURCE_DIR "/logs/dynamic_live.lcm";

}  // namespace

TEST_CASE("replay: two replays of the same log give byte-identical output") {
  const std::string a = out_path("replay_a.lcm"), b = out_path("replay_b.lcm");
  const ReplaySummary s = replay(kLiveLog, a);
  replay(kLiveLog, b);
  CHECK(s.events_out > 10000);
  const std::string ba = read_bytes(a), bb = read_bytes(b);
  CHECK(ba.size() > 1000000);
  CHECK(ba == bb);
}

TEST_CASE("replay: recorded outputs of replayed nodes are replaced, not doubled") {
  // replaying the replay's output again must give the same number of EKF_STATE events
  const std::string a = out_path("replay_once.lcm"), b = out_path("replay_twice.lcm");
  replay(kLiveLog, a);
  replay(a, b);
  auto count = [](const std::string& log, const std::string& ch) {
    int64_t n = 0;
    read_log(log, [&](const LogEvent& e) { n += e.channel == ch; });
    return n;
  };
  CHECK(count(a, channel::kEkfState) == count(a, channel::kImu));
  CHECK(count(b, channel::kEkfState) == count(a, channel::kEkfState));
  CHECK(read_bytes(a).size() == read_bytes(b).size());
}

TEST_CASE("regression: replaying logs/dynamic_live.lcm through ekf and wheel_odometry keeps its metrics") {
  // the same check as `tandem regress logs/dynamic_live.lcm` (tools/regression.hpp)
  const LogCheck c = check_log(kLiveLog, sim_profile(), {});
  CHECK(c.nodes == "ekf,wheel_odometry");
  for (const MetricCheck& m : c.checks) {
    INFO(m.metric.key << ": expected " << m.metric.expected << " ± " << m.metric.tolerance << ", got " << m.got);
    CHECK(m.ok);
  }
  CHECK(c.checks.size() >= 6);
}

TEST_CASE("eval on a log without GROUND_TRUTH (a real run) gives counts and rates, no errors") {
  // the replay's output less GROUND_TRUTH
  const std::string with = out_path("eval_with_gt.lcm"), without = out_path("eval_without_gt.lcm");
  replay(kLiveLog, with);
  {
    LogWriter w(without);
    read_log(with, [&](const LogEvent& e) {
      if (e.channel != channel::kGroundTruth) w.write(e.channel, e.data, e.timestamp);
    });
  }
  const EvalReport r = evaluate_log(without);
  CHECK_FALSE(r.has_ground_truth);
  const auto ekf = metrics(r, channel::kEkfState);
  CHECK(ekf.count == metrics(evaluate_log(with), channel::kEkfState).count);
  CHECK(ekf.rate_hz == Approx(200).margin(1));
  CHECK(std::isnan(ekf.rmse));
  CHECK(to_json(r).find("\"rmse\": null") != std::string::npos);
  CHECK(to_table(r).find("counts and rates only") != std::string::npos);
}

TEST_CASE("replay of 100 byte-flip variants of the live log: no hang, every undamaged event, damage reported") {
  std::ifstream f(kLiveLog, std::ios::binary);
  const std::vector<char> original((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  const ReplaySummary clean = replay(kLiveLog, out_path("flip_clean.lcm"));
  Rng rng(42);
  int64_t fewest = clean.events_in, reported = 0;
  double slowest = 0;
  for (int v = 0; v < 100; ++v) {
    std::vector<char> bytes = original;
    const size_t pos = static_cast<size_t>(rng.uniform(0, static_cast<double>(bytes.size() - 1)));
    bytes[pos] = static_cast<char>(bytes[pos] ^ (v % 2 ? 1 << rng.index(8) : 0xFF));
    const std::string in = out_path("flip_in.lcm"), out = out_path("flip_out.lcm");
    std::ofstream(in, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    std::filesystem::remove(out);
    const auto t0 = std::chrono::steady_clock::now();
    const ReplaySummary s = replay(in, out);
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    INFO("variant " << v << ": byte " << pos << ", " << s.events_in << " events, " << s.read.bytes_skipped
                    << " bytes skipped, " << s.time_outliers << " time outliers");
    CHECK(wall < 5.0);
    // one flipped byte damages at most one event (a header: that event is skipped, the reader
    // resynchronises on the next)
    CHECK(s.events_in >= clean.events_in - 1);
    CHECK(s.read.bytes_skipped < 200000);
    if (s.events_in < clean.events_in) CHECK(s.read.bytes_skipped > 0);  // never lost silently
    fewest = std::min(fewest, s.events_in);
    reported += s.read.damaged() || s.time_outliers > 0;
    slowest = std::max(slowest, wall);
  }
  std::printf("byte flips: 100 variants, fewest events %lld of %lld, %lld with damage reported, slowest %.2f s\n",
              static_cast<long long>(fewest), static_cast<long long>(clean.events_in), static_cast<long long>(reported),
              slowest);
}

TEST_CASE("a header with a huge length field costs one event, not the rest of the log") {
  std::ifstream f(kLiveLog, std::ios::binary);
  std::vector<char> bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  // the data length of the event about half-way: 0x7ffffff0
  size_t pos = bytes.size() / 2;
  while (!(static_cast<uint8_t>(bytes[pos]) == 0xED && static_cast<uint8_t>(bytes[pos + 1]) == 0xA1 &&
           static_cast<uint8_t>(bytes[pos + 2]) == 0xDA && static_cast<uint8_t>(bytes[pos + 3]) == 0x01))
    ++pos;
  const char huge[4] = {0x7f, static_cast<char>(0xff), static_cast<char>(0xff), static_cast<char>(0xf0)};
  std::copy(huge, huge + 4, bytes.begin() + static_cast<long>(pos + 24));
  const std::string in = out_path("huge_len.lcm");
  std::ofstream(in, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  LogReadStats st;
  int64_t n = 0;
  const auto t0 = std::chrono::steady_clock::now();
  read_log(
      in, [&](const LogEvent&) { ++n; }, &st);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  int64_t clean = 0;
  read_log(kLiveLog, [&](const LogEvent&) { ++clean; });
  CHECK(n == clean - 1);
  CHECK(st.damaged_regions == 1);
  CHECK(wall < 1.0);
}
