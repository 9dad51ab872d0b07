// The Marvelmind hedgehog parser and device clock (services/ultrasonic/marvelmind_parser.hpp):
// the test vector, every decoded code, generated streams split, corrupted, truncated and
// mixed with noise, and the clock mapping under delivery jitter, drift and device restarts.
#include "marvelmind_generator.hpp"
#include "ultrasonic/marvelmind_parser.hpp"

#include <tandem/rng.hpp>

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

using namespace tandem::ultrasonic::marvelmind;
using namespace tandem::test::marvelmind_gen;

namespace {

// the vector: 0x0011, ts 1000, x 1234 mm, y -567 mm, z 100 mm, flags 0x02, address 7
const Bytes kTestVector = {0xff, 0x47, 0x11, 0x00, 0x16, 0xe8, 0x03, 0x00, 0x00, 0xd2, 0x04, 0x00, 0x00, 0xc9, 0xfd,
                           0xff, 0xff, 0x64, 0x00, 0x00, 0x00, 0x02, 0x07, 0x00, 0x00, 0x00, 0x00, 0x3e, 0xc4};

void check_position(const Packet& packet, const PositionSpec& s) {
  REQUIRE(std::holds_alternative<Position>(packet));
  const auto& fix = std::get<Position>(packet);
  const double divisor = s.code == kCodePositionCm ? 100.0 : 1000.0;  // cm, mm
  CHECK(fix.code == s.code);
  CHECK(fix.device_time == (s.code == kCodePositionMm64 ? s.ts : static_cast<int64_t>(static_cast<uint32_t>(s.ts))));
  CHECK(fix.x == s.x / divisor);  // the same division: exact
  CHECK(fix.y == s.y / divisor);
  CHECK(fix.z == s.z / divisor);
  CHECK(fix.flags == s.flags);
  CHECK(fix.address == s.address);
  CHECK(fix.timestamp_ms == ((s.flags & 2) != 0));
  CHECK(fix.heading_rad == Approx((s.angle & 0x0FFF) / 10.0 * M_PI / 180.0));
}

// feeds in chunks of the given sizes (cycled), checks the byte accounting after each
std::vector<Packet> feed_chunks(Parser& parser, const Bytes& bytes, const std::vector<size_t>& chunks) {
  std::vector<Packet> out;
  size_t pos = 0, i = 0;
  while (pos < bytes.size()) {
    const size_t n = std::min(chunks[i++ % chunks.size()], bytes.size() - pos);
    parser.feed(bytes.data() + pos, n, out);
    pos += n;
    const auto& c = parser.counters();
    REQUIRE(c.bytes_in == c.frame_bytes + c.garbage_bytes + static_cast<int64_t>(parser.pending_bytes()));
  }
  return out;
}
std::vector<Packet> feed_all(Parser& parser, const Bytes& bytes) { return feed_chunks(parser, bytes, {bytes.size()}); }

const PositionSpec kVectorSpec{kCodePositionMm, 1000, 1234, -567, 100, 0x02, 7, 0};

}  // namespace

TEST_CASE("marvelmind parser: CRC-16/MODBUS: the check value, and zero over a whole packet") {
  const char* check = "123456789";
  CHECK(crc16_modbus(reinterpret_cast<const uint8_t*>(check), std::strlen(check)) == 0x4B37);
  CHECK(crc16_modbus(kTestVector.data(), kTestVector.size()) == 0);
  CHECK(generator_crc(Bytes(check, check + 9)) == 0x4B37);
}

TEST_CASE("marvelmind parser: the issue's test vector decodes, and the generator writes it byte for byte") {
  CHECK(position_frame(kVectorSpec) == kTestVector);
  Parser parser;
  const auto out = feed_all(parser, kTestVector);
  REQUIRE(out.size() == 1);
  check_position(out[0], kVectorSpec);
  const auto& fix = std::get<Position>(out[0]);
  CHECK(fix.x == 1.234);
  CHECK(fix.y == -0.567);
  CHECK(fix.z == 0.1);
  CHECK(device_time_us(fix.device_time, fix.timestamp_ms) == 1000000);
  CHECK(parser.counters().positions == 1);
  CHECK(parser.counters().garbage_bytes == 0);
  CHECK(parser.pending_bytes() == 0);
}

