// The arm service's `source: ur_rtde` as an executable against a fake UR controller on loopback
// (tests/fake_ur_controller.hpp), ARM_COMMAND and ARM_STATE on LCM in a private network namespace.
#include "bus_support.hpp"
#include "fake_ur_controller.hpp"
#include "test_support.hpp"

#include <tandem/arm_command_t.hpp>
#include <tandem/arm_kinematics.hpp>
#include <tandem/arm_state_t.hpp>
#include <tandem/channels.hpp>
#include <tandem/status_t.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <set>

using namespace tandem;
using namespace tandem::test;

namespace {

double now_s() { return to_seconds(wall_utime()); }

struct Arm {
  std::vector<arm_state_t> states;
  std::vector<double> state_times;  // wall s at receipt
  std::vector<status_t> status;
  void on_state(const lcm::ReceiveBuffer*, const std::string&, const arm_state_t* m) {
    states.push_back(*m);
    state_times.push_back(now_s());
  }
  void on_status(const lcm::ReceiveBuffer*, const std::string&, const status_t* m) {
    if (m->service == "arm") status.push_back(*m);
  }
  int64_t counter(const std::string& name) const {
    if (status.empty()) return -1;
    const status_t& s = status.back();
    for (int i = 0; i < s.num_counters; ++i)
      if (s.counter_names[i] == name) return s.counter_values[i];
    return -1;
  }
};

struct Cell {
  FakeUrController fake;
  lcm::LCM lcm{kBusUrl};
  Arm arm;
  std::unique_ptr<Process> service;
  explicit Cell(const std::string& name, const std::vector<std::string>& extra = {}) {
    REQUIRE(lcm.good());
    lcm.subscribe(channel::kArmState, &Arm::on_state, &arm);
    lcm.subscribe(channel::kStatus, &Arm::on_status, &arm);
    std::vector<std::string> argv = {bin("tandem_arm"),
                                     "--config",
                                     sim_profile(),
                                     "--lcm-url",
                                     kBusUrl,
                                     "--set",
                                     "arm.source=ur_rtde",
                                     "--set",
                                     "arm.ur_rtde.host=127.0.0.1",
                                     "--set",
                                     "arm.ur_rtde.rtde_port=" + std::to_string(fake.rtde_port()),
                                     "--set",
                                     "arm.ur_rtde.script_port=" + std::to_string(fake.script_port())};
    argv.insert(argv.end(), extra.begin(), extra.end());
    service = std::make_unique<Process>(argv, out_path(name + ".stderr"));
  }
  void pump(double seconds) {
    const double end = now_s() + seconds;
    while (now_s() < end) lcm.handleTimeout(5);
  }
  template <class Pred>
  bool wait(double timeout_s, Pred pred) {
    return pump_until(lcm, timeout_s, pred);
  }
  double last_publish = 0;  // wall s of the last ARM_COMMAND
  // ARM_COMMAND at `hz` for `seconds`: q0 + a slow sine on every joint; returns the targets sent
  std::vector<std::array<double, 6>> command(const std::array<double, 6>& q0, double hz, double seconds) {
    std::vector<std::array<double, 6>> sent;
    const double t0 = now_s();
    double next = t0;
    while (now_s() < t0 + seconds) {
      const double t = now_s() - t0;
      arm_command_t m{};
      m.utime = wall_utime();
      m.num_joints = 6;
      std::array<double, 6> q;
      for (int j = 0; j < 6; ++j) q[j] = q0[j] + 0.05 * std::sin(2 * M_PI * 0.5 * t + j);
      m.joint_position = std::vector<double>(q.begin(), q.end());
      lcm.publish(channel::kArmCommand, &m);
      last_publish = now_s();
      sent.push_back(q);
      next += 1.0 / hz;
      while (now_s() < next) lcm.handleTimeout(1);
    }
    return sent;
  }
};

// An output data package of the service's recipe (timestamp, 3 x VECTOR6D, UINT32), `q` in every
// vector, with its size field as given (the right one is 160).
std::vector<uint8_t> package(uint8_t recipe, double q, uint16_t size = 160) {
  std::vector<uint8_t> b = {uint8_t(size >> 8), uint8_t(size), 'U', recipe};
  auto put = [&](double d) {
    uint64_t u;
    std::memcpy(&u, &d, 8);
    for (int i = 7; i >= 0; --i) b.push_back(uint8_t(u >> (8 * i)));
  };
  put(60.0);
  for (int i = 0; i < 18; ++i) put(q);
  b.insert(b.end(), {0, 0, 0, 2});
  b.resize(size, 0);
  return b;
}

// every ARM_STATE's joints are one of the packages the controller sent
bool all_sent(const Arm& arm, const FakeUrController& fake) {
  std::set<std::array<double, 6>> sent;
  for (const auto& s : fake.sent()) sent.insert(s.q);
  return std::all_of(arm.states.begin(), arm.states.end(), [&](const arm_state_t& s) {
    std::array<double, 6> q;
    std::copy_n(s.joint_position.begin(), 6, q.begin());
    return sent.count(q) == 1;
  });
}

std::array<double, 6> joints(const arm_state_t& s) {
  std::array<double, 6> q;
  std::copy_n(s.joint_position.begin(), 6, q.begin());
  return q;
}

}  // namespace

