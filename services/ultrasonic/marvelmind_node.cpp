#include "ultrasonic/marvelmind_node.hpp"

#include "ultrasonic/marvelmind_source.hpp"
#include "ultrasonic/recorded_stream.hpp"
#include "ultrasonic/serial_port.hpp"

#include <tandem/channels.hpp>

#include <spdlog/spdlog.h>

#include <cmath>
#include <optional>

namespace tandem::ultrasonic {
namespace {

using marvelmind::Source;
using marvelmind::SourceOutput;
using marvelmind::SourceParams;

struct MarvelmindParams {
  std::string device;
  int baud = 115200;
  Utime reopen_us = 500'000;
  double recording_bytes_per_s = 0;  // a recording's pace; 0: the line's, baud / 10
  Utime recording_chunk_us = 5'000;
  SourceParams source;
};

MarvelmindParams parse(const Config& section) {
  const Config c = section.section("marvelmind", "The Marvelmind hedgehog on a serial port (source: marvelmind).");
  MarvelmindParams p;
  p.device = c.string("device",
                      "serial device of the hedgehog (/dev/ttyACM0, a /dev/serial/by-id/ link); a regular file is a "
                      "recording of its bytes (cat /dev/ttyACM0 > dump.bin), read paced from timers, live, in replay "
                      "and in simulated time, once");
  c.check(!p.device.empty(), "device", "must be a device path");
  p.baud = static_cast<int>(
      c.integer("baud", 50, 4000000, {"baud", "the hedgehog's serial rate, 8N1 (the Dashboard's setting)"}, 115200));
  c.check(SerialPort::baud_supported(p.baud), "baud", "is not a rate termios can set (9600, 115200, 500000, ...)");
  p.reopen_us = from_seconds(
      c.number("reopen_s", 0.05, 10, {"s", "period of the attempts to reopen a device that failed or went away"}, 0.5));
  p.recording_bytes_per_s = c.number(
      "recording_bytes_per_s", 0, 1e6,
      {"B/s", "pace of a recording (device a regular file; a capture has no timing): 0 is the line's, baud / 10"}, 0.0);
  if (p.recording_bytes_per_s == 0) p.recording_bytes_per_s = p.baud / 10.0;
  p.recording_chunk_us = from_seconds(
      c.number("recording_chunk_s", 0.001, 1, {"s", "a recording is read in chunks of this much of its pace"}, 0.005));
  SourceParams& s = p.source;
  s.address = static_cast<int>(c.integer("address", 0, 255, {"1", "the hedgehog's address (0: any)"}, 0));
  const auto origin = c.numbers("map_origin", 3, -100, 100, {"m", "origin of the beacon map in U, x y z"},
                                std::vector<double>{0, 0, 0});
  for (int i = 0; i < 3; ++i) s.map_origin[size_t(i)] = origin[size_t(i)];
  s.map_yaw = c.number("map_yaw", -M_PI, M_PI, {"rad", "yaw of the beacon map's x axis in U"}, 0.0);
  s.max_range_m =
      c.number("max_range_m", 1, 1e4, {"m", "a fix farther from U's origin is absurd: dropped and counted"}, 100);
  s.clock.fixed_latency_us = from_seconds(c.number(
      "latency_s", 0, 2,
      {"s", "known smallest delay from measurement to delivery of a position (the stream cannot show it)"}, 0.0));
  s.publish_imu = c.boolean("publish_imu",
                            "publish the hedgehog's raw IMU (0x0003) on IMU, orientation from its fused IMU (0x0005); "
                            "the imu service is then not run",
                            false);
  if (s.publish_imu || c.describing()) {
    const Config imu = c.section("imu", "Scale of the hedgehog's IMU packets (publish_imu): not in the protocol.");
    s.imu_scale.accel_per_count =
        imu.number("accel_per_count", 1e-9, 1, {"m/s^2", "accelerometer, per count (from the IMU's datasheet)"});
    s.imu_scale.gyro_per_count =
        imu.number("gyro_per_count", 1e-9, 1, {"rad/s", "gyroscope, per count (from the IMU's datasheet)"});
    s.imu_scale.mag_per_count = 0;  // not published
    s.imu_tick_s = imu.number("tick_s", 1e-6, 1, {"s", "time per tick of the IMU packets' timestamp"});
    s.orientation_max_age_us = from_seconds(imu.number(
        "orientation_max_age_s", 0.001, 10, {"s", "a fused orientation older than this is not published"}, 0.1));
  }
  return p;
}

class MarvelmindNode : public Node {
 public:
  explicit MarvelmindNode(MarvelmindParams p) : p_(std::move(p)), source_(p_.source) {}

  void start(NodeContext& ctx) override {
    ctx_ = &ctx;
    ctx.advertise(channel::kUltrasonic);
    if (p_.source.publish_imu) ctx.advertise(channel::kImu);
    ctx.status().on_report([this](StatusCounters& st) { report(st); });
    open(ctx.now());
    ctx.every(p_.reopen_us, [this](Utime now) {
      if (!port_ && !recording_ && !recording_ended_) open(now);
    });
  }

 private:
  void open(Utime now) {
    if (RecordedStream::is_recording(p_.device)) {
      open_recording(now);
      return;
    }
    try {
      port_.emplace(p_.device, p_.baud);
      watch_ = ctx_->watch_fd(port_->fd(), [this](Utime now) { on_readable(now); });
    } catch (const SerialError& e) {
      port_.reset();
      failed_open(e);
      return;
    }
    ctx_->status().count("serial_opens");
    spdlog::info("ultrasonic: reading {} at {} baud", p_.device, p_.baud);
    last_error_.clear();
    ctx_->status().set_state(status_t::OK, "reading " + p_.device);
  }

