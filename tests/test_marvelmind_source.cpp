// The Marvelmind source core (services/ultrasonic/marvelmind_source.hpp): generated streams of
// every code with damage, read in random chunks, give exactly the valid fixes and IMU samples, each
// drop under its reason; the beacon map placed in U; and the serial port (serial_port.hpp) on a
// pseudo-terminal: raw bytes through, a hang-up and bad devices as errors naming the path.
#include "marvelmind_generator.hpp"
#include "pty_support.hpp"
#include "ultrasonic/marvelmind_source.hpp"
#include "ultrasonic/serial_port.hpp"

#include <catch2/catch.hpp>

#include <cmath>
#include <map>

using namespace tandem;
using namespace tandem::ultrasonic;
using namespace tandem::ultrasonic::marvelmind;
using namespace tandem::test::marvelmind_gen;

namespace {

constexpr Utime kHost0 = 1765792800000000;

std::map<std::string, int64_t> dropped_of(const Source& s) {
  std::map<std::string, int64_t> m;
  for (const auto& [reason, n] : s.dropped())
    if (n != 0) m[reason] = n;
  return m;
}

SourceParams imu_params() {
  SourceParams p;
  p.publish_imu = true;
  p.imu_scale = {9.80665 / 16384, 0.001, 0};
  p.imu_tick_s = 0.001;
  return p;
}

}  // namespace

TEST_CASE("marvelmind source: a damaged stream of every code in random chunks gives exactly its valid packets") {
  StreamBuilder b(5);
  std::vector<PositionSpec> sent;
  Rng rng(6);
  for (int i = 0; i < 300; ++i) {
    const uint16_t codes[] = {kPositionCm, kPositionMm, kPositionMm64};
    PositionSpec s{codes[i % 3], 1000 + 100 * i, 800 + i, -800 - i, 100 + i % 7, 0x02, 9, 0};
    if (s.code == kPositionCm) s = {kPositionCm, 64 + 6 * i, 80 + i % 50, -80 - i % 50, 10, 0x00, 9, 0};
    b.valid(raw_imu_frame({0, 0, 16384, 1, -2, 3, 0, 0, 0}, static_cast<uint32_t>(1000 + 100 * i)));
    b.valid(fused_imu_frame({800, -800, 100}, {10000, 0, 0, 0}, {0, 0, 0}, {0, 0, 0}, 1000u + 100 * i));
    switch (rng.index(8)) {
      case 0:
        b.corrupted(position_frame(s));
        break;
      case 1:
        b.cut(position_frame(s));
        break;
      case 2:
        b.noise(1 + rng.index(40));
        break;
      case 3:
        b.bad_length();
        break;
      case 4:
        b.unknown_code();
        break;
      case 5:
        b.unavailable(s);
        break;
      default:
        break;
    }
    b.valid(position_frame(s));
    sent.push_back(s);
  }
  b.valid(position_frame(sent.back()));  // the last cut frame's claimed length runs into this one
  sent.push_back(sent.back());

  Source source(imu_params());
  SourceOutput out;
  Utime host = kHost0;
  for (size_t pos = 0; pos < b.bytes.size();) {
    const size_t n = std::min(b.bytes.size() - pos, size_t(1) + static_cast<size_t>(rng.index(90)));
    host += 1000 + rng.index(3000);
    const size_t fixes_before = out.fixes.size();
    source.feed(b.bytes.data() + pos, n, host, out);
    for (size_t i = fixes_before; i < out.fixes.size(); ++i) CHECK(out.fixes[i].receive_utime == host);
    pos += n;
  }
  REQUIRE(out.fixes.size() == sent.size());
  for (size_t i = 0; i < sent.size(); ++i) {
    const double unit = sent[i].code == kPositionCm ? 100.0 : 1000.0;
    const auto& f = out.fixes[i];
    CHECK(f.position[0] == sent[i].x / unit);
    CHECK(f.position[1] == sent[i].y / unit);
    CHECK(f.position[2] == sent[i].z / unit);
    CHECK(f.address == 9);
    CHECK(f.flags == sent[i].flags);
    CHECK(f.seq == static_cast<int32_t>(i));
    CHECK(f.utime <= f.receive_utime);
    CHECK(f.receive_utime - f.utime < 10 * kMicrosPerSecond);
  }
  CHECK(static_cast<int64_t>(out.imus.size()) == b.raw_imu);
  for (size_t i = 0; i < out.imus.size(); ++i) {
    CHECK(out.imus[i].linear_accel[2] == 9.80665);
    CHECK(out.imus[i].angular_velocity[1] == -0.002);
    CHECK(out.imus[i].seq == static_cast<int32_t>(i));
  }
  // each raw sample precedes its fused one: all but the first have an orientation (the previous)
  CHECK_FALSE(out.imus[0].has_orientation);
  CHECK(out.imus[1].has_orientation);
  CHECK(out.imus[1].orientation[0] == 1.0);
  CHECK(dropped_of(source) == b.dropped);
  CHECK(source.garbage_bytes() >= b.noise_bytes);
  CHECK(source.accepted() == static_cast<int64_t>(sent.size()) + b.raw_imu + b.fused_imu);
}