TEST_CASE("bus: ur_rtde: the handshake, and ARM_STATE carries the controller's values exactly") {
  Cell cell("ur_rtde_state");
  REQUIRE(cell.wait(10, [&] { return cell.fake.handshakes() >= 1 && !cell.fake.scripts().empty(); }));
  CHECK(cell.fake.requested_frequency() == 125);
  CHECK(cell.fake.requested_outputs() ==
        std::vector<std::string>{"timestamp", "actual_q", "actual_qd", "actual_TCP_pose", "runtime_state"});
  CHECK(cell.fake.program_running());
  REQUIRE(cell.wait(5, [&] { return cell.arm.states.size() >= 20; }));
  const size_t first = cell.arm.states.size();
  const double t0 = now_s();
  cell.pump(2.0);
  const double rate = double(cell.arm.states.size() - first) / (now_s() - t0);
  std::printf("ur_rtde: ARM_STATE at %.1f Hz (controller 125 Hz)\n", rate);
  CHECK(rate > 100);
  CHECK(rate < 150);

  // every ARM_STATE is one data package the controller sent: joints, velocities, TCP exactly
  const auto sent = cell.fake.sent();
  std::map<std::array<double, 6>, FakeUrController::Sent> by_q;
  for (const auto& s : sent) by_q[s.q] = s;
  const auto model = make_ur10e(ur10e_limits());
  Eigen::Isometry3d T_U_B = Eigen::Isometry3d::Identity();  // the sim profile's: (0.8, -1.1, 1.25), w x y z 0 1 0 0
  T_U_B.translation() = Eigen::Vector3d(0.8, -1.1, 1.25);
  T_U_B.linear() = Eigen::Quaterniond(0, 1, 0, 0).toRotationMatrix();
  size_t matched = 0;
  for (const arm_state_t& s : cell.arm.states) {
    REQUIRE(s.num_joints == 6);
    auto it = by_q.find(joints(s));
    if (it == by_q.end()) continue;
    ++matched;
    for (int j = 0; j < 6; ++j) CHECK(s.joint_velocity[j] == it->second.qd[j]);
    const auto& tcp = it->second.tcp;
    const Eigen::Vector3d rv(tcp[3], tcp[4], tcp[5]);
    const Eigen::Vector3d p = T_U_B * Eigen::Vector3d(tcp[0], tcp[1], tcp[2]);
    for (int k = 0; k < 3; ++k) CHECK(s.ee_position[k] == Approx(p[k]).margin(1e-12));
    const Eigen::Quaterniond qe(T_U_B.linear() * Eigen::AngleAxisd(rv.norm(), rv.normalized()).toRotationMatrix());
    const Eigen::Quaterniond qs(s.ee_orientation[0], s.ee_orientation[1], s.ee_orientation[2], s.ee_orientation[3]);
    CHECK(qs.angularDistance(qe) < 1e-9);
  }
  CHECK(matched == cell.arm.states.size());
  // utime strictly increasing, the receive time on this host
  for (size_t i = 1; i < cell.arm.states.size(); ++i) CHECK(cell.arm.states[i].utime > cell.arm.states[i - 1].utime);
  CHECK(std::fabs(to_seconds(cell.arm.states.back().utime) - cell.arm.state_times.back()) < 0.05);
  REQUIRE(cell.wait(3, [&] { return !cell.arm.status.empty() && cell.arm.status.back().state == status_t::OK; }));
  CHECK(cell.arm.status.back().message.find("streaming from URControl 5.12.2") != std::string::npos);
  CHECK(cell.arm.counter("text_messages") == 1);  // the fake's unsolicited one
  CHECK(cell.arm.counter("bad_data_packages") == 0);
  CHECK(cell.fake.errors().empty());
  CHECK(cell.service->stop() == 0);
}

