// The whole simulated cell under supervisord on the live bus (inside tests/netns.sh): services
// are killed mid-run; the switch, the fail-safe and the restart are read from the session's
// lcm-logger recording.
#include "bus_support.hpp"
#include "test_support.hpp"

#include <tandem/arm_state_t.hpp>
#include <tandem/channels.hpp>
#include <tandem/log_io.hpp>
#include <tandem/marker_detection_t.hpp>
#include <tandem/mobile_command_t.hpp>
#include <tandem/pose_t.hpp>
#include <tandem/robot_position_t.hpp>

#include <yaml-cpp/yaml.h>
#include <catch2/catch.hpp>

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

// `tandem up` on a copy of the sim profile without its scripted covers (so that only the kill
// takes vision away); `tandem down` at the end.
class SupervisedCell {
 public:
  explicit SupervisedCell(const std::string& name) {
    build_ = std::filesystem::path(TANDEM_BIN_DIR).parent_path().string();
    run_ = build_ + "/test_out/" + name;
    std::filesystem::remove_all(run_);
    std::filesystem::create_directories(run_);
    YAML::Node profile = YAML::LoadFile(sim_profile());
    profile["camera"]["occlusions"] = YAML::Node(YAML::NodeType::Sequence);
    profile["camera"]["freezes"] = YAML::Node(YAML::NodeType::Sequence);
    const std::string profile_path = run_ + "/profile.yaml";
    std::ofstream(profile_path) << profile;
    setenv("TANDEM_BUILD", build_.c_str(), 1);
    setenv("TANDEM_RUN", run_.c_str(), 1);
    setenv("TANDEM_NETNS", "0", 1);
    tandem_ = source_dir() + "/tools/tandem";
    // this run's files (`tandem up` keeps a TANDEM_LOG_FILE it is given); supervisorctl reads
    // the same environment-based config as `tandem up`
    setenv("TANDEM_LOG_FILE", (run_ + "/session.lcm").c_str(), 1);
    setenv("TANDEM_LOG_EXCLUDE", "^CAMERA_IMAGE$", 1);
    setenv("TANDEM_BIN", (build_ + "/bin").c_str(), 1);
    setenv("TANDEM_PROFILE", profile_path.c_str(), 1);
    setenv("TANDEM_LCM_URL", kBusUrl, 1);
    REQUIRE(std::system((tandem_ + " up " + profile_path + " >/dev/null").c_str()) == 0);
  }
  ~SupervisedCell() { down(); }
  void down() {
    if (!up_) return;
    up_ = false;
    std::system((tandem_ + " down >/dev/null 2>&1").c_str());
  }
  int pid(const std::string& program) const {
    return std::atoi(
        run_command("supervisorctl -c " + source_dir() + "/deploy/supervisord.conf pid tandem:" + program).c_str());
  }
  std::string log() const { return run_ + "/session.lcm"; }

 private:
  std::string build_, run_, tandem_;
  bool up_ = true;
};

struct PositionWatch {
  int vision_run = 0;
  void on_position(const lcm::ReceiveBuffer*, const std::string&, const robot_position_t* m) {
    vision_run = m->source == robot_position_t::VISION ? vision_run + 1 : 0;
  }
};

// Waits (up to `timeout_s`) until ROBOT_POSITION has been VISION for a second: the arm is over the robot.
bool wait_for_vision(double timeout_s) {
  lcm::LCM lcm(kBusUrl);
  PositionWatch w;
  lcm.subscribe(channel::kRobotPosition, &PositionWatch::on_position, &w);
  return pump_until(lcm, timeout_s, [&] { return w.vision_run >= 200; });
}

template <class T>
std::vector<T> read_channel(const std::string& log, const char* channel) {
  std::vector<T> out;
  read_log(log, [&](const LogEvent& e) {
    if (e.channel != channel) return;
    T m;
    if (m.decode(e.data.data(), 0, static_cast<int>(e.data.size())) == static_cast<int>(e.data.size()))
      out.push_back(m);
  });
  return out;
}

}  // namespace