TEST_CASE("marvelmind source: the beacon map placed in U, other addresses, absurd fixes and stale orientation") {
  SourceParams p = imu_params();
  p.map_origin = {0.5, -0.25, 0.125};
  p.map_yaw = M_PI / 2;
  p.address = 9;
  p.max_range_m = 50;
  Source source(p);
  SourceOutput out;
  const Bytes stream = concat({position_frame({kPositionMm, 1000, 1000, 250, 0, 0x02, 9, 0}),
                               position_frame({kPositionMm, 1100, 1000, 250, 0, 0x02, 8, 0}),  // other hedgehog
                               position_frame({kPositionMm, 1200, 60000, 0, 0, 0x02, 9, 0}),   // 60 m away
                               fused_imu_frame({0, 0, 0}, {5000, 0, 0, 0}, {0, 0, 0}, {0, 0, 0}, 10)});  // |q| 0.5
  source.feed(stream.data(), stream.size(), kHost0, out);
  REQUIRE(out.fixes.size() == 1);
  CHECK(out.fixes[0].position[0] == Approx(0.5 - 0.25).margin(1e-12));   // x_U = -y_map + 0.5
  CHECK(out.fixes[0].position[1] == Approx(-0.25 + 1.0).margin(1e-12));  // y_U = x_map - 0.25
  CHECK(out.fixes[0].position[2] == 0.125);
  const auto d = dropped_of(source);
  CHECK(d.at("other_address") == 1);
  CHECK(d.at("out_of_range") == 1);
  CHECK(d.at("bad_quaternion") == 1);

  // an orientation older than orientation_max_age_s (0.1 s) is not published
  const Bytes fused = fused_imu_frame({0, 0, 0}, {0, 0, 0, 10000}, {0, 0, 0}, {0, 0, 0}, 20);
  const Bytes raw = raw_imu_frame({0, 0, 16384, 0, 0, 0, 0, 0, 0}, 30);
  source.feed(fused.data(), fused.size(), kHost0 + 10'000, out);
  source.feed(raw.data(), raw.size(), kHost0 + 50'000, out);
  source.feed(raw.data(), raw.size(), kHost0 + 200'000, out);
  REQUIRE(out.imus.size() == 2);
  CHECK(out.imus[0].has_orientation);
  CHECK(out.imus[0].orientation[3] == 1.0);
  CHECK_FALSE(out.imus[1].has_orientation);
  CHECK(out.imus[1].orientation[0] == 1.0);  // the identity, not garbage

  // a frame cut off by the end of the stream is truncated; the next stream starts clean
  const Bytes f = position_frame({kPositionMm, 1300, 1000, 250, 0, 0x02, 9, 0});
  source.feed(f.data(), 12, kHost0 + 300'000, out);
  source.end_stream(kHost0 + 300'000, out);
  source.feed(f.data(), f.size(), kHost0 + 400'000, out);
  CHECK(dropped_of(source).at("truncated") == 1);
  CHECK(out.fixes.size() == 2);
}

TEST_CASE("marvelmind source: IMU packets are not published unless publish_imu") {
  Source source(SourceParams{});
  SourceOutput out;
  const Bytes s =
      concat({raw_imu_frame({0, 0, 16384, 0, 0, 0, 0, 0, 0}, 30), position_frame({kPositionMm, 1, 2, 3, 4, 2, 5, 0})});
  source.feed(s.data(), s.size(), kHost0, out);
  CHECK(out.imus.empty());
  CHECK(out.fixes.size() == 1);
  CHECK(dropped_of(source).empty());
}

TEST_CASE("serial port: a pseudo-terminal read raw, nothing waiting is 0, a hang-up an error naming the path") {
  test::Pty pty;
  SerialPort port(pty.slave_path(), 115200);
  uint8_t buf[512];
  CHECK(port.read_some(buf, sizeof buf) == 0);
  CHECK_FALSE(port.hung_up());
  Bytes all(256);
  for (int i = 0; i < 256; ++i) all[size_t(i)] = static_cast<uint8_t>(i);  // CR, ^C, XON, ^D: all plain bytes
  REQUIRE(pty.write(all));
  Bytes got;
  for (int i = 0; i < 200 && got.size() < all.size(); ++i) {
    const size_t n = port.read_some(buf, sizeof buf);
    got.insert(got.end(), buf, buf + n);
    if (n == 0) usleep(1000);
  }
  CHECK(got == all);
  pty.close_master();
  try {
    port.read_some(buf, sizeof buf);
    FAIL("no error after the master closed");
  } catch (const SerialError& e) {
    CHECK(std::string(e.what()).find(pty.slave_path()) == 0);
  }
}

TEST_CASE("serial port: a missing device, a file that is not a terminal and a bad baud rate name the path") {
  CHECK_THROWS_WITH(SerialPort("/nonexistent/ttyUSB9", 115200),
                    Catch::StartsWith("/nonexistent/ttyUSB9: cannot open: No such file"));
  CHECK_THROWS_WITH(SerialPort("/dev/null", 115200), Catch::StartsWith("/dev/null: not a terminal"));
  test::Pty pty;
  CHECK_THROWS_WITH(SerialPort(pty.slave_path(), 12345), Catch::Contains("baud rate 12345"));
  CHECK(SerialPort::baud_supported(500000));
  CHECK_FALSE(SerialPort::baud_supported(12345));
}
