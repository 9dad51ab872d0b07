// The Marvelmind source on the bus: the real tandem_ultrasonic (source: marvelmind) reads a
// pseudo-terminal standing in for the hedgehog's USB serial port, behind a symlink as a
// /dev/serial/by-id/ path is; the test writes generated streams into the master at the hedgehog's
// rates — positions of every code, raw and fused IMU, and corrupted, cut, noisy, wrong-length,
// foreign and flagged packets, some in bursts — and tandem_ekf runs on what comes out. Then the
// device is unplugged (master closed) and plugged in again as a new pty behind the same path.
#include "bus_support.hpp"
#include "marvelmind_generator.hpp"
#include "pty_support.hpp"
#include "test_support.hpp"

#include <tandem/channels.hpp>
#include <tandem/ekf_state_t.hpp>
#include <tandem/imu_t.hpp>
#include <tandem/position_fix_t.hpp>
#include <tandem/status_t.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>

using namespace tandem;
using namespace tandem::test;
using namespace tandem::test::marvelmind_gen;

namespace {

struct Listener {
  std::vector<position_fix_t> fixes;
  std::vector<Utime> fix_arrival;  // the test's clock
  int64_t imus = 0, imus_with_orientation = 0, ekf_states = 0, ekf_running = 0;
  ekf_state_t last_ekf{};
  std::map<std::string, status_t> status;
  void on_fix(const lcm::ReceiveBuffer*, const std::string&, const position_fix_t* m) {
    fixes.push_back(*m);
    fix_arrival.push_back(wall_utime());
  }
  void on_imu(const lcm::ReceiveBuffer*, const std::string&, const imu_t* m) {
    ++imus;
    imus_with_orientation += m->has_orientation;
  }
  void on_ekf(const lcm::ReceiveBuffer*, const std::string&, const ekf_state_t* m) {
    ++ekf_states;
    if (m->status == ekf_state_t::RUNNING) ++ekf_running;
    last_ekf = *m;
  }
  void on_status(const lcm::ReceiveBuffer*, const std::string&, const status_t* m) { status[m->service] = *m; }
  int64_t counter(const std::string& service, const std::string& name) const {
    auto it = status.find(service);
    if (it == status.end()) return -1;
    for (int i = 0; i < it->second.num_counters; ++i)
      if (it->second.counter_names[size_t(i)] == name) return it->second.counter_values[size_t(i)];
    return 0;
  }
};

// Index k of a position is its z in mm; x and y say which code carried it (0x0001 in whole cm).
struct Expected {
  double x, y, z;
};

// The hedgehog: positions at 10 Hz (every code), raw IMU at 200 Hz, fused IMU at 50 Hz, device
// time in ms from a start of its own; in phase 1 damage between the packets, some in bursts.
class Hedgehog {
 public:
  static constexpr Utime kPositionPeriod = 100'000, kImuPeriod = 5'000;
  explicit Hedgehog(Utime start) : t0_(start), next_pos_(start), next_imu_(start) {}
  StreamBuilder damage{7};  // the damage written, with the drops it must cause
  std::map<int64_t, Expected> sent;
  int64_t positions_written = 0;
  int64_t bytes_written = 0;

  // Writes what is due by `now` into `pty`; `damaged`: phase 1's damage and bursts too.
  void run_until(Pty& pty, Utime now, bool damaged) {
    Bytes out;
    while (next_imu_ <= now) {
      const auto ms = static_cast<uint32_t>((next_imu_ - t0_) / 1000 + 5000);
      append(out, raw_imu_frame({0, 0, 16384, 0, 0, 0, 0, 0, 0}, ms));
      if (imu_count_++ % 4 == 0)
        append(out, fused_imu_frame({800, -800, 0}, {10000, 0, 0, 0}, {0, 0, 0}, {0, 0, 0}, ms));
      next_imu_ += kImuPeriod;
    }
    while (next_pos_ <= now) {
      const int64_t k = k_++;
      const int64_t ms = (next_pos_ - t0_) / 1000 + 5000;
      PositionSpec s{};
      if (k % 10 == 0) {  // whole cm
        s = {kPositionCm, ms, 80, -80, static_cast<int32_t>(k / 10), 0x02, 9, 0};
        sent[k] = {0.8, -0.8, (k / 10) / 100.0};
      } else {
        const uint16_t code = k % 2 ? kPositionMm : kPositionMm64;
        const auto x = static_cast<int32_t>(800 + k % 5 - 2);
        s = {code, ms, x, -800, static_cast<int32_t>(k), 0x02, 9, 0};
        sent[k] = {x / 1000.0, -0.8, k / 1000.0};
      }
      if (damaged) {
        StreamBuilder& d = damage;
        const size_t before = d.bytes.size();
        switch (k % 9) {
          case 1:
            d.corrupted(position_frame(s));
            break;
          case 2:
            d.cut(position_frame(s));
            break;
          case 3:
            d.noise(1 + static_cast<size_t>(k % 37));
            break;
          case 4:
            d.bad_length();
            break;
          case 5:
            d.unknown_code();
            break;
          case 6:
            d.unavailable(s);
            break;
          default:
            break;
        }
        out.insert(out.end(), d.bytes.begin() + static_cast<std::ptrdiff_t>(before), d.bytes.end());
      }
      append(out, position_frame(s));
      ++positions_written;
      next_pos_ += kPositionPeriod;
    }
    // bursts: in phase 1 every second's last 300 ms are held back and go out at once (a stalled USB)
    const bool hold = damaged && (now - t0_) % 1'000'000 >= 700'000;
    pending_.insert(pending_.end(), out.begin(), out.end());
    if (hold || pending_.empty()) return;
    REQUIRE(pty.write(pending_));
    bytes_written += static_cast<int64_t>(pending_.size());
    pending_.clear();
  }
  void drop_pending() { pending_.clear(); }

