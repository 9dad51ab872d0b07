// Bus tests of the hardening findings: each sends the exact message that once froze a stream,
// crashed a service or stalled it, to the real executables on LCM (in a private network
// namespace), and checks that output goes on, the message is counted and STATUS tells the truth.
#include "bus_support.hpp"
#include "test_support.hpp"

#include <tandem/bounded_decode.hpp>
#include <tandem/channels.hpp>
#include <tandem/ekf_state_t.hpp>
#include <tandem/image_t.hpp>
#include <tandem/imu_t.hpp>
#include <tandem/mobile_command_t.hpp>
#include <tandem/pose_t.hpp>
#include <tandem/position_fix_t.hpp>
#include <tandem/robot_position_t.hpp>
#include <tandem/status_t.hpp>
#include <tandem/wheel_ticks_t.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <fstream>
#include <map>
#include <random>
#include <sstream>

using namespace tandem;
using namespace tandem::test;

namespace {

// Everything on the bus: a count per channel, the newest STATUS per service, and the streams the
// checks look at. Decoding is bounded, so a hostile message on the bus cannot hurt the test.
struct Tally {
  std::map<std::string, int64_t> count;
  std::map<std::string, status_t> status;
  std::vector<ekf_state_t> ekf;
  std::vector<pose_t> truth;
  void on_message(const lcm::ReceiveBuffer* rb, const std::string& ch) {
    ++count[ch];
    const auto* d = static_cast<const uint8_t*>(rb->data);
    const size_t n = rb->data_size;
    if (ch == channel::kStatus) {
      status_t s;
      if (decode_bounded(s, d, n)) status[s.service] = s;
    } else if (ch == channel::kEkfState) {
      ekf_state_t e;
      if (decode_bounded(e, d, n)) ekf.push_back(e);
    } else if (ch == channel::kGroundTruth) {
      pose_t g;
      if (decode_bounded(g, d, n) && g.utime > 0 && g.utime < wall_utime() + from_seconds(60)) truth.push_back(g);
    }
  }
  int64_t dropped(const std::string& service) const {
    auto it = status.find(service);
    return it == status.end() ? -1 : it->second.dropped_bad_input;
  }
  std::string message(const std::string& service) const {
    auto it = status.find(service);
    return it == status.end() ? "" : it->second.message;
  }
  int8_t state(const std::string& service) const {
    auto it = status.find(service);
    return it == status.end() ? int8_t{-1} : it->second.state;
  }
};

struct Bus {
  lcm::LCM lcm{kBusUrl};
  Tally tally;
  Bus() {
    REQUIRE(lcm.good());
    // the test's own queue holds a whole test's worth: the counts below are exact
    lcm.subscribe(".*", &Tally::on_message, &tally)->setQueueCapacity(100000);
  }
  template <class T>
  void publish(const std::string& ch, const T& m) {
    lcm.publish(ch, &m);
  }
  void publish_bytes(const std::string& ch, const std::vector<uint8_t>& b) {
    lcm.publish(ch, b.data(), static_cast<unsigned>(b.size()));
  }
  template <class Pred>
  bool until(double s, Pred p) {
    return pump_until(lcm, s, p);
  }
  void wait(double s) {
    pump_until(lcm, s, [] { return false; });
  }
  bool status_of(std::initializer_list<const char*> services, double s = 5) {
    return until(s, [&] {
      for (const char* n : services)
        if (!tally.status.count(n)) return false;
      return true;
    });
  }
};

// Peak resident memory of a process, kB (VmHWM).
long peak_rss_kb(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("VmHWM:", 0) == 0) return std::stol(line.substr(6));
  return -1;
}

