#pragma once
// Marvelmind hedgehog streaming protocol (serial/USB), the pure core of the real ultrasonic and
// IMU source: a byte-stream parser fed arbitrary chunks (as read from a serial port or a dump)
// and a device-to-host clock mapper. No I/O, no clock, no LCM. Protocol facts and their sources:
// ../shared/reference/marvelmind.md.
//
// Frame: 0xFF 0x47, uint16 code (LE), uint8 payload length N, payload, CRC-16/MODBUS (LE) over
// all preceding bytes; 7 + N bytes in all.
#include <tandem/time.hpp>

#include <array>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <utility>
#include <variant>
#include <vector>

namespace tandem::ultrasonic::marvelmind {

constexpr uint8_t kSyncDestination = 0xFF;  // broadcast
constexpr uint8_t kSyncStreamed = 0x47;     // streamed data (0x4A, waypoints, is not parsed)
constexpr size_t kHeaderBytes = 5;          // sync (2), code (2), N (1)
constexpr size_t kFrameOverhead = 7;        // header + CRC

// The data codes this parser decodes; any other code with a good CRC is counted as unknown_code.
constexpr uint16_t kCodePositionCm = 0x0001;
constexpr uint16_t kCodeRawImu = 0x0003;
constexpr uint16_t kCodeFusedImu = 0x0005;
constexpr uint16_t kCodePositionMm = 0x0011;
constexpr uint16_t kCodePositionMm64 = 0x0081;

constexpr uint8_t kFlagCoordinatesUnavailable = 0x01;
constexpr uint8_t kFlagTimestampMs = 0x02;  // clear: 1/64 s ticks

// CRC-16/MODBUS: init 0xFFFF, reflected polynomial 0xA001, no final xor.
uint16_t crc16_modbus(const uint8_t* data, size_t size);

// A device timestamp in µs: ms × 1000, or 1/64 s ticks × 15625. Empty if it would overflow.
std::optional<int64_t> device_time_us(int64_t ticks, bool ticks_are_ms);

struct Position {
  uint16_t code = 0;           // 0x0001, 0x0011 or 0x0081
  int64_t device_time = 0;     // device ticks: ms if timestamp_ms, else 1/64 s
  bool timestamp_ms = false;   // flag bit 1
  double x = 0, y = 0, z = 0;  // m, in the beacon map's frame
  uint8_t flags = 0;
  uint8_t address = 0;     // the hedgehog's address
  double heading_rad = 0;  // heading of a paired-beacon set (angle bits 0-11, 0.1° units)
};

// 0x0003: raw counts (the scale factors are not documented, so they are configuration).
struct RawImu {
  std::array<int16_t, 3> accel{};  // counts
  std::array<int16_t, 3> gyro{};   // counts
  std::array<int16_t, 3> mag{};    // counts
  uint32_t device_time = 0;        // device ticks (unit not documented)
};
struct RawImuScale {
  double accel_per_count;  // m/s² per count
  double gyro_per_count;   // rad/s per count
  double mag_per_count;    // T per count
};
struct RawImuSi {
  std::array<double, 3> accel{};  // m/s²
  std::array<double, 3> gyro{};   // rad/s
  std::array<double, 3> mag{};    // T
};
RawImuSi to_si(const RawImu& raw, const RawImuScale& scale);

// 0x0005: the hedgehog's own fusion of ultrasound and IMU.
struct FusedImu {
  std::array<double, 3> position{};      // m
  std::array<double, 4> quaternion{};    // w, x, y, z (unit, as sent × 10000)
  std::array<double, 3> velocity{};      // m/s
  std::array<double, 3> acceleration{};  // m/s²
  uint32_t device_time = 0;              // device ticks (unit not documented)
};

using Packet = std::variant<Position, RawImu, FusedImu>;

// Every byte in is either part of a frame (decoded, or dropped with its reason), discarded as
// garbage, or still pending: bytes_in = frame_bytes + garbage_bytes + pending_bytes().
struct ParserCounters {
  int64_t bytes_in = 0;
  int64_t frame_bytes = 0;  // bytes of frames with a good CRC (decoded or dropped)
  int64_t positions = 0;    // decoded and emitted
  int64_t raw_imu = 0;
  int64_t fused_imu = 0;
  // drop reasons
  int64_t garbage_bytes = 0;            // bytes skipped while looking for a frame start
  int64_t bad_crc = 0;                  // a candidate frame whose CRC does not match
  int64_t bad_length = 0;               // a known code with a length it cannot have
  int64_t unknown_code = 0;             // a good frame of a code this parser does not decode
  int64_t coordinates_unavailable = 0;  // a position with flag bit 0 set
  int64_t truncated = 0;                // a frame start cut off by the end of the stream (finish)
  // the drop reasons as (name, count), in a fixed order, for STATUS and the decode tool
  std::vector<std::pair<std::string, int64_t>> dropped() const;
};

class Parser {
 public:
  // Appends every packet completed by these bytes to out. Chunks may split frames anywhere. A
  // false frame start (in noise, or a cut frame) holds the frames after it until its claimed
  // length has arrived (at most 262 bytes, 23 ms at 115200 baud); they are decoded then.
  void feed(const uint8_t* data, size_t size, std::vector<Packet>& out);
  // The end of the stream (of a dump): what is pending is decoded as far as it goes.
  void finish(std::vector<Packet>& out);
  const ParserCounters& counters() const { return counters_; }
  // bytes held for a frame not yet complete
  size_t pending_bytes() const { return buffer_.size(); }

