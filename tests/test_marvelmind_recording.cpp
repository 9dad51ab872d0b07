// The Marvelmind source fed a recording in simulated time: the real ultrasonic node (source:
// marvelmind) with ultrasonic.marvelmind.device naming a regular file reads it paced at the line's
// byte rate from timers (no descriptor), through the offline sim path (tandem_sim's
// run_simulation) beside the EKF. The generated capture fills the 115200-baud line exactly (each
// 100 ms slot: a position of one of the three codes, raw and fused IMU, damage, noise up to 1152
// bytes), so its device time is the line's and the published rate is the packet rate.
#include "marvelmind_generator.hpp"
#include "offline.hpp"
#include "test_support.hpp"

#include <tandem/bounded_decode.hpp>
#include <tandem/channels.hpp>
#include <tandem/ekf_state_t.hpp>
#include <tandem/imu_t.hpp>
#include <tandem/log_io.hpp>
#include <tandem/position_fix_t.hpp>
#include <tandem/status_t.hpp>

#include "ultrasonic/recorded_stream.hpp"

#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>

using namespace tandem;
using namespace tandem::test::marvelmind_gen;

namespace {

constexpr int kBaud = 115200;
constexpr size_t kSlotBytes = kBaud / 10 / 10;  // 100 ms of the line
constexpr int kSlots = 100;                     // 10 s

struct Capture {
  StreamBuilder b{11};
  std::vector<PositionSpec> sent;
};

Capture generate() {
  Capture c;
  StreamBuilder& b = c.b;
  Rng rng(12);
  const uint16_t codes[] = {kPositionCm, kPositionMm, kPositionMm64};
  for (int k = 0; k < kSlots; ++k) {
    const size_t slot_start = b.bytes.size();
    const uint32_t ms = 5000u + 100u * static_cast<uint32_t>(k);  // the slot's start on the device's clock
    PositionSpec s{codes[k % 3], ms, 700 + k % 5, -600 - k % 4, 150 + k % 9, 0x02, 9, 0};  // standing
    if (s.code == kPositionCm) s = {kPositionCm, ms, 70 + k % 2, -60, 15, 0x02, 9, 0};
    b.valid(raw_imu_frame({0, 0, 16384, 1, -2, 3, 0, 0, 0}, ms));
    b.valid(fused_imu_frame({700, -600, 150}, {10000, 0, 0, 0}, {0, 0, 0}, {0, 0, 0}, ms + 10));
    b.damage(rng.index(7), s);
    b.valid(position_frame(s));
    c.sent.push_back(s);
    b.valid(raw_imu_frame({0, 0, 16384, 1, -2, 3, 0, 0, 0}, ms + 50));
    REQUIRE(b.bytes.size() - slot_start < kSlotBytes);
    b.noise(kSlotBytes - (b.bytes.size() - slot_start));  // the rest of the slot's line time
  }
  // a frame cut off by the end of the capture: truncated when the recording ends
  const Bytes last = position_frame(c.sent.back());
  b.bytes.insert(b.bytes.end(), last.begin(), last.begin() + 12);
  ++b.dropped["truncated"];
  return c;
}

struct Run {
  std::vector<position_fix_t> fixes;
  std::vector<imu_t> imus;
  int64_t ekf_states = 0, ekf_running = 0;
  status_t status{};      // the last of ultrasonic
  status_t ekf_status{};  // the last of ekf
  std::vector<uint8_t> log;
  int64_t counter(const std::string& name) const {
    for (int i = 0; i < status.num_counters; ++i)
      if (status.counter_names[size_t(i)] == name) return status.counter_values[size_t(i)];
    return 0;
  }
};

Run simulate(const std::string& capture, const std::string& out, double duration_s) {
  SimOptions o;
  o.config = std::string(TANDEM_SOURCE_DIR) + "/deploy/profiles/sim.yaml";
  o.overrides = {"ultrasonic={source: marvelmind, marvelmind: {device: '" + capture +
                     "', baud: 115200, address: 9, publish_imu: true, "
                     "imu: {accel_per_count: 0.000598550415, gyro_per_count: 0.001, tick_s: 0.001}}}",
                 "ekf.calibration.samples=100"};  // 5 s of the capture's 20 Hz IMU
  o.nodes = "ultrasonic,ekf";
  o.duration_s = duration_s;
  o.out = out;
  run_simulation(o);
  Run r;
  std::ifstream f(out, std::ios::binary);
  r.log.assign(std::istreambuf_iterator<char>(f), {});
  read_log(out, [&](const LogEvent& e) {
    if (e.channel == channel::kUltrasonic) {
      position_fix_t m;
      REQUIRE(decode_bounded(m, e.data.data(), e.data.size()));
      r.fixes.push_back(m);
    } else if (e.channel == channel::kImu) {
      imu_t m;
      REQUIRE(decode_bounded(m, e.data.data(), e.data.size()));
      r.imus.push_back(m);
    } else if (e.channel == channel::kEkfState) {
      ekf_state_t m;
      REQUIRE(decode_bounded(m, e.data.data(), e.data.size()));
      ++r.ekf_states;
      r.ekf_running += m.status == ekf_state_t::RUNNING;
    } else if (e.channel == channel::kStatus) {
      status_t m;
      REQUIRE(decode_bounded(m, e.data.data(), e.data.size()));
      if (m.service == "ultrasonic") r.status = m;
      if (m.service == "ekf") r.ekf_status = m;
    }
  });
  return r;
}

}  // namespace