// Drives a lone EKF on the bus as the imu and ultrasonic services would: stationary IMU at
// 200 Hz in stamps (sent faster than real time, but never more than 1 s ahead of the clock)
// and fixes at a point.
struct EkfDriver {
  Bus& bus;
  Utime t = wall_utime() - from_seconds(5);
  int32_t seq = 0;
  int64_t sent_imu = 0;
  double x = 0.8, y = -0.8;
  int fix_every = 0;  // IMU samples between fixes (0: none)
  int fixes_sent = 0;
  explicit EkfDriver(Bus& b) : bus(b) {}
  imu_t still(Utime at) {
    imu_t m{};
    m.utime = at;
    m.linear_accel[2] = 9.80665;
    m.orientation[0] = 1;
    m.has_orientation = true;
    m.seq = seq++;
    return m;
  }
  void imu(int n) {
    for (int i = 0; i < n; ++i) {
      t += 5000;
      bus.publish(channel::kImu, still(t));
      ++sent_imu;
      if (fix_every > 0 && sent_imu % fix_every == 0)
        bus.publish(channel::kUltrasonic, fix(0.0001 * (fixes_sent++ % 7)));
      bus.lcm.handleTimeout(0);
      const Utime lead = t - wall_utime();
      std::this_thread::sleep_for(std::chrono::microseconds(lead > kMicrosPerSecond ? 5000 : 300));
    }
  }
  position_fix_t fix(double dx = 0) const {
    position_fix_t f{};
    f.utime = t;
    f.receive_utime = t;
    f.position[0] = x + dx;
    f.position[1] = y;
    return f;
  }
  // calibration without fixes, then fixes: three on a line start the track, the two agreeing
  // after them make it RUNNING
  void start() {
    imu(450);
    for (double dx : {0.0, 0.001, -0.001, 0.0005, -0.0005}) {
      bus.publish(channel::kUltrasonic, fix(dx));
      imu(50);
    }
  }
  // every IMU sample sent so far answered
  bool answered(double s = 3) {
    return bus.until(s, [&] { return static_cast<int64_t>(bus.tally.ekf.size()) == sent_imu; });
  }
  const ekf_state_t& last() const { return bus.tally.ekf.back(); }
};

}  // namespace

TEST_CASE("bus finding 1: one IMU stamped INT64_MAX or +1 h: EKF_STATE goes on at the IMU's rate, counted") {
  Bus bus;
  Process ekf({bin("tandem_ekf"), "--config", sim_profile(), "--lcm-url", kBusUrl});
  REQUIRE(bus.status_of({"ekf"}));
  EkfDriver drive(bus);
  drive.start();
  REQUIRE(bus.until(3, [&] { return !bus.tally.ekf.empty() && drive.last().status == ekf_state_t::RUNNING; }));
  const int64_t dropped_before = bus.tally.dropped("ekf");
  drive.fix_every = 40;
  for (const Utime bad : {Utime{INT64_MAX}, wall_utime() + from_seconds(3600)}) {
    INFO("bad utime " << bad);
    REQUIRE(drive.answered());
    imu_t m = drive.still(bad);
    bus.publish(channel::kImu, m);
    drive.imu(200);           // one second of samples after it
    CHECK(drive.answered());  // each answered, the bad one not
    CHECK(drive.last().status == ekf_state_t::RUNNING);
    CHECK(drive.last().utime == drive.t);
  }
  CHECK(bus.until(3, [&] { return bus.tally.dropped("ekf") == dropped_before + 2; }));
  CHECK(bus.tally.dropped("ekf") == dropped_before + 2);
  CHECK(bus.tally.message("ekf").find("utime") != std::string::npos);
  CHECK(ekf.stop() == 0);
}

TEST_CASE("bus finding 1: one ULTRASONIC stamped +1 h: later fixes are still accepted") {
  Bus bus;
  Process ekf({bin("tandem_ekf"), "--config", sim_profile(), "--lcm-url", kBusUrl});
  REQUIRE(bus.status_of({"ekf"}));
  EkfDriver drive(bus);
  drive.start();
  REQUIRE(bus.until(3, [&] { return !bus.tally.ekf.empty() && drive.last().status == ekf_state_t::RUNNING; }));
  position_fix_t late = drive.fix();
  late.utime = wall_utime() + from_seconds(3600);
  late.receive_utime = late.utime;
  bus.publish(channel::kUltrasonic, late);
  drive.imu(20);
  REQUIRE(drive.answered());
  const int32_t accepted_before = drive.last().fixes_accepted;
  for (int k = 0; k < 10; ++k) {
    bus.publish(channel::kUltrasonic, drive.fix(0.0002 * k));  // distinct: a repeat would be dropped as stale
    drive.imu(40);
  }
  REQUIRE(drive.answered());
  INFO("fixes accepted before " << accepted_before << ", after " << drive.last().fixes_accepted);
  CHECK(drive.last().fixes_accepted >= accepted_before + 9);
  CHECK(drive.last().status == ekf_state_t::RUNNING);
  CHECK(std::hypot(drive.last().state[0] - drive.x, drive.last().state[1] - drive.y) < 0.01);
  CHECK(bus.until(3, [&] { return bus.tally.dropped("ekf") >= 1; }));
  CHECK(bus.tally.dropped("ekf") == 1);
  CHECK(ekf.stop() == 0);
}