TEST_CASE("bus: ur_rtde: ARM_COMMAND arrives as servoj at the control rate; a gap beyond the watchdog stops the arm") {
  Cell cell("ur_rtde_command");
  REQUIRE(cell.wait(10, [&] { return cell.arm.states.size() >= 10 && cell.fake.program_running(); }));
  const auto q0 = joints(cell.arm.states.back());
  const auto sent = cell.command(q0, 125, 3.0);
  cell.pump(1.0);  // the gap
  const auto servos = cell.fake.servos();
  REQUIRE(servos.size() >= 2);
  // each target is one the test published, exactly, in order
  size_t k = 0, found = 0;
  for (const auto& s : servos) {
    while (k < sent.size() && sent[k] != s.q) ++k;
    if (k < sent.size()) ++found;
  }
  CHECK(found == servos.size());
  CHECK(servos.size() >= sent.size() * 9 / 10);  // LCM may lose a few
  const double rate = double(servos.size() - 1) / (servos.back().wall_s - servos.front().wall_s);
  std::printf("ur_rtde: %zu ARM_COMMAND published at 125 Hz, %zu servoj targets at the controller, %.1f Hz\n",
              sent.size(), servos.size(), rate);
  CHECK(rate > 100);
  CHECK(rate < 150);
  for (size_t i = 1; i < servos.size(); ++i) CHECK(servos[i].seq > servos[i - 1].seq);
  // the arm followed (the fake tracks the servoj target)
  const auto q = cell.fake.q();
  for (int j = 0; j < 6; ++j) CHECK(std::fabs(q[j] - sent.back()[j]) < 0.01);

  // the gap: the service sets mode 0 after command_timeout_s (0.1 s); the program stops the arm
  const auto stops = cell.fake.stops();
  REQUIRE(stops.size() == 1);
  CHECK(stops[0].why == "mode 0");
  const double latency = stops[0].wall_s - servos.back().wall_s;
  std::printf(
      "ur_rtde: arm stopped %.3f s after the last servoj target (command_timeout_s 0.1, last command "
      "published %.3f s before the stop)\n",
      latency, stops[0].wall_s - cell.last_publish);
  CHECK(latency >= 0.095);
  CHECK(latency < 0.2);  // the timeout plus the scheduling of a loaded machine
  for (double v : cell.fake.qd()) CHECK(v == 0);
  REQUIRE(cell.wait(3, [&] { return cell.arm.counter("watchdog_stops") == 1; }));
  CHECK(cell.arm.status.back().message.find("holding (no fresh ARM_COMMAND)") != std::string::npos);
  for (double v : cell.arm.states.back().joint_velocity) CHECK(v == 0);
  // commands again: servoing resumes
  const size_t before = cell.fake.servos().size();
  cell.command(joints(cell.arm.states.back()), 125, 0.5);
  CHECK(cell.fake.servos().size() > before + 40);
  CHECK(cell.fake.errors().empty());
  CHECK(cell.service->stop() == 0);
}

TEST_CASE("bus: ur_rtde: a dropped link is re-established; meanwhile DEGRADED with the reason, no ARM_STATE") {
  Cell cell("ur_rtde_reconnect");
  REQUIRE(cell.wait(10, [&] { return cell.arm.states.size() >= 10 && cell.fake.handshakes() == 1; }));

  // a plain drop: back after the shortest backoff (0.1 s) and a handshake
  const double t_drop = now_s();
  cell.fake.drop_connections();
  REQUIRE(cell.wait(5, [&] { return cell.fake.handshakes() == 2; }));
  const double reconnect = cell.fake.start_times().back() - t_drop;
  const size_t n = cell.arm.states.size();
  REQUIRE(cell.wait(2, [&] { return cell.arm.states.size() > n; }));
  std::printf("ur_rtde: link dropped, streaming again after %.3f s (reconnect_min_s 0.1)\n", reconnect);
  CHECK(reconnect < 0.5);
  CHECK(cell.fake.scripts().size() == 2);  // the program goes out again on each connection

  // a controller that closes every connection for 3 s (a reboot): DEGRADED, nothing stale
  const double t_off = now_s();
  cell.fake.refuse_for(3.0);
  cell.pump(0.1);
  const size_t states_at_drop = cell.arm.states.size();
  const size_t status_at_drop = cell.arm.status.size();
  cell.pump(2.8);
  CHECK(cell.arm.states.size() == states_at_drop);
  bool degraded = false;
  for (size_t i = status_at_drop; i < cell.arm.status.size(); ++i)
    if (cell.arm.status[i].state == status_t::DEGRADED &&
        cell.arm.status[i].message.find("no link to the controller (the controller closed the") != std::string::npos)
      degraded = true;
  CHECK(degraded);
  REQUIRE(cell.wait(6, [&] { return cell.fake.handshakes() == 3; }));
  const double back = cell.fake.start_times().back() - (t_off + 3.0);
  std::printf("ur_rtde: controller back after 3 s off, streaming %.3f s later (reconnect_max_s 2)\n", back);
  CHECK(back < 2.2);
  REQUIRE(cell.wait(3, [&] { return !cell.arm.status.empty() && cell.arm.status.back().state == status_t::OK; }));
  CHECK(cell.arm.counter("handshakes") == 3);
  CHECK(cell.fake.errors().empty());
  CHECK(cell.service->stop() == 0);
}