TEST_CASE("marvelmind recording: a capture in simulated time gives its positions at the packet rate, exactly") {
  const Capture c = generate();
  const std::filesystem::path dir = std::filesystem::path(TANDEM_TEST_OUT) / "marvelmind_recording";
  std::filesystem::create_directories(dir);
  const std::string capture = (dir / "capture.bin").string();
  {
    std::ofstream f(capture, std::ios::binary);
    f.write(reinterpret_cast<const char*>(c.b.bytes.data()), static_cast<std::streamsize>(c.b.bytes.size()));
  }
  REQUIRE(ultrasonic::RecordedStream::is_recording(capture));
  const double capture_s = static_cast<double>(c.b.bytes.size()) / (kBaud / 10.0);
  const Run r = simulate(capture, (dir / "run1.lcmlog").string(), capture_s + 3);

  REQUIRE(r.fixes.size() == c.sent.size());
  for (size_t i = 0; i < c.sent.size(); ++i) {
    const double unit = c.sent[i].code == kPositionCm ? 100.0 : 1000.0;
    const auto& f = r.fixes[i];
    CHECK(f.position[0] == c.sent[i].x / unit);
    CHECK(f.position[1] == c.sent[i].y / unit);
    CHECK(f.position[2] == c.sent[i].z / unit);
    CHECK(f.address == 9);
    CHECK(f.seq == static_cast<int32_t>(i));
    CHECK(f.utime <= f.receive_utime);
  }
  // the rate in simulated time, by delivery and by measurement: the packet rate, 10 Hz
  const double span_receive = to_seconds(r.fixes.back().receive_utime - r.fixes.front().receive_utime);
  const double span_utime = to_seconds(r.fixes.back().utime - r.fixes.front().utime);
  const double rate_receive = static_cast<double>(r.fixes.size() - 1) / span_receive;
  const double rate_utime = static_cast<double>(r.fixes.size() - 1) / span_utime;
  CHECK(rate_receive == Approx(10.0).margin(0.01));
  CHECK(rate_utime == Approx(10.0).margin(0.01));
  for (size_t i = 1; i < r.fixes.size(); ++i) {
    const Utime gap = r.fixes[i].receive_utime - r.fixes[i - 1].receive_utime;
    CHECK(gap >= 95'000);  // 100 ms of the line, read in 5 ms chunks
    CHECK(gap <= 105'000);
  }
  // the first fix is 100 ms of line time plus the slot's packets after the start
  CHECK(r.fixes.front().receive_utime - SimOptions{}.start_utime < 150'000);

  CHECK(static_cast<int64_t>(r.imus.size()) == c.b.raw_imu);
  for (const auto& m : r.imus) CHECK(m.linear_accel[2] == Approx(9.80665).epsilon(1e-9));
  INFO("ekf: " << r.ekf_status.message << " " << r.ekf_states << " states");
  for (int i = 0; i < r.ekf_status.num_counters; ++i)
    UNSCOPED_INFO(r.ekf_status.counter_names[size_t(i)] << "=" << r.ekf_status.counter_values[size_t(i)]);
  CHECK(r.ekf_running > 0);

  // every drop by its reason, exact; the end of the capture said and counted once, never reopened
  std::map<std::string, int64_t> dropped;
  for (const char* reason : {"bad_crc", "bad_length", "unknown_code", "coordinates_unavailable", "truncated",
                             "other_address", "out_of_range", "bad_time", "bad_quaternion"})
    if (const int64_t n = r.counter(std::string("bad:marvelmind ") + reason)) dropped[reason] = n;
  CHECK(dropped == c.b.dropped);
  CHECK(r.status.dropped_bad_input == [&] {
    int64_t n = 0;
    for (const auto& [reason, k] : c.b.dropped) n += k;
    return n;
  }());
  CHECK(r.counter("marvelmind_garbage_bytes") >= c.b.noise_bytes);
  CHECK(r.counter("recording_bytes") == static_cast<int64_t>(c.b.bytes.size()));
  CHECK(r.counter("recording_opens") == 1);
  CHECK(r.counter("recording_ended") == 1);
  CHECK(r.counter("serial_open_failures") == 0);
  CHECK(r.counter("marvelmind_clock_restarts") == 0);
  CHECK(r.status.state == status_t::DEGRADED);
  CHECK_THAT(r.status.message, Catch::Contains("end of the recording " + capture + " after " +
                                               std::to_string(c.b.bytes.size()) + " bytes"));

  // deterministic: a second run writes the same log byte for byte
  const Run again = simulate(capture, (dir / "run2.lcmlog").string(), capture_s + 3);
  CHECK(again.log.size() == r.log.size());
  CHECK(again.log == r.log);
}

TEST_CASE("marvelmind recording: the bytes due follow the pace, the end of the file ends it") {
  const std::filesystem::path dir = std::filesystem::path(TANDEM_TEST_OUT) / "marvelmind_recording";
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "pace.bin").string();
  {
    std::ofstream f(path, std::ios::binary);
    for (int i = 0; i < 100; ++i) f.put(static_cast<char>(i));
  }
  CHECK_FALSE(ultrasonic::RecordedStream::is_recording("/dev/null"));
  CHECK_FALSE(ultrasonic::RecordedStream::is_recording(dir.string()));
  CHECK_FALSE(ultrasonic::RecordedStream::is_recording((dir / "missing.bin").string()));
  ultrasonic::RecordedStream s(path, 1000, 1'000'000);  // 1 byte per ms
  uint8_t buf[64];
  CHECK(s.due(1'000'000) == 0);
  CHECK(s.due(1'005'999) == 5);
  CHECK(s.read_due(1'000'000, buf, sizeof buf) == 0);
  CHECK(s.read_due(1'010'000, buf, sizeof buf) == 10);
  CHECK(buf[9] == 9);
  CHECK(s.read_due(1'010'000, buf, sizeof buf) == 0);
  CHECK(s.read_due(1'200'000, buf, sizeof buf) == 64);  // at most the buffer
  CHECK(s.read_due(1'200'000, buf, sizeof buf) == 26);
  CHECK_FALSE(s.ended());
  CHECK(s.read_due(1'200'000, buf, sizeof buf) == 0);
  CHECK(s.ended());
  CHECK(s.bytes_read() == 100);
  CHECK_THROWS_WITH(ultrasonic::RecordedStream((dir / "missing.bin").string(), 1000, 0),
                    Catch::Contains("missing.bin: cannot open the recording"));
}