 private:
  static void append(Bytes& out, const Bytes& f) { out.insert(out.end(), f.begin(), f.end()); }
  Utime t0_, next_pos_, next_imu_;
  int64_t k_ = 0, imu_count_ = 0;
  Bytes pending_;
};

}  // namespace

TEST_CASE(
    "bus marvelmind: the pty-fed service publishes ULTRASONIC at the packet rate, exact, the EKF runs on it, "
    "and an unplugged device resumes") {
  namespace fs = std::filesystem;
  const fs::path dir = out_path("bus_marvelmind");
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path link = dir / "ttyHEDGEHOG";
  auto point_link_at = [&](const std::string& target) {  // atomically, as udev replaces a by-id link
    const fs::path tmp = dir / "link.tmp";
    fs::remove(tmp);
    fs::create_symlink(target, tmp);
    fs::rename(tmp, link);
  };
  auto pty = std::make_unique<Pty>();
  point_link_at(pty->slave_path());
  const std::string profile = (dir / "profile.yaml").string();
  {
    std::ofstream f(profile);
    f << "bus:\n  lcm_url: \"" << kBusUrl << "\"\n"
      << "ultrasonic:\n  source: marvelmind\n  marvelmind:\n    device: " << link.string() << "\n"
      << "    baud: 115200\n    reopen_s: 0.5\n    address: 9\n    publish_imu: true\n"
      << "    imu: {accel_per_count: 0.000598550415039062, gyro_per_count: 0.001, tick_s: 0.001}\n";
  }

  lcm::LCM lcm(kBusUrl);
  REQUIRE(lcm.good());
  Listener l;
  lcm.subscribe(channel::kUltrasonic, &Listener::on_fix, &l)->setQueueCapacity(10000);
  lcm.subscribe(channel::kImu, &Listener::on_imu, &l)->setQueueCapacity(10000);
  lcm.subscribe(channel::kEkfState, &Listener::on_ekf, &l)->setQueueCapacity(10000);
  lcm.subscribe(channel::kStatus, &Listener::on_status, &l)->setQueueCapacity(1000);
  Process us({bin("tandem_ultrasonic"), "--config", profile, "--lcm-url", kBusUrl},
             (dir / "ultrasonic.stderr").string());
  Process ekf({bin("tandem_ekf"), "--config", sim_profile(), "--lcm-url", kBusUrl}, (dir / "ekf.stderr").string());
  REQUIRE(pump_until(lcm, 5, [&] { return l.counter("ultrasonic", "serial_opens") == 1 && l.status.count("ekf"); }));

  // phase 1: 8 s of the hedgehog with damage and bursts
  Hedgehog hedgehog(wall_utime());
  const Utime phase1_end = wall_utime() + from_seconds(8);
  while (wall_utime() < phase1_end) {
    hedgehog.run_until(*pty, wall_utime(), true);
    lcm.handleTimeout(1);
  }
  hedgehog.run_until(*pty, wall_utime(), false);  // what a burst held back
  const int64_t phase1_positions = hedgehog.positions_written;
  // everything read before the plug is pulled, so the drop counts below are exact
  REQUIRE(pump_until(lcm, 4, [&] { return l.counter("ultrasonic", "serial_bytes") == hedgehog.bytes_written; }));
  const size_t phase1_fixes = l.fixes.size();
  const int64_t ekf_running_phase1 = l.ekf_running;
  const ekf_state_t ekf_phase1 = l.last_ekf;

  // the rate: fixes over the phase, by the service's delivery stamps (bursts included)
  REQUIRE(phase1_fixes > 40);
  const double span_s = to_seconds(l.fixes[phase1_fixes - 1].receive_utime - l.fixes[0].receive_utime);
  const double rate_hz = static_cast<double>(phase1_fixes - 1) / span_s;
  std::printf("marvelmind bus: %zu of %lld positions published in phase 1, %.2f Hz (sent at 10 Hz); IMU %lld\n",
              phase1_fixes, static_cast<long long>(phase1_positions), rate_hz, static_cast<long long>(l.imus));
  CHECK(rate_hz == Approx(10).epsilon(0.05));
  CHECK(static_cast<int64_t>(phase1_fixes) >= phase1_positions * 95 / 100);  // LCM may lose a few; seq counts them
  int32_t last_seq = -1;  // the service published every one (what LCM lost, its seq shows)
  for (size_t i = 0; i < phase1_fixes; ++i) last_seq = std::max(last_seq, l.fixes[i].seq);
  CHECK(last_seq == phase1_positions - 1);

  // the EKF ran on it
  CHECK(ekf_running_phase1 > 200);
  CHECK(ekf_phase1.status == ekf_state_t::RUNNING);
  CHECK(std::hypot(ekf_phase1.state[0] - 0.8, ekf_phase1.state[1] + 0.8) < 0.005);
  CHECK(l.imus_with_orientation > l.imus * 9 / 10);

  // phase 2: unplugged for a second, then a new device behind the same path
  pty->close_master();
  REQUIRE(pump_until(lcm, 3, [&] { return l.counter("ultrasonic", "serial_lost") == 1; }));
  CHECK(l.status["ultrasonic"].state == status_t::DEGRADED);
  CHECK(l.status["ultrasonic"].message.find(link.string()) != std::string::npos);
  pump_until(lcm, 1, [] { return false; });
  pty = std::make_unique<Pty>();
  point_link_at(pty->slave_path());
  const Utime plugged = wall_utime();
  const size_t fixes_before = l.fixes.size();
  hedgehog.drop_pending();
  Utime resumed = 0;
  const Utime phase2_end = plugged + from_seconds(4);
  while (wall_utime() < phase2_end) {
    hedgehog.run_until(*pty, wall_utime(), false);
    lcm.handleTimeout(1);
    if (!resumed && l.fixes.size() > fixes_before) resumed = l.fix_arrival[fixes_before];
  }
  REQUIRE(resumed != 0);
  std::printf("marvelmind bus: ULTRASONIC resumed %.3f s after the device came back\n", to_seconds(resumed - plugged));
  CHECK(to_seconds(resumed - plugged) < 2.0);
  CHECK(l.fixes.size() - fixes_before >= 20);
  REQUIRE(pump_until(lcm, 3, [&] { return l.counter("ultrasonic", "serial_opens") == 2; }));
  CHECK(pump_until(lcm, 3, [&] { return l.status["ultrasonic"].state == status_t::OK; }));

  // garbage never gave a wrong position: every fix is exactly one that was sent, each once
  std::set<int64_t> seen;
  int64_t wrong = 0, repeated = 0;
  for (const auto& f : l.fixes) {
    const auto k = static_cast<int64_t>(std::llround(f.position[2] * 1000));
    const auto it = hedgehog.sent.find(k);
    if (it == hedgehog.sent.end() || f.position[0] != it->second.x || f.position[1] != it->second.y ||
        f.position[2] != it->second.z || f.address != 9 || f.utime > f.receive_utime)
      ++wrong;
    if (!seen.insert(k).second) ++repeated;
  }
  CHECK(wrong == 0);
  CHECK(repeated == 0);

  // every dropped packet counted by its reason (phase 2 was clean)
  for (const auto& [reason, n] : hedgehog.damage.dropped) {
    INFO(reason);
    CHECK(l.counter("ultrasonic", "bad:marvelmind " + reason) == n);
  }
  CHECK(hedgehog.damage.dropped.size() == 4);  // bad_crc, bad_length, unknown_code, coordinates_unavailable
  CHECK(l.counter("ultrasonic", "marvelmind_garbage_bytes") >= hedgehog.damage.noise_bytes);
  CHECK(us.stop() == 0);
  CHECK(ekf.stop() == 0);
}