TEST_CASE("bus finding 1: one WHEEL_TICKS stamped +1 h: WHEEL_ODOMETRY goes on, counted on STATUS") {
  Bus bus;
  Process odo({bin("tandem_wheel_odometry"), "--config", sim_profile(), "--lcm-url", kBusUrl});
  REQUIRE(bus.status_of({"wheel_odometry"}));
  pose_t start{};  // the profile takes the initial pose from the ground truth
  start.utime = wall_utime() - from_seconds(3);
  start.orientation[0] = 1;
  bus.publish(channel::kGroundTruth, start);
  Utime t = wall_utime() - from_seconds(2);
  int32_t seq = 0, left = 0, right = 0;
  auto ticks = [&](int n) {
    for (int i = 0; i < n; ++i) {
      t += 20000;  // 50 Hz
      left += 30;
      right += 31;
      wheel_ticks_t w{t, left, right, seq++};
      bus.publish(channel::kWheelTicks, w);
      bus.lcm.handleTimeout(1);
    }
  };
  ticks(50);
  REQUIRE(bus.until(2, [&] { return bus.tally.count[channel::kWheelOdometry] >= 45; }));
  wheel_ticks_t late{wall_utime() + from_seconds(3600), left + 30, right + 31, seq++};
  bus.publish(channel::kWheelTicks, late);
  const int64_t before = bus.tally.count[channel::kWheelOdometry];
  ticks(50);
  CHECK(bus.until(2, [&] { return bus.tally.count[channel::kWheelOdometry] >= before + 50; }));
  CHECK(bus.tally.count[channel::kWheelOdometry] == before + 50);
  CHECK(bus.until(3, [&] { return bus.tally.dropped("wheel_odometry") == 1; }));
  CHECK(bus.tally.message("wheel_odometry").find("utime") != std::string::npos);
  CHECK(odo.stop() == 0);
}

TEST_CASE("bus finding 1: one random GROUND_TRUTH: the imu and ultrasonic services and the EKF go on") {
  Bus bus;
  Process imu({bin("tandem_imu"), "--config", sim_profile(), "--lcm-url", kBusUrl});
  Process us({bin("tandem_ultrasonic"), "--config", sim_profile(), "--lcm-url", kBusUrl});
  Process ekf({bin("tandem_ekf"), "--config", sim_profile(), "--lcm-url", kBusUrl});
  REQUIRE(bus.status_of({"imu", "ultrasonic", "ekf"}));
  Process world({bin("tandem_sim_world"), "--config", sim_profile(), "--lcm-url", kBusUrl});
  bus.wait(3);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> any(-1e3, 1e3);
  pose_t g{};
  g.utime = static_cast<Utime>(rng() >> 4);  // about 7e17 us: the kind of stamp a random message carries
  for (double& v : g.position) v = any(rng);
  for (double& v : g.velocity) v = any(rng);
  g.orientation[0] = 1;
  bus.publish(channel::kGroundTruth, g);
  const int64_t imu0 = bus.tally.count[channel::kImu], ekf0 = bus.tally.count[channel::kEkfState],
                us0 = bus.tally.count[channel::kUltrasonic];
  bus.wait(3);
  const int64_t imu_n = bus.tally.count[channel::kImu] - imu0, ekf_n = bus.tally.count[channel::kEkfState] - ekf0,
                us_n = bus.tally.count[channel::kUltrasonic] - us0;
  INFO("in 3 s after it: IMU " << imu_n << ", EKF_STATE " << ekf_n << ", ULTRASONIC " << us_n);
  CHECK(imu_n > 500);  // 200 Hz, wall clock: allow a loaded machine
  CHECK(ekf_n > 500);
  CHECK(us_n > 5);
  CHECK(bus.tally.dropped("imu") == 1);
  CHECK(bus.tally.dropped("ultrasonic") == 1);
  CHECK(bus.tally.state("imu") == status_t::OK);
  CHECK(world.stop() == 0);
  CHECK(imu.stop() == 0);
  CHECK(us.stop() == 0);
  CHECK(ekf.stop() == 0);
}

