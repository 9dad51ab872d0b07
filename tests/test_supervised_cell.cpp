// The whole simulated cell under supervisord on the live bus (inside tests/netns.sh): vision is
// killed; ROBOT_POSITION goes to the EKF within the staleness timeout and back to VISION after
// supervisord has restarted it. Read from the session's lcm-logger recording.
#include "bus_support.hpp"
#include "test_support.hpp"

#include <tandem/channels.hpp>
#include <tandem/log_io.hpp>
#include <tandem/marker_detection_t.hpp>
#include <tandem/robot_position_t.hpp>

#include <catch2/catch.hpp>
#include <yaml-cpp/yaml.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>

using namespace tandem;
using namespace tandem::test;

namespace {

std::string run_command(const std::string& cmd) {
  std::string out;
  std::unique_ptr<FILE, int (*)(FILE*)> p(popen(cmd.c_str(), "r"), pclose);
  if (!p) return out;
  char buf[256];
  while (fgets(buf, sizeof buf, p.get())) out += buf;
  return out;
}

}  // namespace

TEST_CASE("supervised cell: vision killed -> ROBOT_POSITION from the EKF within the staleness timeout, VISION again after the restart") {
  const std::string build = std::filesystem::path(TANDEM_BIN_DIR).parent_path().string();
  const std::string run = build + "/test_out/cell_run";
  std::filesystem::remove_all(run);
  std::filesystem::create_directories(run);
  // the sim profile without its scripted covers, so that only the crash takes vision away
  YAML::Node profile = YAML::LoadFile(sim_profile());
  profile["camera"]["occlusions"] = YAML::Node(YAML::NodeType::Sequence);
  profile["camera"]["freezes"] = YAML::Node(YAML::NodeType::Sequence);
  const std::string profile_path = run + "/profile.yaml";
  std::ofstream(profile_path) << profile;

  setenv("TANDEM_BUILD", build.c_str(), 1);
  setenv("TANDEM_RUN", run.c_str(), 1);
  setenv("TANDEM_NETNS", "0", 1);
  const std::string tandem = source_dir() + "/tools/tandem";
  const std::string ctl = "supervisorctl -c " + source_dir() + "/deploy/supervisord.conf ";
  REQUIRE(std::system((tandem + " up " + profile_path + " >/dev/null").c_str()) == 0);
  struct Down {
    std::string cmd;
    ~Down() { std::system(cmd.c_str()); }
  } down{tandem + " down >/dev/null 2>&1"};
  // supervisorctl reads the same environment-based config as `tandem up`
  setenv("TANDEM_BIN", (build + "/bin").c_str(), 1);
  setenv("TANDEM_PROFILE", profile_path.c_str(), 1);
  setenv("TANDEM_LCM_URL", kBusUrl, 1);
  setenv("TANDEM_LOG_FILE", (run + "/session.lcm").c_str(), 1);
  setenv("TANDEM_LOG_EXCLUDE", "^CAMERA_IMAGE$", 1);

  // calibration, the arm over the robot, vision confirmed: well within 9 s of start
  std::this_thread::sleep_for(std::chrono::seconds(9));
  const std::string pid_before = run_command(ctl + "pid tandem:vision");
  REQUIRE(std::atoi(pid_before.c_str()) > 0);
  const Utime killed = wall_utime();
  REQUIRE(kill(std::atoi(pid_before.c_str()), SIGKILL) == 0);
  std::this_thread::sleep_for(std::chrono::seconds(5));
  const std::string pid_after = run_command(ctl + "pid tandem:vision");
  INFO("vision pid before " << pid_before << " after " << pid_after);
  CHECK(std::atoi(pid_after.c_str()) > 0);
  CHECK(pid_after != pid_before);
  REQUIRE(std::system((tandem + " down >/dev/null").c_str()) == 0);

  std::vector<marker_detection_t> det;
  std::vector<robot_position_t> pos;
  read_log(run + "/session.lcm", [&](const LogEvent& e) {
    const int n = static_cast<int>(e.data.size());
    if (e.channel == channel::kMarkerDetection) {
      marker_detection_t m;
      if (m.decode(e.data.data(), 0, n) == n) det.push_back(m);
    } else if (e.channel == channel::kRobotPosition) {
      robot_position_t m;
      if (m.decode(e.data.data(), 0, n) == n) pos.push_back(m);
    }
  });
  REQUIRE(det.size() > 100);
  // the newest result the killed vision sent, and the first one of its successor
  Utime last_before = 0, first_after = 0;
  for (const auto& d : det) {
    if (d.utime < killed) last_before = d.utime;
    else if (!first_after) first_after = d.utime;
  }
  REQUIRE(last_before > 0);
  REQUIRE(first_after > 0);
  bool vision_before = false;
  Utime ekf_from = 0, vision_again = 0;
  for (const auto& p : pos) {
    if (p.utime <= last_before && p.utime > last_before - 200000) vision_before |= p.source == robot_position_t::VISION;
    if (p.utime > last_before && !ekf_from && p.source == robot_position_t::EKF) ekf_from = p.utime;
    if (ekf_from && p.utime > ekf_from && !vision_again && p.source == robot_position_t::VISION) vision_again = p.utime;
  }
  const double stale_s = 4.0 / 30;
  std::printf("vision killed %.3f s after its last result; ROBOT_POSITION EKF %.3f s after it (timeout %.3f s); "
              "vision back (first result) after %.2f s, VISION again %.2f s after the kill\n",
              to_seconds(killed - last_before), to_seconds(ekf_from - last_before), stale_s,
              to_seconds(first_after - killed), to_seconds(vision_again - killed));
  CHECK(vision_before);
  REQUIRE(ekf_from > 0);
  // live: the decision comes with the first EKF sample past the timeout (5 ms apart, plus jitter)
  CHECK(to_seconds(ekf_from - last_before) >= stale_s);
  CHECK(to_seconds(ekf_from - last_before) <= stale_s + 0.03);
  CHECK(vision_again > first_after);
  CHECK(to_seconds(vision_again - first_after) < 1.0);  // N agreeing frames after it is back
}
