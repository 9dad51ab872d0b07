// Bus integration tests: real service executables on LCM, in a private network namespace.
#include "bus_support.hpp"
#include "switcher_inputs.hpp"
#include "test_support.hpp"

#include <tandem/channels.hpp>
#include <tandem/ekf_state_t.hpp>
#include <tandem/image_t.hpp>
#include <tandem/imu_t.hpp>
#include <tandem/marker_detection_t.hpp>
#include <tandem/position_fix_t.hpp>
#include <tandem/robot_position_t.hpp>
#include <tandem/status_t.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <fstream>
#include <map>
#include <sstream>

using namespace tandem;
using namespace tandem::test;

namespace {

struct Listener {
  std::map<std::string, status_t> status;
  int64_t ekf_states = 0, imus = 0;
  ekf_state_t last_ekf{};
  void on_status(const lcm::ReceiveBuffer*, const std::string&, const status_t* m) { status[m->service] = *m; }
  void on_ekf(const lcm::ReceiveBuffer*, const std::string&, const ekf_state_t* m) {
    ++ekf_states;
    last_ekf = *m;
  }
  void on_imu(const lcm::ReceiveBuffer*, const std::string&, const imu_t*) { ++imus; }
  int64_t dropped(const std::string& service) const {
    auto it = status.find(service);
    return it == status.end() ? -1 : it->second.dropped_bad_input;
  }
};

imu_t still_imu(Utime t, int32_t seq) {
  imu_t m{};
  m.utime = t;
  m.linear_accel[2] = 9.80665;
  m.orientation[0] = 1;
  m.has_orientation = true;
  m.seq = seq;
  return m;
}

}  // namespace

TEST_CASE("bus: undecodable bytes, NaN and backwards utime on IMU and ULTRASONIC are counted and dropped") {
  Process ekf({bin("tandem_ekf"), "--config", sim_profile(), "--lcm-url", kBusUrl});
  lcm::LCM lcm(kBusUrl);
  REQUIRE(lcm.good());
  Listener l;
  lcm.subscribe(channel::kStatus, &Listener::on_status, &l);
  lcm.subscribe(channel::kEkfState, &Listener::on_ekf, &l);
  REQUIRE(pump_until(lcm, 5, [&] { return l.status.count("ekf") > 0; }));

  // stamps paced faster than real time: start them in the past so they never run ahead of the clock
  Utime t = wall_utime() - from_seconds(3);
  int32_t seq = 0;
  auto send_good_imu = [&](int n) {
    for (int i = 0; i < n; ++i) {
      t += 5000;
      imu_t m = still_imu(t, seq++);
      lcm.publish(channel::kImu, &m);
      lcm.handleTimeout(0);
      std::this_thread::sleep_for(std::chrono::microseconds(300));  // paced: a UDP burst would overflow buffers
    }
  };
  send_good_imu(450);  // calibration (400) and a little more
  position_fix_t fix{};
  // no fixes during the calibration: three on a line start the track, RUNNING once two more agree
  for (double dx : {0.0, 0.001, -0.001, 0.0005, -0.0005}) {
    fix.utime = t;
    fix.receive_utime = t;
    fix.position[0] = 0.8 + dx;
    fix.position[1] = -0.8;
    lcm.publish(channel::kUltrasonic, &fix);
    send_good_imu(50);
  }
  REQUIRE(pump_until(lcm, 3, [&] { return l.ekf_states >= 700; }));  // every sample so far answered
  REQUIRE(l.last_ekf.status == ekf_state_t::RUNNING);
  const ekf_state_t before = l.last_ekf;

  // bad input, one of each kind
  const uint8_t junk[] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11};
  lcm.publish(channel::kImu, junk, sizeof junk);
  lcm.publish(channel::kUltrasonic, junk, sizeof junk);
  imu_t nan_imu = still_imu(t + 5000, seq++);
  nan_imu.linear_accel[0] = std::nan("");
  lcm.publish(channel::kImu, &nan_imu);
  imu_t back_imu = still_imu(t - 100000, seq++);
  lcm.publish(channel::kImu, &back_imu);
  position_fix_t nan_fix = fix;
  nan_fix.utime = t + 1000;
  nan_fix.position[1] = std::numeric_limits<double>::infinity();
  lcm.publish(channel::kUltrasonic, &nan_fix);
  position_fix_t back_fix = fix;
  back_fix.utime = t - 1000000;
  back_fix.position[0] = 0.9;
  lcm.publish(channel::kUltrasonic, &back_fix);

  const int64_t states_before = l.ekf_states;
  send_good_imu(10);
  CHECK(pump_until(lcm, 4, [&] { return l.dropped("ekf") == 6; }));
  CHECK(l.dropped("ekf") == 6);
  CHECK(pump_until(lcm, 2, [&] { return l.ekf_states == states_before + 10; }));
  CHECK(l.ekf_states == states_before + 10);  // nothing published for the bad ones
  // the state is intact: finite, where it was, still running
  CHECK(l.last_ekf.status == ekf_state_t::RUNNING);
  for (int i = 0; i < 4; ++i) CHECK(std::isfinite(l.last_ekf.state[i]));
  CHECK(std::hypot(l.last_ekf.state[0] - before.state[0], l.last_ekf.state[1] - before.state[1]) < 0.01);
  CHECK(l.last_ekf.fixes_accepted == before.fixes_accepted);
  const std::string msg = l.status["ekf"].message;
  CHECK(msg.find("last bad input") != std::string::npos);
  CHECK(ekf.stop() == 0);
}