TEST_CASE("bus finding 1: a NaN or random ROBOT_POSITION is counted by arm_control and vision") {
  Bus bus;
  Process control({bin("tandem_arm_control"), "--config", sim_profile(), "--lcm-url", kBusUrl});
  Process vision({bin("tandem_vision"), "--config", sim_profile(), "--lcm-url", kBusUrl});
  REQUIRE(bus.status_of({"arm_control", "vision"}));
  robot_position_t nan_pos{};
  nan_pos.utime = wall_utime();
  nan_pos.source = robot_position_t::VISION;
  nan_pos.position[0] = std::nan("");
  bus.publish(channel::kRobotPosition, nan_pos);
  std::mt19937_64 rng(3);
  std::vector<uint8_t> random_bytes(64);
  for (auto& b : random_bytes) b = static_cast<uint8_t>(rng());
  bus.publish_bytes(channel::kRobotPosition, random_bytes);
  robot_position_t absurd{};
  absurd.utime = static_cast<Utime>(rng() >> 1);
  absurd.source = robot_position_t::EKF;
  absurd.position[0] = 1e300;
  bus.publish(channel::kRobotPosition, absurd);
  CHECK(bus.until(4, [&] { return bus.tally.dropped("arm_control") == 3 && bus.tally.dropped("vision") == 3; }));
  CHECK(bus.tally.dropped("arm_control") == 3);
  CHECK(bus.tally.dropped("vision") == 3);
  CHECK(bus.tally.message("vision").find("last bad input") != std::string::npos);
  CHECK(control.stop() == 0);
  CHECK(vision.stop() == 0);
}

TEST_CASE("bus finding 1: a MOBILE_COMMAND stop with a random stamp does not stop the robot") {
  Bus bus;
  Process world({bin("tandem_sim_world"), "--config", sim_profile(), "--lcm-url", kBusUrl});
  REQUIRE(bus.status_of({"sim_world"}));
  bus.wait(3);  // the robot has left its stationary start
  mobile_command_t stop{};
  stop.utime = 987654321987654321;
  stop.stop = true;
  bus.publish(channel::kMobileCommand, stop);
  bus.wait(2);
  REQUIRE(!bus.tally.truth.empty());
  const pose_t& g = bus.tally.truth.back();
  CHECK(std::hypot(g.velocity[0], g.velocity[1]) > 0.05);
  CHECK(bus.until(3, [&] { return bus.tally.dropped("sim_world") == 1; }));
  // a real stop with the current time does stop it: the command path itself works
  mobile_command_t now{wall_utime(), true};
  bus.publish(channel::kMobileCommand, now);
  bus.wait(1.5);
  CHECK(std::hypot(bus.tally.truth.back().velocity[0], bus.tally.truth.back().velocity[1]) < 1e-3);
  CHECK(world.stop() == 0);
}