TEST_CASE("marvelmind parser: every position code, both timestamp units") {
  const PositionSpec cm{kCodePositionCm, 640, -150, 275, 31, 0x00, 12, 900};  // 1/64 s ticks
  const PositionSpec mm64{kCodePositionMm64, 1765792800123, 4000, -2500, 180, 0x02, 3, 0xF000 | 123};
  Parser parser;
  const auto out = feed_all(parser, concat({position_frame(cm), position_frame(mm64), position_frame(mm64, 24)}));
  REQUIRE(out.size() == 3);
  check_position(out[0], cm);
  check_position(out[1], mm64);
  check_position(out[2], mm64);
  const auto& ticks = std::get<Position>(out[0]);
  CHECK_FALSE(ticks.timestamp_ms);
  CHECK(device_time_us(ticks.device_time, ticks.timestamp_ms) == 10 * 1000000);  // 640 / 64 s
  CHECK(device_time_us(1000, true) == 1000000);
  CHECK(device_time_us(std::numeric_limits<int64_t>::max() / 1000 + 1, true) == std::nullopt);
  CHECK(std::get<Position>(out[1]).heading_rad == Approx(12.3 * M_PI / 180));  // bits 12-15 ignored
}

TEST_CASE("marvelmind parser: raw and fused IMU packets decode into SI units") {
  Bytes raw;
  for (int16_t v : {100, -200, 16384, 1, -2, 3, -300, 400, -500}) put(raw, static_cast<uint16_t>(v), 2);
  raw.resize(24, 0);
  put(raw, 123456, 4);
  raw.resize(32, 0);
  Bytes fused;
  for (int32_t v : {1500, -250, 90}) put(fused, static_cast<uint32_t>(v), 4);
  for (int16_t v : {7071, 0, 0, -7071, 120, -340, 5, 981, -20, 9810}) put(fused, static_cast<uint16_t>(v), 2);
  fused.resize(34, 0);
  put(fused, 654321, 4);
  fused.resize(42, 0);
  Parser parser;
  const auto out = feed_all(parser, concat({frame(kCodeRawImu, raw), frame(kCodeFusedImu, fused)}));
  REQUIRE(out.size() == 2);
  REQUIRE(std::holds_alternative<RawImu>(out[0]));
  const auto& r = std::get<RawImu>(out[0]);
  CHECK(r.accel == std::array<int16_t, 3>{100, -200, 16384});
  CHECK(r.gyro == std::array<int16_t, 3>{1, -2, 3});
  CHECK(r.mag == std::array<int16_t, 3>{-300, 400, -500});
  CHECK(r.device_time == 123456);
  const RawImuSi si = to_si(r, {9.80665 / 16384, 0.001, 1e-7});
  CHECK(si.accel[2] == Approx(9.80665));
  CHECK(si.gyro[1] == Approx(-0.002));
  CHECK(si.mag[0] == Approx(-3e-5));
  REQUIRE(std::holds_alternative<FusedImu>(out[1]));
  const auto& f = std::get<FusedImu>(out[1]);
  CHECK(f.position == std::array<double, 3>{1.5, -0.25, 0.09});
  CHECK(f.quaternion == std::array<double, 4>{0.7071, 0, 0, -0.7071});
  CHECK(f.velocity == std::array<double, 3>{0.12, -0.34, 0.005});
  CHECK(f.acceleration == std::array<double, 3>{0.981, -0.02, 9.81});
  CHECK(f.device_time == 654321);
  CHECK(parser.counters().raw_imu == 1);
  CHECK(parser.counters().fused_imu == 1);
}