TEST_CASE("bus: in a live run EKF_STATE count equals IMU count") {
  Listener l;
  lcm::LCM lcm(kBusUrl);
  REQUIRE(lcm.good());
  lcm.subscribe(channel::kStatus, &Listener::on_status, &l);
  lcm.subscribe(channel::kEkfState, &Listener::on_ekf, &l);
  lcm.subscribe(channel::kImu, &Listener::on_imu, &l);
  Process ekf({bin("tandem_ekf"), "--config", sim_profile(), "--lcm-url", kBusUrl});
  Process imu({bin("tandem_imu"), "--config", sim_profile(), "--lcm-url", kBusUrl});
  Process us({bin("tandem_ultrasonic"), "--config", sim_profile(), "--lcm-url", kBusUrl});
  REQUIRE(pump_until(lcm, 5,
                     [&] { return l.status.count("ekf") && l.status.count("imu") && l.status.count("ultrasonic"); }));
  {
    Process world({bin("tandem_sim_world"), "--config", sim_profile(), "--lcm-url", kBusUrl});
    pump_until(lcm, 6, [] { return false; });
    CHECK(world.stop() == 0);
  }
  pump_until(lcm, 1, [] { return false; });
  INFO("IMU " << l.imus << ", EKF_STATE " << l.ekf_states);
  CHECK(l.imus > 1000);
  CHECK(l.ekf_states == l.imus);
  CHECK(l.last_ekf.status == ekf_state_t::RUNNING);
}

TEST_CASE("a config with an unknown key stops the service with the key named") {
  std::ifstream in(sim_profile());
  std::stringstream ss;
  ss << in.rdbuf();
  std::string text = ss.str();
  const std::string anchor = "  latency_compensation: true";
  REQUIRE(text.find(anchor) != std::string::npos);
  text.replace(text.find(anchor), anchor.size(), anchor + "\n  latency_compnsation: true");
  const std::string bad = out_path("bad_profile.yaml"), err = out_path("bad_profile.stderr");
  std::ofstream(bad) << text;
  Process ekf({bin("tandem_ekf"), "--config", bad, "--lcm-url", kBusUrl}, err);
  CHECK(ekf.wait() == 2);
  std::ifstream e(err);
  std::string message((std::istreambuf_iterator<char>(e)), std::istreambuf_iterator<char>());
  CHECK(message.find("ekf.latency_compnsation") != std::string::npos);
  CHECK(message.find("unknown key") != std::string::npos);
}