  void on_readable(Utime) {
    size_t total = 0;
    try {
      // at most 64 KB per wake-up, so the bus and the timers keep their turn in a flood
      for (int i = 0; i < 16; ++i) {
        const size_t n = port_->read_some(buf_, sizeof buf_);
        if (n == 0) break;
        total += n;
        ctx_->status().count("serial_bytes", static_cast<int64_t>(n));
        out_.fixes.clear();
        out_.imus.clear();
        source_.feed(buf_, n, ctx_->now(), out_);
        publish();
      }
      if (total == 0 && port_->hung_up()) throw SerialError(p_.device + ": hung up");
    } catch (const SerialError& e) {
      lost(e.what());
    }
  }

  // A recording (a regular file): no descriptor to watch, its bytes are due at the line's pace and
  // read from a chain of timers at absolute times start + k chunks, with host time = the chunk's.
  void open_recording(Utime now) {
    try {
      recording_.emplace(p_.device, p_.recording_bytes_per_s, now);
    } catch (const SerialError& e) {
      recording_.reset();
      failed_open(e);
      return;
    }
    ctx_->status().count("recording_opens");
    spdlog::info("ultrasonic: reading the recording {} at {} B/s", p_.device, p_.recording_bytes_per_s);
    last_error_.clear();
    ctx_->status().set_state(status_t::OK, "reading the recording " + p_.device);
    next_chunk(now, 1);
  }

  void next_chunk(Utime start, int64_t k) {
    ctx_->at(start + k * p_.recording_chunk_us, [this, start, k](Utime) {
      if (on_chunk()) next_chunk(start, k + 1);
    });
  }

  // Feeds the bytes due now; false once the recording ended (then no timer is set again).
  bool on_chunk() {
    try {
      while (const size_t n = recording_->read_due(ctx_->now(), buf_, sizeof buf_)) {
        ctx_->status().count("recording_bytes", static_cast<int64_t>(n));
        out_.fixes.clear();
        out_.imus.clear();
        source_.feed(buf_, n, ctx_->now(), out_);
        publish();
      }
    } catch (const SerialError& e) {
      ended(e.what());
      return false;
    }
    if (!recording_->ended()) return true;
    ended("end of the recording " + p_.device + " after " + std::to_string(recording_->bytes_read()) + " bytes");
    return false;
  }

  // The recording is over (its end or a read error): what it cut off is dropped as truncated, and it
  // is not read again (a restart of the service reads it anew).
  void ended(const std::string& why) {
    recording_.reset();
    recording_ended_ = true;
    out_.fixes.clear();
    out_.imus.clear();
    source_.end_stream(ctx_->now(), out_);
    publish();
    ctx_->status().count("recording_ended");
    spdlog::info("ultrasonic: {}; not reopened", why);
    ctx_->status().set_state(status_t::DEGRADED, why + " (not reopened)");
  }

  void failed_open(const SerialError& e) {
    ctx_->status().count("serial_open_failures");
    if (last_error_ != e.what())
      spdlog::warn("ultrasonic: {}; retrying every {} s", e.what(), to_seconds(p_.reopen_us));
    last_error_ = e.what();
    ctx_->status().set_state(status_t::DEGRADED, std::string(e.what()) + " (retrying)");
  }

  // The device went away: stop watching, close, reopen from the timer.
  void lost(const std::string& why) {
    ctx_->unwatch_fd(watch_);
    port_.reset();
    out_.fixes.clear();
    out_.imus.clear();
    source_.end_stream(ctx_->now(), out_);
    publish();
    ctx_->status().count("serial_lost");
    spdlog::warn("ultrasonic: {}; reopening every {} s", why, to_seconds(p_.reopen_us));
    last_error_ = why;
    ctx_->status().set_state(status_t::DEGRADED, why + " (reopening)");
  }

  void publish() {
    for (const auto& f : out_.fixes) ctx_->publish(channel::kUltrasonic, f);
    for (const auto& m : out_.imus) ctx_->publish(channel::kImu, m);
    // every packet that was not published, by reason, also in dropped_bad_input
    const auto dropped = source_.dropped();
    if (seen_.size() != dropped.size()) seen_.assign(dropped.size(), 0);
    for (size_t i = 0; i < dropped.size(); ++i) {
      for (; seen_[i] < dropped[i].second; ++seen_[i]) ctx_->status().drop_bad_input("marvelmind " + dropped[i].first);
    }
    for (; accepted_ < source_.accepted(); ++accepted_) ctx_->status().count_in();
  }

  void report(StatusCounters& st) {
    const auto& c = source_.parser_counters();
    st.set("marvelmind_positions", c.positions);
    st.set("marvelmind_raw_imu", c.raw_imu);
    st.set("marvelmind_fused_imu", c.fused_imu);
    st.set("marvelmind_garbage_bytes", c.garbage_bytes);
    st.set("marvelmind_clock_restarts", source_.clock_restarts());
    st.set("marvelmind_clock_drift_ppb", std::llround(source_.clock_drift() * 1e9));
  }

  MarvelmindParams p_;
  Source source_;
  NodeContext* ctx_ = nullptr;
  std::optional<SerialPort> port_;
  std::optional<RecordedStream> recording_;
  bool recording_ended_ = false;
  int watch_ = 0;
  std::string last_error_;
  SourceOutput out_;
  std::vector<int64_t> seen_;  // drops by reason already on STATUS
  int64_t accepted_ = 0;       // packets used, already counted in
  uint8_t buf_[4096];
};

}  // namespace

std::unique_ptr<Node> make_marvelmind_node(const Config& c) { return std::make_unique<MarvelmindNode>(parse(c)); }

}  // namespace tandem::ultrasonic