TEST_CASE("marvelmind parser: a good frame of another code is counted as unknown_code, and the next one decodes") {
  Parser parser;
  const auto out = feed_all(parser, concat({frame(0x0004, Bytes(0x20, 0x55)), frame(0x0002, {}), kTestVector}));
  REQUIRE(out.size() == 1);
  check_position(out[0], kVectorSpec);
  CHECK(parser.counters().unknown_code == 2);
  CHECK(parser.counters().garbage_bytes == 0);
}

TEST_CASE("marvelmind parser: generated streams of random packets round-trip in random chunks") {
  tandem::Rng rng(13);
  for (int round = 0; round < 20; ++round) {
    Bytes stream;
    std::vector<PositionSpec> expected;
    int unavailable = 0;
    for (int i = 0; i < 200; ++i) {
      const uint16_t codes[] = {kCodePositionCm, kCodePositionMm, kCodePositionMm64};
      PositionSpec s{};
      s.code = codes[rng.index(3)];
      const int32_t range = s.code == kCodePositionCm ? 32767 : 2000000000;
      s.ts = s.code == kCodePositionMm64 ? static_cast<int64_t>(rng.uniform(-1e18, 1e18))
                                         : static_cast<int64_t>(rng.uniform(0, 4294967295.0));
      s.x = static_cast<int32_t>(rng.uniform(-range, range));
      s.y = static_cast<int32_t>(rng.uniform(-range, range));
      s.z = static_cast<int32_t>(rng.uniform(-range, range));
      s.flags = static_cast<uint8_t>(rng.index(256));
      s.address = static_cast<uint8_t>(rng.index(256));
      s.angle = static_cast<uint16_t>(rng.index(65536));
      const Bytes f = position_frame(s, 24 + rng.index(200));
      stream.insert(stream.end(), f.begin(), f.end());
      if (s.flags & 1)
        ++unavailable;
      else
        expected.push_back(s);
    }
    std::vector<size_t> chunks;
    for (int i = 0; i < 50; ++i) chunks.push_back(1 + static_cast<size_t>(rng.index(90)));
    Parser parser;
    const auto out = feed_chunks(parser, stream, chunks);
    REQUIRE(out.size() == expected.size());
    for (size_t i = 0; i < out.size(); ++i) check_position(out[i], expected[i]);
    CHECK(parser.counters().coordinates_unavailable == unavailable);
    CHECK(parser.counters().garbage_bytes == 0);
    CHECK(parser.pending_bytes() == 0);
  }
}

TEST_CASE("marvelmind parser: a read split at every byte position, and one byte at a time") {
  const Bytes two = concat({kTestVector, kTestVector});
  for (size_t split = 1; split < two.size(); ++split) {
    Parser parser;
    std::vector<Packet> out;
    parser.feed(two.data(), split, out);
    parser.feed(two.data() + split, two.size() - split, out);
    REQUIRE(out.size() == 2);
    check_position(out[0], kVectorSpec);
    check_position(out[1], kVectorSpec);
  }
  Parser parser;
  const auto out = feed_chunks(parser, two, {1});
  REQUIRE(out.size() == 2);
  CHECK(parser.counters().garbage_bytes == 0);
}

TEST_CASE("marvelmind parser: garbage before and between frames is skipped and counted") {
  tandem::Rng rng(7);
  Bytes noise;
  for (int i = 0; i < 300; ++i) noise.push_back(static_cast<uint8_t>(rng.index(255)));  // no 0xFF
  const Bytes lookalikes = {0xFF, 0xFF, 0x47, 0xFF, 0x12, 0xFF, 0x47, 0x11};            // sync fragments
  Parser parser;
  const auto out = feed_chunks(parser, concat({noise, kTestVector, lookalikes, noise, kTestVector, noise}), {7, 64});
  REQUIRE(out.size() == 2);
  check_position(out[0], kVectorSpec);
  check_position(out[1], kVectorSpec);
  CHECK(parser.counters().garbage_bytes == 3 * 300 + static_cast<int64_t>(lookalikes.size()));
}