TEST_CASE(
    "supervised cell: vision killed -> ROBOT_POSITION from the EKF within the staleness timeout, VISION again after "
    "the restart") {
  SupervisedCell cell("cell_vision_kill");
  REQUIRE(wait_for_vision(25));
  const int pid_before = cell.pid("vision");
  REQUIRE(pid_before > 0);
  const Utime killed = wall_utime();
  REQUIRE(kill(pid_before, SIGKILL) == 0);
  std::this_thread::sleep_for(std::chrono::seconds(5));
  const int pid_after = cell.pid("vision");
  INFO("vision pid before " << pid_before << " after " << pid_after);
  CHECK(pid_after > 0);
  CHECK(pid_after != pid_before);
  cell.down();

  const auto det = read_channel<marker_detection_t>(cell.log(), channel::kMarkerDetection);
  const auto pos = read_channel<robot_position_t>(cell.log(), channel::kRobotPosition);
  REQUIRE(det.size() > 100);
  // the newest result the killed vision sent, and the first one of its successor
  Utime last_before = 0, first_after = 0;
  for (const auto& d : det) {
    if (d.utime < killed)
      last_before = d.utime;
    else if (!first_after)
      first_after = d.utime;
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
  std::printf(
      "vision killed %.3f s after its last result; ROBOT_POSITION EKF %.3f s after it (timeout %.3f s); "
      "vision back (first result) after %.2f s, VISION again %.2f s after the kill\n",
      to_seconds(killed - last_before), to_seconds(ekf_from - last_before), stale_s, to_seconds(first_after - killed),
      to_seconds(vision_again - killed));
  CHECK(vision_before);
  REQUIRE(ekf_from > 0);
  // live: the decision comes with the first EKF sample past the timeout (5 ms apart, plus jitter)
  CHECK(to_seconds(ekf_from - last_before) >= stale_s);
  CHECK(to_seconds(ekf_from - last_before) <= stale_s + 0.03);
  CHECK(vision_again > first_after);
  CHECK(to_seconds(vision_again - first_after) < 1.5);  // N agreeing frames after it is back
}

TEST_CASE(
    "supervised cell: ekf and vision gone -> the arm holds and MOBILE_COMMAND stop within the timeout, killed, "
    "supervisord brings them back and the cell goes on") {
  SupervisedCell cell("cell_failsafe");
  REQUIRE(wait_for_vision(25));
  // 1. killed: supervisord restarts both at once (the EKF takes up its stored calibration)
  const int ekf = cell.pid("ekf"), vision = cell.pid("vision");
  REQUIRE(ekf > 0);
  REQUIRE(vision > 0);
  const Utime killed = wall_utime();
  kill(ekf, SIGKILL);
  kill(vision, SIGKILL);
  std::this_thread::sleep_for(std::chrono::seconds(3));
  CHECK(cell.pid("ekf") != ekf);
  CHECK(cell.pid("vision") != vision);
  // 2. gone for longer (a crash loop, a host down): stopped, then started again
  const std::string ctl = "supervisorctl -c " + source_dir() + "/deploy/supervisord.conf ";
  const Utime gone = wall_utime();
  REQUIRE(std::system((ctl + "stop tandem:ekf tandem:vision >/dev/null").c_str()) == 0);
  std::this_thread::sleep_for(std::chrono::seconds(2));
  const Utime back = wall_utime();
  REQUIRE(std::system((ctl + "start tandem:ekf tandem:vision >/dev/null").c_str()) == 0);
  std::this_thread::sleep_for(std::chrono::seconds(6));
  cell.down();

  const auto mobile = read_channel<mobile_command_t>(cell.log(), channel::kMobileCommand);
  const auto truth = read_channel<pose_t>(cell.log(), channel::kGroundTruth);
  const auto pos = read_channel<robot_position_t>(cell.log(), channel::kRobotPosition);
  REQUIRE(!mobile.empty());
  REQUIRE(!truth.empty());
  // after the kill the positions go on (EKF or VISION, never a lasting NONE)
  Utime longest_none = 0, none_since = 0;
  for (const auto& p : pos) {
    if (p.utime < killed || p.utime > gone) continue;
    if (p.source == robot_position_t::NONE) {
      if (!none_since) none_since = p.utime;
      longest_none = std::max(longest_none, p.utime - none_since);
    } else {
      none_since = 0;
    }
  }
  // when the positions actually stopped (supervisorctl itself takes a moment to stop them)
  Utime last_good = gone;
  for (const auto& p : pos)
    if (p.utime >= gone && p.utime < back && p.source != robot_position_t::NONE) last_good = p.utime;
  Utime stop_at = 0, resume_at = 0;
  for (const auto& m : mobile) {
    if (m.utime < last_good) continue;
    if (!stop_at && m.stop) stop_at = m.utime;
    if (stop_at && !resume_at && !m.stop && m.utime > back) resume_at = m.utime;
  }
  REQUIRE(stop_at > 0);
  double arm_motion = 0;  // how far the arm moved while held
  const auto arm = read_channel<arm_state_t>(cell.log(), channel::kArmState);
  const arm_state_t* held = nullptr;
  for (const auto& a : arm) {
    if (a.utime < stop_at + from_seconds(0.5) || a.utime > back) continue;
    if (!held) held = &a;
    arm_motion = std::max(arm_motion,
                          std::hypot(a.ee_position[0] - held->ee_position[0], a.ee_position[1] - held->ee_position[1]));
  }
  double speed_after = 0;
  for (const auto& g : truth)
    if (resume_at && g.utime > resume_at + from_seconds(1.5))
      speed_after = std::max(speed_after, std::hypot(g.velocity[0], g.velocity[1]));
  const double timeout = 0.3;  // arm_control.position_timeout_s; the switcher's NONE comes sooner
  std::printf(
      "ekf and vision killed: longest NONE %.3f s (supervisord restarted both); stopped for 2 s: MOBILE_COMMAND "
      "stop %.3f s after the last position (timeout %.1f s), the arm moved %.1f mm while held; resumed %.2f s after "
      "the start, "
      "robot at %.3f m/s again\n",
      to_seconds(longest_none), to_seconds(stop_at - last_good), timeout, 1000 * arm_motion,
      resume_at ? to_seconds(resume_at - back) : -1.0, speed_after);
  // supervisord brings them back within a few seconds; if positions were gone for longer than
  // arm_control's timeout, the fail-safe must have stopped the robot meanwhile
  CHECK(to_seconds(longest_none) < 3.0);
  bool stopped_after_kill = false;
  for (const auto& m : mobile)
    if (m.utime > killed && m.utime < gone) stopped_after_kill |= m.stop;
  if (to_seconds(longest_none) > 0.35) CHECK(stopped_after_kill);
  CHECK(to_seconds(stop_at - last_good) <= timeout + 0.05);
  CHECK(arm_motion < 0.005);
  REQUIRE(resume_at > 0);
  CHECK(speed_after > 0.05);
}

TEST_CASE("supervised cell: the recorder killed and restarted appends to the session's log: both parts intact") {
  SupervisedCell cell("cell_logger_kill");
  std::this_thread::sleep_for(std::chrono::seconds(5));
  const int logger = cell.pid("logger");
  REQUIRE(logger > 0);
  const auto size_before = std::filesystem::file_size(cell.log());
  REQUIRE(size_before > 100000);
  const Utime killed = wall_utime();
  kill(logger, SIGKILL);
  std::this_thread::sleep_for(std::chrono::seconds(4));
  CHECK(cell.pid("logger") != logger);
  cell.down();
  const auto truth = read_channel<pose_t>(cell.log(), channel::kGroundTruth);
  int before = 0, after = 0;
  for (const auto& g : truth) {
    before += g.utime < killed - from_seconds(1);
    after += g.utime > killed + from_seconds(2);
  }
  std::printf(
      "recorder killed: %d GROUND_TRUTH before, %d after its restart in one log (%.1f MB, %.1f MB at the kill)\n",
      before, after, std::filesystem::file_size(cell.log()) / 1e6, size_before / 1e6);
  CHECK(std::filesystem::file_size(cell.log()) > size_before);
  CHECK(before > 200);  // over a second at 200 Hz before the kill, none lost to an overwrite
  CHECK(after > 200);
}