TEST_CASE("bus finding 2: the 76-byte ARM_STATE with num_joints 2^28: vision, camera and arm_control live on") {
  Bus bus;
  const std::vector<std::string> fixed = {"--set", "cell.camera_mount=fixed"};
  auto args = [&](const char* name) {
    std::vector<std::string> a = {bin(name), "--config", sim_profile(), "--lcm-url", kBusUrl};
    a.insert(a.end(), fixed.begin(), fixed.end());
    return a;
  };
  Process vision(args("tandem_vision"));
  Process camera(args("tandem_camera"));
  Process control({bin("tandem_arm_control"), "--config", sim_profile(), "--lcm-url", kBusUrl});
  Process world({bin("tandem_sim_world"), "--config", sim_profile(), "--lcm-url", kBusUrl});
  REQUIRE(bus.status_of({"vision", "camera", "arm_control", "sim_world"}));
  REQUIRE(bus.until(5, [&] { return bus.tally.count[channel::kMarkerDetection] > 5; }));
  arm_state_t none{};
  none.utime = wall_utime();
  std::vector<uint8_t> b = encode_message(none);
  put_be32(b, 16, 1u << 28);
  REQUIRE(b.size() == 8 + 8 + 4 + 7 * 8);  // 76 bytes
  for (int i = 0; i < 5; ++i) bus.publish_bytes(channel::kArmState, b);
  // the camera's own count of frames published: this test's socket has no large receive buffer,
  // so 300 kB frames it receives itself are not a measure of what the camera sent
  auto published = [&](const char* service) {
    auto it = bus.tally.status.find(service);
    return it == bus.tally.status.end() ? int64_t{0} : it->second.messages_out;
  };
  const int64_t frames = published("camera"), detections = bus.tally.count[channel::kMarkerDetection];
  CHECK(bus.until(4, [&] {
    return bus.tally.dropped("vision") == 5 && bus.tally.dropped("camera") == 5 &&
           bus.tally.dropped("arm_control") == 5;
  }));
  bus.wait(1);
  CHECK(bus.tally.dropped("vision") == 5);
  CHECK(bus.tally.dropped("camera") == 5);
  CHECK(bus.tally.dropped("arm_control") == 5);
  CHECK(bus.until(2, [&] { return published("camera") > frames + 20; }));  // 30 fps go on
  // vision goes on detecting (waited for: a sanitized vision takes ~0.2 s a frame)
  CHECK(bus.until(8, [&] { return bus.tally.count[channel::kMarkerDetection] > detections + 10; }));
  CHECK(bus.tally.message("camera").find("ARM_STATE") != std::string::npos);
  CHECK(world.stop() == 0);
  CHECK(vision.stop() == 0);  // each still running: a clean stop, not a crash
  CHECK(camera.stop() == 0);
  CHECK(control.stop() == 0);
}

TEST_CASE("bus finding 2: 20 CAMERA_IMAGE claiming 2^31-1 bytes in a 36-byte event: counted at once, no memory") {
  Bus bus;
  Process vision({bin("tandem_vision"), "--config", sim_profile(), "--lcm-url", kBusUrl});
  REQUIRE(bus.status_of({"vision"}));
  image_t m{};
  m.utime = wall_utime();
  m.width = 640;
  m.height = 480;
  m.pixelformat = image_t::GRAY8;
  std::vector<uint8_t> b = encode_message(m);
  REQUIRE(b.size() == 36);
  put_be32(b, 32, 0x7fffffffu);
  const Utime sent = wall_utime();
  // at a camera's pace: the image queue is deliberately short (a new frame beats an old one)
  for (int i = 0; i < 20; ++i) {
    bus.publish_bytes(channel::kCameraImage, b);
    bus.wait(0.02);
  }
  CHECK(bus.until(4, [&] { return bus.tally.dropped("vision") == 20; }));
  INFO("vision: " << bus.tally.dropped("vision") << " dropped, " << bus.tally.message("vision"));
  const double took = to_seconds(wall_utime() - sent);
  CHECK(took < 3.5);  // the next 1 Hz STATUS counts all 20 (decoding them took 134 s); room for a loaded machine
  const long rss = peak_rss_kb(vision.pid());
  INFO("vision peak RSS " << rss << " kB");
  CHECK(rss > 0);
  CHECK(rss < 400L * 1024);  // the service's own size; a decode would have taken 2 GB
  CHECK(vision.stop() == 0);
}

TEST_CASE("bus finding 2: 20 STATUS claiming 2^26 counters: tandem_status prints the real services, fast") {
  Bus bus;
  Process odo({bin("tandem_wheel_odometry"), "--config", sim_profile(), "--lcm-url", kBusUrl});
  REQUIRE(bus.status_of({"wheel_odometry"}));
  const std::string out = out_path("status_under_attack.txt");
  Process status({bin("tandem_status"), "--lcm-url", kBusUrl, "--listen", "2.5"}, "", out);
  status_t s{};
  s.utime = wall_utime();
  s.service = "x";
  s.message = "";
  std::vector<uint8_t> b = encode_message(s);
  put_be32(b, b.size() - 4, 1u << 26);  // num_counters, with nothing after it
  const Utime start = wall_utime();
  bus.wait(0.5);  // it is listening
  for (int i = 0; i < 20; ++i) {
    bus.publish_bytes(channel::kStatus, b);
    bus.wait(0.05);
  }
  CHECK(status.wait() == 0);
  const double took = to_seconds(wall_utime() - start);
  CHECK(took < 6);  // its 2.5 s of listening and start-up, not 13-19 s per event; room for a loaded machine
  std::ifstream in(out);
  std::stringstream text;
  text << in.rdbuf();
  INFO(text.str());
  CHECK(text.str().find("wheel_odometry") != std::string::npos);
  CHECK(text.str().find("(20 undecodable") != std::string::npos);
  CHECK(odo.stop() == 0);
}

