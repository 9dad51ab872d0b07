#include "ultrasonic/marvelmind_source.hpp"

#include <cmath>
#include <variant>

namespace tandem::ultrasonic::marvelmind {

// the IMU's clock without the positions' known latency: its packets are not delayed by the ultrasound
Source::Source(const SourceParams& p)
    : p_(p), clock_(p.clock), imu_clock_([&p] {
        DeviceClockParams c = p.clock;
        c.fixed_latency_us = 0;
        return c;
      }()) {}

void Source::feed(const uint8_t* data, size_t size, Utime host_receive, SourceOutput& out) {
  packets_.clear();
  parser_.feed(data, size, packets_);
  handle(packets_, host_receive, out);
}

void Source::end_stream(Utime host_receive, SourceOutput& out) {
  packets_.clear();
  parser_.finish(packets_);
  handle(packets_, host_receive, out);
  orientation_.reset();
}

std::vector<std::pair<std::string, int64_t>> Source::dropped() const {
  std::vector<std::pair<std::string, int64_t>> d;
  for (auto& [reason, n] : parser_.counters().dropped())
    if (reason != "garbage_bytes") d.emplace_back(reason, n);
  d.emplace_back("other_address", other_address_);
  d.emplace_back("out_of_range", out_of_range_);
  d.emplace_back("bad_time", bad_time_);
  d.emplace_back("bad_quaternion", bad_quaternion_);
  return d;
}

void Source::handle(const std::vector<Packet>& packets, Utime host_receive, SourceOutput& out) {
  for (const Packet& packet : packets) {
    if (const auto* fix = std::get_if<Position>(&packet)) {
      on_position(*fix, host_receive, out);
    } else if (const auto* raw = std::get_if<RawImu>(&packet)) {
      if (p_.publish_imu) on_raw_imu(*raw, host_receive, out);
    } else if (p_.publish_imu) {
      on_fused_imu(std::get<FusedImu>(packet), host_receive);
    }
  }
}

void Source::on_position(const Position& p, Utime host_receive, SourceOutput& out) {
  if (p_.address != 0 && p.address != p_.address) {
    ++other_address_;
    return;
  }
  const double c = std::cos(p_.map_yaw), s = std::sin(p_.map_yaw);
  const std::array<double, 3> u{c * p.x - s * p.y + p_.map_origin[0], s * p.x + c * p.y + p_.map_origin[1],
                                p.z + p_.map_origin[2]};
  if (std::hypot(u[0], u[1], u[2]) > p_.max_range_m) {
    ++out_of_range_;
    return;
  }
  const auto device_us = device_time_us(p.device_time, p.timestamp_ms);
  const auto utime = device_us ? clock_.map(*device_us, host_receive) : std::nullopt;
  if (!utime) {
    ++bad_time_;
    return;
  }
  position_fix_t m{};
  m.utime = *utime;
  m.receive_utime = host_receive;
  for (int i = 0; i < 3; ++i) m.position[i] = u[i];
  m.address = p.address;
  m.flags = p.flags;
  m.seq = fix_seq_++;
  ++accepted_;
  out.fixes.push_back(m);
}

void Source::on_raw_imu(const RawImu& r, Utime host_receive, SourceOutput& out) {
  const double device_us = std::round(static_cast<double>(r.device_time) * p_.imu_tick_s * 1e6);
  const auto utime = imu_clock_.map(static_cast<int64_t>(device_us), host_receive);
  if (!utime) {
    ++bad_time_;
    return;
  }
  const RawImuSi si = to_si(r, p_.imu_scale);
  imu_t m{};
  m.utime = *utime;
  for (int i = 0; i < 3; ++i) {
    m.linear_accel[i] = si.accel[i];
    m.angular_velocity[i] = si.gyro[i];
  }
  m.has_orientation = orientation_ && host_receive - orientation_at_ <= p_.orientation_max_age_us;
  if (m.has_orientation)
    for (int i = 0; i < 4; ++i) m.orientation[i] = (*orientation_)[i];
  else
    m.orientation[0] = 1;
  m.seq = imu_seq_++;
  ++accepted_;
  out.imus.push_back(m);
}

void Source::on_fused_imu(const FusedImu& f, Utime host_receive) {
  const auto& q = f.quaternion;
  const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  if (std::fabs(n - 1) > 0.01) {  // sent × 10000 in int16: a unit quaternion is within 2e-4 of 1
    ++bad_quaternion_;
    return;
  }
  orientation_ = std::array<double, 4>{q[0] / n, q[1] / n, q[2] / n, q[3] / n};
  orientation_at_ = host_receive;
  ++accepted_;
}

}  // namespace tandem::ultrasonic::marvelmind
