#pragma once
// The Marvelmind source's core: what the node reads from the serial port (any chunk, with the
// host time of the read) in, ULTRASONIC fixes and IMU samples out. The parser core frames and
// decodes, a DeviceClock per stream maps the hedgehog's timestamps to host time (utime = the
// measurement, receive_utime = the read), the beacon map is placed in U, and every packet that
// is not published is counted by reason. Pure: no I/O, no clock, no LCM, so recorded bytes can
// drive it as the device does.
#include "ultrasonic/marvelmind_parser.hpp"

#include <tandem/imu_t.hpp>
#include <tandem/position_fix_t.hpp>

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace tandem::ultrasonic::marvelmind {

struct SourceParams {
  int address = 0;                            // the hedgehog's address; 0: any
  std::array<double, 3> map_origin{0, 0, 0};  // m, the beacon map's origin in U
  double map_yaw = 0;                         // rad, the map's x axis against U's, about z
  double max_range_m = 100;                   // fixes farther from U's origin are absurd: dropped
  DeviceClockParams clock;                    // positions' clock (fixed_latency_us: known delay)
  bool publish_imu = false;                   // raw IMU packets (0x0003) as IMU samples
  RawImuScale imu_scale{0, 0, 0};             // counts to SI (not documented by the protocol)
  double imu_tick_s = 0.001;                  // s per tick of the IMU timestamps (not documented)
  Utime orientation_max_age_us = 100'000;     // the newest fused IMU (0x0005) gives orientation
};

struct SourceOutput {
  std::vector<position_fix_t> fixes;
  std::vector<imu_t> imus;
};

class Source {
 public:
  explicit Source(const SourceParams& p);
  // Bytes as one read returned them, at host time `host_receive`.
  void feed(const uint8_t* data, size_t size, Utime host_receive, SourceOutput& out);
  // The stream ended (the device went away): a frame cut off by it is dropped as truncated, frames
  // held behind a false start are decoded. The next feed starts a new stream.
  void end_stream(Utime host_receive, SourceOutput& out);

  // Packets not published, by reason, in a fixed order: the parser's (bad_crc, bad_length,
  // unknown_code, coordinates_unavailable, truncated) and this source's (other_address,
  // out_of_range, bad_time, bad_quaternion). Garbage bytes are not packets: garbage_bytes().
  std::vector<std::pair<std::string, int64_t>> dropped() const;
  // packets used: fixes and IMU samples out, fused orientations taken
  int64_t accepted() const { return accepted_; }
  int64_t garbage_bytes() const { return parser_.counters().garbage_bytes; }
  const ParserCounters& parser_counters() const { return parser_.counters(); }
  // device clock re-anchorings (a restarted hedgehog), positions and IMU
  int64_t clock_restarts() const { return clock_.counters().restarts + imu_clock_.counters().restarts; }
  double clock_drift() const { return clock_.drift(); }

 private:
  void handle(const std::vector<Packet>& packets, Utime host_receive, SourceOutput& out);
  void on_position(const Position& p, Utime host_receive, SourceOutput& out);
  void on_raw_imu(const RawImu& r, Utime host_receive, SourceOutput& out);
  void on_fused_imu(const FusedImu& f, Utime host_receive);

  SourceParams p_;
  Parser parser_;
  DeviceClock clock_, imu_clock_;
  std::vector<Packet> packets_;  // scratch
  int32_t fix_seq_ = 0, imu_seq_ = 0;
  int64_t accepted_ = 0, other_address_ = 0, out_of_range_ = 0, bad_time_ = 0, bad_quaternion_ = 0;
  std::optional<std::array<double, 4>> orientation_;  // the newest fused IMU's, normalised
  Utime orientation_at_ = 0;                          // host time it arrived
};

}  // namespace tandem::ultrasonic::marvelmind
