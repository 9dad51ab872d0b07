// libFuzzer target: the Marvelmind hedgehog parser and device clock on any byte stream. The
// first byte picks the read sizes; the rest is the stream. Every byte must be accounted for, a
// stream read in chunks must decode exactly as read at once, decoded values must be in the
// protocol's ranges, and the clock must map every timestamp without overflow or a time after
// delivery. The source core (marvelmind_source.hpp) on the same chunks: every fix and IMU sample
// finite, in range, measured no later than delivered, every packet published or counted.
#include "ultrasonic/marvelmind_parser.hpp"
#include "ultrasonic/marvelmind_source.hpp"

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <vector>

using namespace tandem::ultrasonic::marvelmind;

namespace {
void check(bool ok) {
  if (!ok) std::abort();
}
void check_accounting(const Parser& p) {
  const auto& c = p.counters();
  check(c.bytes_in == c.frame_bytes + c.garbage_bytes + static_cast<int64_t>(p.pending_bytes()));
}
// every field of every packet, for comparing two decodes
std::vector<double> summary(const std::vector<Packet>& packets) {
  std::vector<double> s;
  for (const Packet& packet : packets) {
    if (const auto* f = std::get_if<Position>(&packet)) {
      s.insert(s.end(), {1.0, double(f->code), double(f->device_time), double(f->timestamp_ms), f->x, f->y, f->z,
                         double(f->flags), double(f->address), f->heading_rad});
    } else if (const auto* r = std::get_if<RawImu>(&packet)) {
      s.push_back(2);
      for (int i = 0; i < 3; ++i) s.insert(s.end(), {double(r->accel[i]), double(r->gyro[i]), double(r->mag[i])});
      s.push_back(r->device_time);
    } else {
      const auto& u = std::get<FusedImu>(packet);
      s.push_back(3);
      s.insert(s.end(), u.position.begin(), u.position.end());
      s.insert(s.end(), u.quaternion.begin(), u.quaternion.end());
      s.insert(s.end(), u.velocity.begin(), u.velocity.end());
      s.insert(s.end(), u.acceleration.begin(), u.acceleration.end());
      s.push_back(u.device_time);
    }
  }
  return s;
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const uint8_t chunking = data[0];
  ++data, --size;

  Parser whole;
  std::vector<Packet> at_once;
  whole.feed(data, size, at_once);
  check_accounting(whole);

  Parser split;
  std::vector<Packet> in_chunks;
  SourceParams params;
  params.publish_imu = true;
  params.imu_scale = {9.80665 / 16384, 0.001, 0};
  params.address = chunking & 0x80 ? 0 : 7;
  params.map_yaw = (chunking & 0x40) ? 0.5 : 0;
  Source source(params);
  SourceOutput out;
  tandem::Utime host_time = 1765792800000000;
  uint32_t state = chunking * 2654435761u + 1;
  for (size_t pos = 0; pos < size;) {
    state = state * 1664525u + 1013904223u;
    const size_t n = std::min<size_t>(size - pos, 1 + (state >> 24) % (chunking % 64 + 1));
    split.feed(data + pos, n, in_chunks);
    check_accounting(split);
    host_time += (state >> 8) % 20000;
    source.feed(data + pos, n, host_time, out);
    pos += n;
  }
  source.end_stream(host_time, out);
  for (const auto& f : out.fixes) {
    check(f.utime <= f.receive_utime && f.receive_utime <= host_time);
    check(std::isfinite(f.position[0]) && std::isfinite(f.position[1]) && std::isfinite(f.position[2]));
    check(std::hypot(f.position[0], f.position[1], f.position[2]) <= params.max_range_m);
    check(params.address == 0 || f.address == params.address);
    check((f.flags & kFlagCoordinatesUnavailable) == 0);
  }
  for (const auto& m : out.imus) {
    check(m.utime <= host_time);
    for (double v : m.linear_accel) check(std::abs(v) <= 32768 * params.imu_scale.accel_per_count);
    const double* q = m.orientation;
    check(std::abs(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3] - 1) < 1e-9);
  }
  int64_t source_dropped = 0;
  for (const auto& [reason, count] : source.dropped()) source_dropped += reason == "truncated" ? 0 : count;
  const auto& pc = source.parser_counters();
  // every decoded packet was used or dropped by reason (the parser's drops happen before decoding)
  check(source.accepted() + source_dropped - pc.bad_crc - pc.bad_length - pc.unknown_code -
            pc.coordinates_unavailable ==
        pc.positions + pc.raw_imu + pc.fused_imu);
  check(summary(at_once) == summary(in_chunks));
  check(whole.pending_bytes() == split.pending_bytes());

  whole.finish(at_once);
  check(whole.pending_bytes() == 0);
  check_accounting(whole);
  const auto& c = whole.counters();
  check(c.positions + c.raw_imu + c.fused_imu == static_cast<int64_t>(at_once.size()));

  DeviceClock clock;
  tandem::Utime host = 1765792800000000;
  for (const Packet& packet : at_once) {
    if (const auto* f = std::get_if<Position>(&packet)) {
      check(std::abs(f->x) <= 2.2e6 && std::abs(f->y) <= 2.2e6 && std::abs(f->z) <= 2.2e6);  // int32 mm
      check(f->heading_rad >= 0 && f->heading_rad < 7.2);                                    // 0-409.5°
      check((f->flags & kFlagCoordinatesUnavailable) == 0);
      host += 1000 + (f->address << 8);  // a jittered host clock that only moves on
      const auto device_us = device_time_us(f->device_time, f->timestamp_ms);
      if (!device_us) continue;
      const auto mapped = clock.map(*device_us, host);
      if (mapped) check(*mapped <= host);
    } else if (const auto* u = std::get_if<FusedImu>(&packet)) {
      for (double q : u->quaternion) check(std::abs(q) <= 3.3);  // int16 / 10000
    }
  }
  return 0;
}