TEST_CASE(
    "bus finding 6: an EKF killed and restarted while the robot drives: nothing RUNNING is off, CALIBRATING unusable") {
  Bus bus;
  Process imu({bin("tandem_imu"), "--config", sim_profile(), "--lcm-url", kBusUrl});
  Process us({bin("tandem_ultrasonic"), "--config", sim_profile(), "--lcm-url", kBusUrl});
  // as deploy/supervisord.conf runs it: the start-up calibration kept in a state file
  const std::string state = out_path("restart_ekf_calibration.yaml");
  std::remove(state.c_str());
  const std::vector<std::string> ekf_args = {bin("tandem_ekf"),
                                             "--config",
                                             sim_profile(),
                                             "--lcm-url",
                                             kBusUrl,
                                             "--set",
                                             "ekf.calibration.state_file=" + state};
  auto ekf = std::make_unique<Process>(ekf_args);
  REQUIRE(bus.status_of({"imu", "ultrasonic", "ekf"}));
  Process world({bin("tandem_sim_world"), "--config", sim_profile(), "--lcm-url", kBusUrl});
  // the first EKF calibrates on the stationary start and follows the robot
  REQUIRE(bus.until(15, [&] {
    return !bus.tally.ekf.empty() && bus.tally.ekf.back().status == ekf_state_t::RUNNING && !bus.tally.truth.empty() &&
           std::hypot(bus.tally.truth.back().velocity[0], bus.tally.truth.back().velocity[1]) > 0.05;
  }));
  bus.wait(2);
  ::kill(ekf->pid(), SIGKILL);
  ekf->wait();
  const Utime restarted = wall_utime();
  ekf = std::make_unique<Process>(ekf_args);
  bus.wait(10);
  CHECK(world.stop() == 0);
  // every state of the new process against the ground truth at its instant
  auto truth_at = [&](Utime t) -> const pose_t* {
    const pose_t* best = nullptr;
    for (const pose_t& g : bus.tally.truth)
      if (!best || std::llabs(g.utime - t) < std::llabs(best->utime - t)) best = &g;
    return best && std::llabs(best->utime - t) < 20000 ? best : nullptr;
  };
  int running = 0, calibrating = 0, unusable = 0, checked = 0;
  double worst = 0;
  for (const ekf_state_t& e : bus.tally.ekf) {
    if (e.utime < restarted - from_seconds(0.5)) continue;  // the first process
    if (e.status == ekf_state_t::CALIBRATING) {
      ++calibrating;
      if (e.covariance[0] >= 1e3 && e.covariance[1 * 4 + 1] >= 1e3) ++unusable;
      continue;
    }
    if (e.status != ekf_state_t::RUNNING) continue;
    ++running;
    const pose_t* g = truth_at(e.utime);
    if (!g) continue;
    ++checked;
    // the truth at the state's instant, moved by the robot's speed over the sample's offset
    const double dt = to_seconds(e.utime - g->utime);
    const double ex = e.state[0] - (g->position[0] + g->velocity[0] * dt);
    const double ey = e.state[1] - (g->position[1] + g->velocity[1] * dt);
    worst = std::max(worst, std::hypot(ex, ey));
  }
  INFO("after the restart: " << calibrating << " not running (" << unusable << " with a covariance that says so), "
                             << running << " RUNNING, " << checked << " checked, worst " << worst << " m");
  CHECK(running > 500);  // it came back
  CHECK(unusable == calibrating);
  CHECK(checked > 0.9 * running);
  CHECK(worst < 0.02);
  CHECK(ekf->stop() == 0);
  CHECK(imu.stop() == 0);
  CHECK(us.stop() == 0);
}