TEST_CASE("a missing or malformed calibration file stops the vision service at start-up with the key and reason") {
  const std::string err = out_path("vision_calib.stderr");
  Process missing({bin("tandem_vision"), "--config", sim_profile(), "--lcm-url", kBusUrl, "--set",
                   "cell.camera.calibration_file=/nonexistent/ost.yaml"},
                  err);
  CHECK(missing.wait() == 2);
  std::ifstream e(err);
  std::string message((std::istreambuf_iterator<char>(e)), std::istreambuf_iterator<char>());
  CHECK(message.find("cell.camera.calibration_file") != std::string::npos);
  CHECK(message.find("cannot open") != std::string::npos);

  const std::string bad = out_path("malformed_ost.yaml"), err2 = out_path("vision_calib2.stderr");
  std::ofstream(bad) << "image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [600, 0]}\n";
  Process malformed({bin("tandem_camera"), "--config", sim_profile(), "--lcm-url", kBusUrl, "--set",
                     "cell.camera.calibration_file=" + bad},
                    err2);
  CHECK(malformed.wait() == 2);
  std::ifstream e2(err2);
  std::string message2((std::istreambuf_iterator<char>(e2)), std::istreambuf_iterator<char>());
  CHECK(message2.find("camera_matrix.data must have 9 values") != std::string::npos);
}

TEST_CASE("bus: a CAMERA_IMAGE with a negative length field is counted on STATUS, the vision service lives on") {
  Process vision({bin("tandem_vision"), "--config", sim_profile(), "--lcm-url", kBusUrl});
  lcm::LCM lcm(kBusUrl);
  REQUIRE(lcm.good());
  Listener l;
  lcm.subscribe(channel::kStatus, &Listener::on_status, &l);
  REQUIRE(pump_until(lcm, 5, [&] { return l.status.count("vision") > 0; }));
  image_t m{};
  m.utime = wall_utime();
  std::vector<uint8_t> bytes(static_cast<size_t>(m.getEncodedSize()));
  m.encode(bytes.data(), 0, static_cast<int>(bytes.size()));
  for (int i = 32; i < 36; ++i) bytes[i] = 0xFF;  // size = -1
  lcm.publish(channel::kCameraImage, bytes.data(), static_cast<unsigned>(bytes.size()));
  CHECK(pump_until(lcm, 4, [&] { return l.dropped("vision") == 1; }));
  CHECK(l.status["vision"].message.find("undecodable") != std::string::npos);
  CHECK(vision.stop() == 0);  // still running, stops cleanly
}

namespace {
struct PositionListener {
  std::map<std::string, status_t> status;
  std::vector<robot_position_t> positions;
  void on_status(const lcm::ReceiveBuffer*, const std::string&, const status_t* m) { status[m->service] = *m; }
  void on_position(const lcm::ReceiveBuffer*, const std::string&, const robot_position_t* m) {
    positions.push_back(*m);
  }
};
}  // namespace

TEST_CASE(
    "bus: undecodable bytes, NaN and backwards utime on EKF_STATE and MARKER_DETECTION are counted, ROBOT_POSITION "
    "intact") {
  Process sw({bin("tandem_switcher"), "--config", sim_profile(), "--lcm-url", kBusUrl});
  lcm::LCM lcm(kBusUrl);
  REQUIRE(lcm.good());
  PositionListener l;
  lcm.subscribe(channel::kStatus, &PositionListener::on_status, &l);
  lcm.subscribe(channel::kRobotPosition, &PositionListener::on_position, &l);
  REQUIRE(pump_until(lcm, 5, [&] { return l.status.count("switcher") > 0; }));

  // paced faster than real time, 1.1 s of stamps: they stay within the 2 s a stamp may be ahead of the clock
  Utime t = wall_utime();
  const auto ekf = [](Utime u, double x) { return running_ekf(u, x); };
  const auto det = [](Utime u, double x) { return seen_at(u, x); };
  int sent = 0;
  auto send_good = [&](int n) {
    for (int i = 0; i < n; ++i) {
      t += 5000;
      ekf_state_t e = ekf(t, 0.5);
      lcm.publish(channel::kEkfState, &e);
      ++sent;
      if (i % 7 == 0) {
        marker_detection_t d = det(t - 2000, 0.5);
        lcm.publish(channel::kMarkerDetection, &d);
      }
      lcm.handleTimeout(0);
      std::this_thread::sleep_for(std::chrono::microseconds(500));  // paced: a UDP burst would overflow buffers
    }
  };
  send_good(200);
  REQUIRE(pump_until(lcm, 3, [&] { return static_cast<int>(l.positions.size()) >= sent - 5; }));
  pump_until(lcm, 0.3, [&] { return static_cast<int>(l.positions.size()) >= sent; });
  REQUIRE(l.positions.back().source == robot_position_t::VISION);

  const uint8_t junk[] = {9, 8, 7, 6, 5, 4, 3, 2, 1};
  lcm.publish(channel::kEkfState, junk, sizeof junk);
  lcm.publish(channel::kMarkerDetection, junk, sizeof junk);
  ekf_state_t nan_ekf = ekf(t + 1000, std::nan(""));
  lcm.publish(channel::kEkfState, &nan_ekf);
  marker_detection_t nan_det = det(t + 1000, std::numeric_limits<double>::infinity());
  lcm.publish(channel::kMarkerDetection, &nan_det);
  ekf_state_t back_ekf = ekf(t - 500000, 0.9);
  lcm.publish(channel::kEkfState, &back_ekf);
  marker_detection_t back_det = det(t - 500000, 0.9);
  lcm.publish(channel::kMarkerDetection, &back_det);

  const size_t outputs_before = l.positions.size();
  send_good(20);
  CHECK(pump_until(lcm, 4, [&] { return l.status["switcher"].dropped_bad_input == 6; }));
  CHECK(l.status["switcher"].dropped_bad_input == 6);
  pump_until(lcm, 1, [&] { return static_cast<int>(l.positions.size()) >= sent; });
  INFO("sent " << sent << " good EKF_STATE, received " << l.positions.size() << " ROBOT_POSITION");
  // one answer per good EKF_STATE (UDP may lose a few; never more than were sent), none for the bad
  CHECK(static_cast<int>(l.positions.size()) <= sent);
  CHECK(static_cast<int>(l.positions.size()) >= sent - 3);
  for (size_t k = outputs_before; k < l.positions.size(); ++k) {
    CHECK(std::isfinite(l.positions[k].position[0]));
    CHECK(std::fabs(l.positions[k].position[0] - 0.5) < 1e-6);
    CHECK(l.positions[k].source == robot_position_t::VISION);
  }
  CHECK(l.status["switcher"].message.find("last bad input") != std::string::npos);
  CHECK(sw.stop() == 0);
}