TEST_CASE("marvelmind parser: a corrupted CRC followed at once by a good frame: the good one is not lost") {
  Bytes bad = kTestVector;
  bad.back() ^= 0x01;
  Parser parser;
  const auto out = feed_all(parser, concat({bad, kTestVector}));
  REQUIRE(out.size() == 1);
  check_position(out[0], kVectorSpec);
  CHECK(parser.counters().bad_crc == 1);
  CHECK(parser.counters().garbage_bytes == static_cast<int64_t>(bad.size()));

  // a flipped payload bit never gives a position
  for (size_t i = 2; i < kTestVector.size(); ++i) {
    Bytes flipped = kTestVector;
    flipped[i] ^= 0x10;
    Parser p;
    const auto decoded = feed_all(p, concat({flipped, kTestVector}));
    REQUIRE(decoded.size() == 1);
    check_position(decoded[0], kVectorSpec);
  }
}

TEST_CASE("marvelmind parser: a truncated frame, then a good one") {
  for (size_t cut = 1; cut < kTestVector.size(); ++cut) {
    CAPTURE(cut);
    const Bytes truncated(kTestVector.begin(), kTestVector.begin() + static_cast<std::ptrdiff_t>(cut));
    // live: the good frame comes out once the cut one's claimed length has arrived
    Parser live;
    const Bytes quiet(262, 0x00);
    const auto out = feed_all(live, concat({truncated, kTestVector, quiet}));
    REQUIRE(out.size() == 1);
    check_position(out[0], kVectorSpec);
    CHECK(live.counters().garbage_bytes == static_cast<int64_t>(cut + quiet.size()));
    CHECK(live.pending_bytes() == 0);
    // the end of a dump: finish decodes what is pending
    Parser dump;
    auto decoded = feed_all(dump, concat({truncated, kTestVector}));
    dump.finish(decoded);
    REQUIRE(decoded.size() == 1);
    check_position(decoded[0], kVectorSpec);
    CHECK(dump.counters().garbage_bytes == static_cast<int64_t>(cut));
    CHECK(dump.pending_bytes() == 0);
  }
  // a truncated frame at the end of a dump: nothing is made of it, counted
  Parser parser;
  auto out = feed_all(parser, Bytes(kTestVector.begin(), kTestVector.end() - 3));
  CHECK(parser.pending_bytes() == kTestVector.size() - 3);
  parser.finish(out);
  CHECK(out.empty());
  CHECK(parser.counters().truncated == 1);
  CHECK(parser.pending_bytes() == 0);
}

TEST_CASE("marvelmind parser: a length a known code cannot have is dropped from the header") {
  Bytes wrong = kTestVector;
  wrong[4] = 0x15;  // 0x0011 is always 0x16
  Parser parser;
  const auto out = feed_all(parser, concat({Bytes(wrong.begin(), wrong.begin() + 5), kTestVector}));
  REQUIRE(out.size() == 1);
  CHECK(parser.counters().bad_length == 1);
  CHECK(parser.counters().bad_crc == 0);
  Parser short81;
  feed_all(short81, position_frame({kCodePositionMm64, 1, 2, 3, 4, 2, 5, 0}, 23));
  CHECK(short81.counters().bad_length == 1);
  CHECK(short81.counters().positions == 0);
}

TEST_CASE("marvelmind parser: flag bit 0, coordinates unavailable: dropped and counted") {
  PositionSpec unavailable = kVectorSpec;
  unavailable.flags = 0x03;
  Parser parser;
  const auto out = feed_all(parser, concat({position_frame(unavailable), kTestVector}));
  REQUIRE(out.size() == 1);
  check_position(out[0], kVectorSpec);
  CHECK(parser.counters().coordinates_unavailable == 1);
  const auto dropped = parser.counters().dropped();
  CHECK(std::find(dropped.begin(), dropped.end(), std::make_pair(std::string("coordinates_unavailable"), int64_t{1})) !=
        dropped.end());
}

