#include "ultrasonic/marvelmind_parser.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace tandem::ultrasonic::marvelmind {
namespace {

constexpr double kPi = 3.14159265358979323846;

// little-endian fields, read byte by byte (no alignment or host-order assumptions)
uint16_t u16(const uint8_t* p) { return static_cast<uint16_t>(p[0] | (p[1] << 8)); }
int16_t i16(const uint8_t* p) { return static_cast<int16_t>(u16(p)); }
uint32_t u32(const uint8_t* p) {
  return static_cast<uint32_t>(p[0]) | (static_cast<uint32_t>(p[1]) << 8) | (static_cast<uint32_t>(p[2]) << 16) |
         (static_cast<uint32_t>(p[3]) << 24);
}
int32_t i32(const uint8_t* p) { return static_cast<int32_t>(u32(p)); }
int64_t i64(const uint8_t* p) {
  return static_cast<int64_t>(static_cast<uint64_t>(u32(p)) | (static_cast<uint64_t>(u32(p + 4)) << 32));
}

// The lengths the reference gives; 0x0081's is unconfirmed, so any N holding its fields is taken.
bool length_fits(uint16_t code, size_t n) {
  switch (code) {
    case kCodePositionCm:
      return n == 0x10;
    case kCodePositionMm:
      return n == 0x16;
    case kCodePositionMm64:
      return n >= 24;
    case kCodeRawImu:
      return n == 0x20;
    case kCodeFusedImu:
      return n == 0x2A;
    default:
      return true;
  }
}

double heading(uint16_t angle) { return (angle & 0x0FFF) / 10.0 * kPi / 180.0; }

}  // namespace

uint16_t crc16_modbus(const uint8_t* data, size_t size) {
  uint16_t crc = 0xFFFF;
  for (size_t i = 0; i < size; ++i) {
    crc ^= data[i];
    for (int bit = 0; bit < 8; ++bit) crc = (crc & 1) ? static_cast<uint16_t>((crc >> 1) ^ 0xA001) : crc >> 1;
  }
  return crc;
}

std::optional<int64_t> device_time_us(int64_t ticks, bool ticks_are_ms) {
  const int64_t us_per_tick = ticks_are_ms ? 1000 : 15625;  // 1/64 s = 15.625 ms
  const int64_t limit = std::numeric_limits<int64_t>::max() / us_per_tick;
  if (ticks > limit || ticks < -limit) return std::nullopt;
  return ticks * us_per_tick;
}

RawImuSi to_si(const RawImu& raw, const RawImuScale& scale) {
  RawImuSi si;
  for (int i = 0; i < 3; ++i) {
    si.accel[i] = raw.accel[i] * scale.accel_per_count;
    si.gyro[i] = raw.gyro[i] * scale.gyro_per_count;
    si.mag[i] = raw.mag[i] * scale.mag_per_count;
  }
  return si;
}

std::vector<std::pair<std::string, int64_t>> ParserCounters::dropped() const {
  return {{"garbage_bytes", garbage_bytes},
          {"bad_crc", bad_crc},
          {"bad_length", bad_length},
          {"unknown_code", unknown_code},
          {"coordinates_unavailable", coordinates_unavailable},
          {"truncated", truncated}};
}

void Parser::feed(const uint8_t* data, size_t size, std::vector<Packet>& out) {
  buffer_.insert(buffer_.end(), data, data + size);
  counters_.bytes_in += static_cast<int64_t>(size);
  size_t pos = 0;
  while (pos < buffer_.size()) {
    const size_t used = consume_at(pos, out);
    if (used == 0) break;
    pos += used;
  }
  buffer_.erase(buffer_.begin(), buffer_.begin() + static_cast<std::ptrdiff_t>(pos));
}

void Parser::finish(std::vector<Packet>& out) {
  size_t pos = 0;
  while (pos < buffer_.size()) {
    size_t used = consume_at(pos, out);
    if (used == 0) {  // no more bytes will come to complete it
      ++counters_.truncated;
      ++counters_.garbage_bytes;
      used = 1;
    }
    pos += used;
  }
  buffer_.clear();
}

size_t Parser::consume_at(size_t pos, std::vector<Packet>& out) {
  const uint8_t* p = buffer_.data() + pos;
  const size_t available = buffer_.size() - pos;
  // Any failure drops only the first byte: the next frame may start inside a bad one.
  const auto drop_first_byte = [this](int64_t& reason) {
    ++reason;
    ++counters_.garbage_bytes;
    return size_t{1};
  };
  int64_t no_reason = 0;
  if (p[0] != kSyncDestination) return drop_first_byte(no_reason);
  if (available < 2) return 0;
  if (p[1] != kSyncStreamed) return drop_first_byte(no_reason);
  if (available < kHeaderBytes) return 0;
  const uint16_t code = u16(p + 2);
  const size_t n = p[4];
  // decided from the header, so a false sync in noise does not hold back the next frame
  if (!length_fits(code, n)) return drop_first_byte(counters_.bad_length);
  const size_t frame = kFrameOverhead + n;
  if (available < frame) return 0;
  if (crc16_modbus(p, kHeaderBytes + n) != u16(p + kHeaderBytes + n)) return drop_first_byte(counters_.bad_crc);
  counters_.frame_bytes += static_cast<int64_t>(frame);
  decode(code, p + kHeaderBytes, out);  // the length was checked by length_fits
  return frame;
}

