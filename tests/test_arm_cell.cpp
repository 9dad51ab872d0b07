// The whole cell in simulated time (sim_world, sensors, EKF, camera, vision, switcher, the
// joint-level arm and arm_control): the arm follows the robot from above, both stop for the
// grasp, the robot drives on; non-stop feeding rides along. Occlusions as in the profile.
#include "test_support.hpp"

#include <tandem/arm_state_t.hpp>
#include <tandem/channels.hpp>
#include <tandem/interaction_t.hpp>
#include <tandem/log_io.hpp>
#include <tandem/mobile_command_t.hpp>
#include <tandem/pose_t.hpp>

#include "node_registry.hpp"

#include <catch2/catch.hpp>

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstdio>

using namespace tandem;
using namespace tandem::test;

namespace {

constexpr double kGraspZ = 0.19;  // arm_control.grasp_point_z_m

struct CellRun {
  std::vector<pose_t> truth;
  std::vector<arm_state_t> arm;
  std::vector<interaction_t> inter;
  std::vector<mobile_command_t> mobile;
  Utime t0 = 0;
  explicit CellRun(const std::string& log) {
    read_log(log, [&](const LogEvent& e) {
      const int n = static_cast<int>(e.data.size());
      auto take = [&](auto& v) {
        typename std::decay_t<decltype(v)>::value_type m;
        if (m.decode(e.data.data(), 0, n) == n) v.push_back(m);
      };
      if (e.channel == channel::kGroundTruth)
        take(truth);
      else if (e.channel == channel::kArmState)
        take(arm);
      else if (e.channel == channel::kInteraction)
        take(inter);
      else if (e.channel == channel::kMobileCommand)
        take(mobile);
    });
    REQUIRE(!truth.empty());
    t0 = truth.front().utime;
  }
  double s(Utime t) const { return to_seconds(t - t0); }
  const pose_t& gt(Utime t) const {
    auto it = std::lower_bound(truth.begin(), truth.end(), t, [](const pose_t& p, Utime u) { return p.utime < u; });
    return it == truth.end() ? truth.back() : *it;
  }
  int8_t mode_at(Utime t) const {
    int8_t m = interaction_t::FAILSAFE;
    for (const auto& i : inter) {
      if (i.utime > t) break;
      m = i.mode;
    }
    return m;
  }
  // [start, end) of each run of `mode`
  std::vector<std::pair<Utime, Utime>> intervals(int8_t mode) const {
    std::vector<std::pair<Utime, Utime>> out;
    for (size_t k = 0; k < inter.size(); ++k) {
      if (inter[k].mode != mode || (k && inter[k - 1].mode == mode)) continue;
      size_t j = k;
      while (j < inter.size() && inter[j].mode == mode) ++j;
      out.push_back({inter[k].utime, j < inter.size() ? inter[j].utime : inter.back().utime});
    }
    return out;
  }
  double horizontal_error(const arm_state_t& a) const {
    const pose_t& g = gt(a.utime);
    return std::hypot(a.ee_position[0] - g.position[0], a.ee_position[1] - g.position[1]);
  }
};

const std::vector<double> kMaxJointSpeed = {2.0943951023931953, 2.0943951023931953, 3.141592653589793,
                                            3.141592653589793,  3.141592653589793,  3.141592653589793};

}  // namespace