namespace {
// a hedgehog at 10 Hz stamping in ms; host time of a measurement = host0 + device time × (1 + drift);
// delivery 5 ms + uniform 0-40 ms, and a 300 ms stall now and then
struct Delivery {
  tandem::Utime true_time, receive;
  int64_t device_ms;
};
constexpr tandem::Utime kMinLatencyUs = 5000;
Delivery deliver(tandem::Rng& rng, int64_t device_ms, tandem::Utime host0, double drift) {
  const tandem::Utime t = host0 + static_cast<tandem::Utime>(std::llround(device_ms * 1000.0 * (1 + drift)));
  const tandem::Utime delay =
      kMinLatencyUs + tandem::from_seconds(rng.uniform(0, 0.04)) + (rng.chance(0.02) ? 300000 : 0);
  return {t, t + delay, device_ms};
}
}  // namespace

TEST_CASE("marvelmind device clock: jittered delivery maps to the measurement time within 2 ms after 20 s") {
  for (double drift : {0.0, 2e-4, -5e-4}) {
    CAPTURE(drift);
    tandem::Rng rng(5);
    DeviceClock clock;
    const tandem::Utime host0 = 1765792800000000;
    const int64_t device0_ms = 123456789;
    double worst = 0, worst_early = 0, worst_receive = 0;
    for (int i = 0; i < 6000; ++i) {  // 10 min
      const Delivery d = deliver(rng, device0_ms + 100 * i, host0, drift);
      const auto mapped = clock.map(*device_time_us(d.device_ms, true), d.receive);
      REQUIRE(mapped);
      REQUIRE(*mapped <= d.receive);
      // the map includes the smallest delivery delay, which the stream alone cannot show
      const double error = std::abs(static_cast<double>(*mapped - d.true_time - kMinLatencyUs));
      if (i >= 200) worst = std::max(worst, error);  // after 20 s
      if (i >= 100 && i < 200) worst_early = std::max(worst_early, error);
      worst_receive = std::max(worst_receive, static_cast<double>(d.receive - d.true_time));
    }
    CHECK(worst < 2000);
    CHECK(worst_early < 5000);  // 10-20 s: the drift from a short span
    CHECK(worst_receive > 300000);
    CHECK(clock.drift() == Approx(drift).margin(2e-5));
    CHECK(clock.counters().restarts == 0);
  }
}

TEST_CASE("marvelmind device clock: a restart or a forward jump re-anchors, counted") {
  tandem::Rng rng(9);
  DeviceClockParams params;
  params.fixed_latency_us = kMinLatencyUs;
  DeviceClock clock(params);
  const tandem::Utime host0 = 1765792800000000;
  int64_t device_base_ms = 5000000;
  double worst = 0;
  for (int i = 0; i < 3000; ++i) {
    if (i == 1000) device_base_ms = -100 * i;                       // the device restarts: its clock from 0
    if (i == 2000) device_base_ms += 3600 * 1000;                   // the device's clock steps an hour ahead
    const tandem::Utime host_base = host0 - device_base_ms * 1000;  // host time runs on throughout
    const Delivery d = deliver(rng, device_base_ms + 100 * i, host_base, 0);
    const auto mapped = clock.map(*device_time_us(d.device_ms, true), d.receive);
    REQUIRE(mapped);
    REQUIRE(d.true_time == host0 + tandem::Utime{100000} * i);
    REQUIRE(*mapped <= d.receive);
    // right after a re-anchor the map is only as good as the first deliveries, never earlier
    CHECK(*mapped >= d.true_time - 10000);
    if (i % 1000 >= 200) worst = std::max(worst, std::abs(static_cast<double>(*mapped - d.true_time)));
  }
  CHECK(clock.counters().restarts == 2);
  CHECK(worst < 2000);
  CHECK(clock.map(int64_t{1} << 61, host0) == std::nullopt);
  CHECK(clock.counters().refused == 1);
}