void Parser::decode(uint16_t code, const uint8_t* payload, std::vector<Packet>& out) {
  if (code == kCodePositionCm || code == kCodePositionMm || code == kCodePositionMm64) {
    Position fix;
    fix.code = code;
    const uint8_t* tail = nullptr;  // flags, address, angle
    if (code == kCodePositionCm) {
      fix.device_time = u32(payload);
      fix.x = i16(payload + 4) / 100.0;
      fix.y = i16(payload + 6) / 100.0;
      fix.z = i16(payload + 8) / 100.0;
      tail = payload + 10;
    } else if (code == kCodePositionMm) {
      fix.device_time = u32(payload);
      fix.x = i32(payload + 4) / 1000.0;
      fix.y = i32(payload + 8) / 1000.0;
      fix.z = i32(payload + 12) / 1000.0;
      tail = payload + 16;
    } else {
      fix.device_time = i64(payload);
      fix.x = i32(payload + 8) / 1000.0;
      fix.y = i32(payload + 12) / 1000.0;
      fix.z = i32(payload + 16) / 1000.0;
      tail = payload + 20;
    }
    fix.flags = tail[0];
    fix.address = tail[1];
    fix.heading_rad = heading(u16(tail + 2));
    fix.timestamp_ms = (fix.flags & kFlagTimestampMs) != 0;
    if (fix.flags & kFlagCoordinatesUnavailable) {
      ++counters_.coordinates_unavailable;
      return;
    }
    ++counters_.positions;
    out.emplace_back(fix);
  } else if (code == kCodeRawImu) {
    RawImu imu;
    for (int i = 0; i < 3; ++i) {
      imu.accel[i] = i16(payload + 2 * i);
      imu.gyro[i] = i16(payload + 6 + 2 * i);
      imu.mag[i] = i16(payload + 12 + 2 * i);
    }
    imu.device_time = u32(payload + 24);
    ++counters_.raw_imu;
    out.emplace_back(imu);
  } else if (code == kCodeFusedImu) {
    FusedImu imu;
    for (int i = 0; i < 3; ++i) {
      imu.position[i] = i32(payload + 4 * i) / 1000.0;
      imu.velocity[i] = i16(payload + 20 + 2 * i) / 1000.0;
      imu.acceleration[i] = i16(payload + 26 + 2 * i) / 1000.0;
    }
    for (int i = 0; i < 4; ++i) imu.quaternion[i] = i16(payload + 12 + 2 * i) / 10000.0;
    imu.device_time = u32(payload + 34);
    ++counters_.fused_imu;
    out.emplace_back(imu);
  } else {
    ++counters_.unknown_code;
  }
}

std::optional<Utime> DeviceClock::map(int64_t device_us, Utime host_receive) {
  constexpr int64_t kLimit = int64_t{1} << 60;  // keeps every difference below within int64
  if (device_us > kLimit || device_us < -kLimit || host_receive > kLimit || host_receive < -kLimit) {
    ++counters_.refused;
    return std::nullopt;
  }
  ++counters_.samples;
  const Utime offset = host_receive - device_us;
  if (!window_.empty()) {
    const bool backwards = device_us < window_.back().device_us;
    // the device ahead of the lower envelope: a delay cannot do that, a restart or step can
    const bool jumped = offset < predicted_offset(device_us) - params_.jump_us;
    if (backwards || jumped) {
      window_.clear();
      ++counters_.restarts;
    }
  }
  window_.push_back({device_us, offset});
  while (window_.size() > std::max<size_t>(params_.max_samples, 1) ||
         device_us - window_.front().device_us > params_.window_us)
    window_.pop_front();
  refit();
  const Utime mapped = device_us + predicted_offset(device_us) - params_.fixed_latency_us;
  return std::min(mapped, host_receive);  // measured before it was delivered
}

Utime DeviceClock::predicted_offset(int64_t device_us) const {
  return static_cast<Utime>(
      std::llround(offset_at_anchor_ + drift_ * static_cast<double>(device_us - anchor_device_us_)));
}

void DeviceClock::refit() {
  anchor_device_us_ = window_.back().device_us;
  Utime lowest = window_.front().offset_us;
  for (const Sample& s : window_) lowest = std::min(lowest, s.offset_us);
  // x in µs before the anchor, y above the lowest offset: small numbers, exact in a double
  const auto x_of = [this](const Sample& s) { return static_cast<double>(s.device_us - anchor_device_us_); };
  const auto y_of = [lowest](const Sample& s) { return static_cast<double>(s.offset_us - lowest); };
  double slope = 0;
  if (anchor_device_us_ - window_.front().device_us >= params_.min_drift_span_us) {
    // lower convex hull, the window being in device-time order (monotone chain)
    std::vector<std::pair<double, double>> hull;
    double mean_x = 0;
    for (const Sample& s : window_) {
      const std::pair<double, double> p{x_of(s), y_of(s)};
      mean_x += p.first;
      while (hull.size() >= 2) {
        const auto& a = hull[hull.size() - 2];
        const auto& b = hull.back();
        if ((b.first - a.first) * (p.second - a.second) - (b.second - a.second) * (p.first - a.first) > 0) break;
        hull.pop_back();
      }
      if (!hull.empty() && hull.back().first == p.first) {
        if (p.second >= hull.back().second) continue;
        hull.pop_back();
      }
      hull.push_back(p);
    }
    mean_x /= static_cast<double>(window_.size());
    for (size_t i = 1; i < hull.size(); ++i) {
      if (hull[i].first < mean_x && i + 1 < hull.size()) continue;
      slope = (hull[i].second - hull[i - 1].second) / (hull[i].first - hull[i - 1].first);
      break;
    }
  }
  drift_ = std::clamp(slope, -params_.max_drift, params_.max_drift);
  // the line of that slope under every point
  double intercept = std::numeric_limits<double>::infinity();
  for (const Sample& s : window_) intercept = std::min(intercept, y_of(s) - drift_ * x_of(s));
  offset_at_anchor_ = static_cast<double>(lowest) + intercept;
}

}  // namespace tandem::ultrasonic::marvelmind