TEST_CASE("bus: a flood of 20 000 IMU in about a second: every message is processed or counted as lost") {
  Process ekf({bin("tandem_ekf"), "--config", sim_profile(), "--lcm-url", kBusUrl});
  lcm::LCM lcm(kBusUrl);
  REQUIRE(lcm.good());
  Listener l;
  lcm.subscribe(channel::kStatus, &Listener::on_status, &l);
  REQUIRE(pump_until(lcm, 5, [&] { return l.status.count("ekf") > 0; }));
  const int flood = 20000, trail = 20;
  // stamps 50 us apart, starting in the past: the whole flood stays behind the clock
  Utime t = wall_utime() - from_seconds(2);
  int32_t seq = 0;
  for (int i = 0; i < flood; ++i) {
    t += 50;
    imu_t m = still_imu(t, seq++);
    lcm.publish(channel::kImu, &m);
    if (i % 2000 == 0) lcm.handleTimeout(0);
  }
  for (int i = 0; i < trail; ++i) {  // paced, so that the last gap is closed by a message that arrives
    t += 5000;
    imu_t m = still_imu(t, seq++);
    lcm.publish(channel::kImu, &m);
    lcm.handleTimeout(10);
  }
  const int64_t sent = flood + trail;
  auto accounted = [&] {
    const auto it = l.status.find("ekf");
    if (it == l.status.end()) return int64_t{0};
    int64_t lost = 0;
    for (int k = 0; k < it->second.num_counters; ++k)
      if (it->second.counter_names[k] == "IMU: messages lost") lost = it->second.counter_values[k];
    return it->second.messages_in + lost;
  };
  // messages_in counts the IMU (and nothing else is sent to it); lost comes from the seq gaps
  CHECK(pump_until(lcm, 6, [&] { return accounted() == sent; }));
  const status_t& st = l.status["ekf"];
  int64_t lost = 0;
  for (int k = 0; k < st.num_counters; ++k)
    if (st.counter_names[k] == "IMU: messages lost") lost = st.counter_values[k];
  std::printf("IMU flood: %lld sent, %lld received by the ekf, %lld counted as lost, %lld dropped as bad input\n",
              static_cast<long long>(sent), static_cast<long long>(st.messages_in), static_cast<long long>(lost),
              static_cast<long long>(st.dropped_bad_input));
  CHECK(accounted() == sent);
  CHECK(ekf.stop() == 0);
}