TEST_CASE("bus: ur_rtde: the link lost while servoing: the program's own watchdog stops the arm") {
  Cell cell("ur_rtde_link_watchdog", {"--set", "arm.ur_rtde.script_watchdog_s=0.25"});
  REQUIRE(cell.wait(10, [&] { return cell.arm.states.size() >= 10 && cell.fake.program_running(); }));
  const auto q0 = joints(cell.arm.states.back());
  cell.command(q0, 125, 0.5);
  REQUIRE(cell.fake.stops().empty());
  cell.fake.refuse_for(2.0);  // the link goes while commands go on
  cell.command(q0, 125, 1.0);
  const auto servos = cell.fake.servos();
  const auto stops = cell.fake.stops();
  REQUIRE_FALSE(servos.empty());
  REQUIRE(stops.size() == 1);
  CHECK(stops[0].why == "watchdog");
  const double latency = stops[0].wall_s - servos.back().wall_s;
  std::printf(
      "ur_rtde: link lost while servoing: the program stopped the arm %.3f s after its last target "
      "(script_watchdog_s 0.25)\n",
      latency);
  CHECK(latency >= 0.25);
  CHECK(latency < 0.35);  // the program's own timeout plus scheduling
  CHECK(cell.service->stop() == 0);
}

TEST_CASE(
    "bus: ur_rtde: bad packages from the controller are counted and dropped, never published; a bad size "
    "reconnects") {
  Cell cell("ur_rtde_bad_input");
  REQUIRE(cell.wait(10, [&] { return cell.arm.states.size() >= 10 && cell.fake.handshakes() == 1; }));
  std::vector<uint8_t> bad = package(1, 9.0, 152);                      // 8 bytes short of the recipe
  const std::vector<uint8_t> other_recipe = package(7, 9.0);            // an id that is not the output recipe's
  const std::vector<uint8_t> nan = package(1, std::nan(""));            // the right shape, not a number
  const std::vector<uint8_t> unknown = {0x00, 0x05, 0x99, 0xaa, 0xbb};  // no such packet type
  for (const auto* b : {&other_recipe, &nan, &unknown}) bad.insert(bad.end(), b->begin(), b->end());
  cell.fake.inject(bad);
  REQUIRE(cell.wait(4, [&] { return cell.arm.counter("bad_data_packages") == 3; }));
  CHECK(cell.arm.counter("rtde_unknown_type") == 1);
  CHECK(cell.fake.handshakes() == 1);  // taken in stride: the stream goes on
  const size_t n = cell.arm.states.size();
  cell.pump(0.3);
  CHECK(cell.arm.states.size() > n + 20);
  CHECK(all_sent(cell.arm, cell.fake));  // nothing of the bad packages reached ARM_STATE

  // a size field below 3: RTDE cannot resynchronise, the service reconnects
  cell.fake.inject({0x00, 0x01, 0x55});
  REQUIRE(cell.wait(4, [&] { return cell.fake.handshakes() == 2; }));
  REQUIRE(cell.wait(3, [&] { return cell.arm.counter("rtde_bad_size") == 1; }));
  CHECK(cell.arm.counter("link_failures") == 1);
  CHECK(all_sent(cell.arm, cell.fake));
  CHECK(cell.fake.errors().empty());
  CHECK(cell.service->stop() == 0);
}