 private:
  // Decodes the frame starting at buffer_[pos] or drops its first byte; returns the bytes
  // consumed (0: more bytes are needed to decide).
  size_t consume_at(size_t pos, std::vector<Packet>& out);
  void decode(uint16_t code, const uint8_t* payload, std::vector<Packet>& out);

  std::vector<uint8_t> buffer_;  // at most one frame (7 + 255 bytes) plus the newest chunk
  ParserCounters counters_;
};

// Maps device timestamps to host time. Delivery only adds delay, so the points (device_time,
// host_receive − device_time) of a window lie on or above the line offset + drift · device_time
// (the offset including the smallest delivery delay): the fit is the edge of their lower convex
// hull above the window's mean device time (the line under all points closest to them on
// average), its slope the drift. A device clock that goes backwards (restart, wrap) or jumps
// ahead re-anchors the fit.
struct DeviceClockParams {
  Utime window_us = 60 * kMicrosPerSecond;         // µs of device time in the fit
  size_t max_samples = 4096;                       // samples in the fit at most
  Utime min_drift_span_us = 5 * kMicrosPerSecond;  // device-time span before the drift is fitted
  double max_drift = 1e-3;                         // |drift| bound (1000 ppm), s/s
  Utime jump_us = 2 * kMicrosPerSecond;            // device ahead of the fit by more: re-anchor
  Utime fixed_latency_us = 0;                      // known smallest delivery delay, subtracted
};

struct DeviceClockCounters {
  int64_t samples = 0;
  int64_t restarts = 0;  // device time went backwards or jumped ahead: re-anchored
  int64_t refused = 0;   // times out of range (|t| > 2^60 µs)
};

class DeviceClock {
 public:
  explicit DeviceClock(DeviceClockParams params = {}) : params_(params) {}
  // The host utime of a measurement stamped device_us, received at host_receive; never after
  // host_receive. Empty for times out of range.
  std::optional<Utime> map(int64_t device_us, Utime host_receive);
  const DeviceClockCounters& counters() const { return counters_; }
  double drift() const { return drift_; }  // s/s, host minus device rate

 private:
  struct Sample {
    int64_t device_us;
    Utime offset_us;  // host_receive − device_us
  };
  void refit();
  Utime predicted_offset(int64_t device_us) const;

  DeviceClockParams params_;
  DeviceClockCounters counters_;
  std::deque<Sample> window_;
  int64_t anchor_device_us_ = 0;  // the fit's reference point
  double offset_at_anchor_ = 0;   // µs
  double drift_ = 0;              // s/s
};

}  // namespace tandem::ultrasonic::marvelmind
