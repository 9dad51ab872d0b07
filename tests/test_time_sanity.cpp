// Time sanity: one bad stamp (INT64_MAX, +1 h, random) on a stream is counted and dropped and
// never freezes the stream; a stream whose clock really jumped re-anchors on a consistent run.
#include "test_support.hpp"

#include <tandem/channels.hpp>
#include <tandem/ekf_state_t.hpp>
#include <tandem/imu_t.hpp>
#include <tandem/input_checks.hpp>
#include <tandem/loop_host.hpp>
#include <tandem/mobile_command_t.hpp>
#include <tandem/pose_t.hpp>
#include <tandem/position_fix_t.hpp>
#include <tandem/wheel_ticks_t.hpp>

#include "node_registry.hpp"

#include <catch2/catch.hpp>

#include <climits>
#include <map>

using namespace tandem;

TEST_CASE(
    "time sanity: UtimeGate drops a jump ahead, a backwards and a far-future stamp, and re-anchors on a consistent "
    "run") {
  UtimeGate g("IMU", {2.0, 2.0, 10, false});
  std::string why;
  const Utime t0 = 1700000000000000;
  CHECK(g.admit(t0, t0, &why) == UtimeGate::Verdict::Accept);
  CHECK(g.admit(t0 + 5000, t0 + 5000, &why) == UtimeGate::Verdict::Accept);
  CHECK(g.admit(INT64_MAX, t0 + 6000, &why) == UtimeGate::Verdict::Reject);
  CHECK(why == "IMU: utime ahead of the clock");
  CHECK(g.admit(t0 + 3600000000LL, 0, &why) == UtimeGate::Verdict::Reject);  // no clock: the jump counts
  CHECK(why == "IMU: utime jumps ahead");
  CHECK(g.admit(t0 + 10000, t0 + 10000, &why) == UtimeGate::Verdict::Accept);  // the stream goes on
  CHECK(g.admit(t0 + 10000, t0 + 10000, &why) == UtimeGate::Verdict::Reject);
  CHECK(why == "IMU: utime not increasing");
  SECTION("a source whose clock went back for good is followed again after 10 samples") {
    Utime t = t0 - from_seconds(30);
    int rejected = 0;
    UtimeGate::Verdict v = UtimeGate::Verdict::Reject;
    while ((v = g.admit(t, t0 + 20000, &why)) == UtimeGate::Verdict::Reject) {
      ++rejected;
      t += 5000;
    }
    CHECK(v == UtimeGate::Verdict::Reanchor);
    CHECK(rejected == 9);
    CHECK(g.admit(t + 5000, t0 + 20000, &why) == UtimeGate::Verdict::Accept);
  }
}

namespace {
// The backup stage and the robot in simulated time; bad messages injected at `at_s` as if they
// arrived then. Counts every channel's messages after `at_s`.
struct BackupRun {
  LoopHost host;
  std::map<std::string, int> after;
  Utime t0 = 1700000000000000, inject = 0;
  std::vector<ekf_state_t> ekf;
  std::vector<pose_t> truth;
  BackupRun() {
    Config profile = Config::load_file(test::sim_profile());
    for (const char* n : {"sim_world", "imu", "ultrasonic", "wheel_odometry", "ekf"}) {
      Config section = profile.section(n);
      host.add_node(n, node_spec(n).make(section, profile));
    }
    host.set_tap([this](const std::string& ch, const std::vector<uint8_t>& b, Utime t) {
      if (inject && t > inject) ++after[ch];
      if (ch == channel::kEkfState) {
        ekf_state_t m;
        if (decode_bounded(m, b.data(), b.size())) ekf.push_back(m);
      } else if (ch == channel::kGroundTruth) {
        pose_t m;
        if (decode_bounded(m, b.data(), b.size())) truth.push_back(m);
      }
    });
    host.start(t0);
  }
  template <class T>
  void inject_at(double s, const char* ch, const T& m) {
    host.run_until(t0 + from_seconds(s));
    inject = host.now();
    std::vector<uint8_t> b(static_cast<size_t>(m.getEncodedSize()));
    m.encode(b.data(), 0, static_cast<int>(b.size()));
    host.push(ch, b, host.now());
  }
  void run_to(double s) { host.run_until(t0 + from_seconds(s)); }
};
}  // namespace

TEST_CASE("time sanity in the nodes: one IMU stamped INT64_MAX or +1 h -> EKF_STATE goes on at 200 Hz") {
  for (const Utime bad :
       {Utime{INT64_MAX}, Utime{1700000000000000 + 8 * kMicrosPerSecond + 3600LL * kMicrosPerSecond}}) {
    BackupRun r;
    imu_t m{};
    m.utime = bad;
    m.linear_accel[2] = 9.8;
    m.orientation[0] = 1;
    r.inject_at(8, channel::kImu, m);
    r.run_to(18);
    INFO("bad utime " << bad);
    CHECK(r.after[channel::kEkfState] >= r.after[channel::kImu] - 1);  // the bad one is not answered
    CHECK(r.after[channel::kEkfState] > 1990);
    CHECK(r.host.status_of("ekf")->dropped_bad_input() == 1);
    CHECK(r.ekf.back().status == ekf_state_t::RUNNING);
  }
}

TEST_CASE("time sanity in the nodes: one ULTRASONIC, WHEEL_TICKS or GROUND_TRUTH stamped +1 h freezes nothing") {
  const Utime late = 1700000000000000 + 3608LL * kMicrosPerSecond;
  SECTION("ULTRASONIC: later fixes are still accepted") {
    BackupRun r;
    position_fix_t f{};
    f.utime = late;
    f.receive_utime = late;
    f.position[0] = 0.5;
    r.inject_at(8, channel::kUltrasonic, f);
    const int accepted_before = r.ekf.back().fixes_accepted;
    r.run_to(18);
    CHECK(r.ekf.back().fixes_accepted > accepted_before + 25);
    CHECK(r.host.status_of("ekf")->dropped_bad_input() == 1);
  }
  SECTION("WHEEL_TICKS: WHEEL_ODOMETRY goes on") {
    BackupRun r;
    wheel_ticks_t w{};
    w.utime = late;
    r.inject_at(8, channel::kWheelTicks, w);
    r.run_to(18);
    CHECK(r.after[channel::kWheelOdometry] > 490);
    CHECK(r.host.status_of("wheel_odometry")->dropped_bad_input() == 1);
  }
  SECTION("GROUND_TRUTH: IMU and EKF_STATE go on") {
    BackupRun r;
    pose_t g{};
    g.utime = late;
    g.orientation[0] = 1;
    r.inject_at(8, channel::kGroundTruth, g);
    r.run_to(18);
    CHECK(r.after[channel::kImu] > 1990);
    CHECK(r.after[channel::kEkfState] > 1990);
    CHECK(r.host.status_of("imu")->dropped_bad_input() == 1);
  }
}

TEST_CASE("time sanity in the nodes: a MOBILE_COMMAND stop with a random stamp does not stop the robot") {
  BackupRun r;
  mobile_command_t m{};
  m.utime = 987654321987654321;  // far in the future
  m.stop = true;
  r.inject_at(10, channel::kMobileCommand, m);
  r.run_to(14);
  const pose_t& g = r.truth.back();
  CHECK(std::hypot(g.velocity[0], g.velocity[1]) > 0.09);
  CHECK(r.host.status_of("sim_world")->dropped_bad_input() == 1);
}