TEST_CASE("whole cell (stop feeding): the arm hovers over the robot, both stop for the grasp, the robot drives on") {
  const std::string log = simulate("arm_cell_stop", {}, 62, kCellNodes);
  const CellRun c(log);
  REQUIRE(c.arm.size() > 5000);
  // joint speeds within the limits all along
  double worst = 0;
  for (const auto& a : c.arm)
    for (int j = 0; j < a.num_joints; ++j) worst = std::max(worst, std::fabs(a.joint_velocity[j]) / kMaxJointSpeed[j]);
  CHECK(worst <= 1.0 + 1e-9);

  // APPROACH: from 2 s after the end-effector first comes within 5 cm of the point above the robot
  double track_worst = 0, reach_worst = 0;
  int tracked = 0;
  for (const auto& [a, b] : c.intervals(interaction_t::APPROACH)) {
    Utime reached = 0;
    for (const auto& s : c.arm) {
      if (s.utime < a || s.utime >= b) continue;
      const double e = c.horizontal_error(s);
      if (!reached && e <= 0.05) reached = s.utime;
      if (reached && s.utime >= reached + from_seconds(2)) {
        track_worst = std::max(track_worst, e);
        ++tracked;
      }
    }
    if (reached) reach_worst = std::max(reach_worst, to_seconds(reached - a));
  }
  std::printf(
      "whole cell: APPROACH horizontal error after 2 s of tracking max %.1f mm over %d samples (reached within "
      "%.2f s of entering APPROACH); joint speed max %.0f %% of its limit\n",
      1000 * track_worst, tracked, reach_worst, 100 * worst);
  CHECK(tracked > 500);
  CHECK(track_worst <= 0.02);

  // STOP: both still (< 1 mm/s) within 1 s, until the stop ends; the grasp cycle completes
  const auto stops = c.intervals(interaction_t::STOP);
  REQUIRE(stops.size() >= 2);
  double still_after = 0;
  for (const auto& [a, b] : stops) {
    for (size_t k = 1; k < c.arm.size(); ++k) {
      const auto& s = c.arm[k];
      if (s.utime < a + from_seconds(1.0) || s.utime >= b) continue;
      const double dt = to_seconds(s.utime - c.arm[k - 1].utime);
      const double ee_speed = std::hypot(std::hypot(s.ee_position[0] - c.arm[k - 1].ee_position[0],
                                                    s.ee_position[1] - c.arm[k - 1].ee_position[1]),
                                         s.ee_position[2] - c.arm[k - 1].ee_position[2]) /
                              dt;
      const pose_t& g = c.gt(s.utime);
      const double robot_speed = std::hypot(g.velocity[0], g.velocity[1]);
      still_after = std::max(still_after, std::max(ee_speed, robot_speed));
    }
    // the robot drives on after the grasp (unless it has reached the end of its path)
    const pose_t& later = c.gt(b + from_seconds(2));
    const bool at_end = std::hypot(later.position[0] - 0.9, later.position[1] + 1.35) < 0.05;
    INFO("stop at " << c.s(a) << " s");
    if (!at_end) CHECK(std::hypot(later.velocity[0], later.velocity[1]) > 0.05);
    CHECK(to_seconds(b - a) >= 2.0 - 0.01);  // the dwell
  }
  std::printf("whole cell: %zu stops for the grasp; fastest of arm and robot from 1 s into a stop: %.2f mm/s\n",
              stops.size(), 1000 * still_after);
  CHECK(still_after < 0.001);
  const interaction_t& last = c.inter.back();
  CHECK(last.grasps >= 2);
  // the robot reaches the end of its path
  CHECK(std::hypot(c.truth.back().position[0] - 0.9, c.truth.back().position[1] + 1.35) < 0.05);
}

TEST_CASE("whole cell (non-stop feeding): the arm rides along through the dwell, within 1 cm, the robot never stops") {
  const std::string log = simulate("arm_cell_non_stop", {"arm_control.feeding=non_stop"}, 46, kCellNodes);
  const CellRun c(log);
  const auto feeds = c.intervals(interaction_t::FEED);
  REQUIRE(feeds.size() >= 2);
  double worst = 0, lowest_speed = 1;
  int n = 0;
  for (const auto& [a, b] : feeds) {
    // the dwell: the last grasp_dwell_s of the feed, at the grasp height
    for (const auto& s : c.arm) {
      if (s.utime < b - from_seconds(2.0) || s.utime >= b) continue;
      worst = std::max(worst, c.horizontal_error(s));
      ++n;
    }
  }
  for (const auto& g : c.truth) {
    const double s = c.s(g.utime);
    if (s > 5.5 && s < 44) lowest_speed = std::min(lowest_speed, std::hypot(g.velocity[0], g.velocity[1]));
  }
  bool stop_commanded = false;
  for (const auto& m : c.mobile)
    if (c.s(m.utime) > 5.0) stop_commanded |= m.stop;
  std::printf(
      "non-stop feeding: %zu feeds, horizontal error through the dwell max %.1f mm over %d samples; robot speed "
      "never below %.3f m/s\n",
      feeds.size(), 1000 * worst, n, lowest_speed);
  CHECK(n > 300);
  CHECK(worst <= 0.01);
  CHECK(!stop_commanded);
  CHECK(lowest_speed > 0.09);
  CHECK(c.inter.back().grasps >= 2);
}
