// The interaction mode (arm_control core) and the arm simulator: the paper's Figs. 2-3 on the
// two-link arm, hysteresis, the fail-safe, joint limits, and the nodes' input checks.
#include "arm/joint_arm.hpp"
#include "arm_control/interaction_controller.hpp"
#include "interaction_figure.hpp"
#include "test_support.hpp"

#include <tandem/arm_command_t.hpp>
#include <tandem/arm_kinematics.hpp>
#include <tandem/arm_state_t.hpp>
#include <tandem/channels.hpp>
#include <tandem/interaction_t.hpp>
#include <tandem/loop_host.hpp>
#include <tandem/mobile_command_t.hpp>
#include <tandem/robot_position_t.hpp>

#include "node_registry.hpp"

#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>

using namespace tandem;
using arm_control::Mode;

namespace {

struct Transition {
  double t_s;
  Mode from, to;
  double d_rel, radius;
};

std::vector<Transition> transitions(const InteractionRun& r) {
  std::vector<Transition> out;
  for (size_t k = 1; k < r.samples.size(); ++k)
    if (r.samples[k].mode != r.samples[k - 1].mode)
      out.push_back(
          {r.samples[k].t_s, r.samples[k - 1].mode, r.samples[k].mode, r.samples[k].d_rel, r.samples[k].point.norm()});
  return out;
}

}  // namespace

TEST_CASE(
    "interaction (Figs. 2-3): a point passing the two-link arm vertically and horizontally: OUT_OF_SCOPE -> APPROACH "
    "-> STOP at the configured distances") {
  for (const char* dir : {"vertical", "horizontal"}) {
    const InteractionRun run = run_interaction_figure(dir);
    const auto& p = run.params;
    const auto tr = transitions(run);
    INFO(dir);
    for (const auto& x : tr)
      std::printf("%-10s %6.2f s %-12s -> %-12s d_rel %.3f m, point %.3f m from the base\n", dir, x.t_s,
                  to_string(x.from), to_string(x.to), x.d_rel, x.radius);
    REQUIRE(tr.size() >= 4);
    // the point starts out of reach; the arm holds still until it comes within the scope (with the band)
    CHECK(run.samples.front().mode != Mode::Approach);
    const auto in_scope =
        std::find_if(tr.begin(), tr.end(), [](const Transition& x) { return x.to == Mode::Approach; });
    REQUIRE(in_scope != tr.end());
    CHECK(in_scope->radius <= p.scope_radius_m - p.scope_band_m);
    CHECK(in_scope->radius >= p.scope_radius_m - p.scope_band_m - 0.002);  // 0.1 m/s * 8 ms past it at most
    for (const auto& s : run.samples)
      if (s.t_s < in_scope->t_s && s.mode == Mode::OutOfScope) CHECK((s.ee - run.samples.front().ee).norm() < 1e-6);
    // then it moves to the point and both stop at d_rel <= d_stop
    const auto stop = std::find_if(tr.begin(), tr.end(), [](const Transition& x) { return x.to == Mode::Stop; });
    REQUIRE(stop != tr.end());
    CHECK(stop > in_scope);
    CHECK(stop->d_rel <= p.d_stop_m);
    CHECK(stop->d_rel >= p.d_stop_m - 0.01);
    // in STOP the point comes to rest and stays for the dwell
    const InteractionSample* settled = nullptr;
    for (const auto& s : run.samples)
      if (s.mode == Mode::Stop && s.t_s >= stop->t_s + 1.0) {
        if (!settled) settled = &s;
        CHECK((s.point - settled->point).norm() < 1e-9);
      }
    REQUIRE(settled);
    // after the dwell the point drives on and finally leaves the scope: the arm holds again
    CHECK(tr.back().to == Mode::OutOfScope);
    CHECK(run.samples.back().point.norm() > p.scope_radius_m);
    write_csv(run, test::out_path(std::string("interaction_") + dir + ".csv"));
  }
}

namespace {
// A UR10e cell without the bus: the controller, the joint-level arm, a robot driving straight.
struct UrCell {
  std::unique_ptr<ArmKinematics> kin = make_ur10e(ur10e_limits());
  Eigen::Isometry3d T_U_B = Eigen::Isometry3d::Identity();
  std::optional<arm_control::InteractionController> ctl;
  std::optional<arm::JointArm> arm;
  Utime t = 1700000000000000;
  Eigen::Vector3d robot{0.4, -0.6, 0};
  Eigen::Vector3d velocity{0.1, 0, 0};
  bool publish_positions = true, position_valid = true;
  std::vector<arm_control::ControlOutput> outs;
  UrCell() {
    T_U_B.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
    T_U_B.translation() = Eigen::Vector3d(0.8, -1.1, 1.25);
    arm_control::InteractionParams p;
    ctl.emplace(p, *kin, T_U_B);
    Eigen::VectorXd q0(6);
    q0 << -1.6220, 2.6285, 1.9158, 0.1681, 1.5708, -3.0904;
    arm.emplace(*kin, arm::JointArmParams{}, q0, t);
  }
  void run_for(double s) {
    const Utime end = t + from_seconds(s);
    for (; t < end; t += 8000) {
      const bool stop = !outs.empty() && outs.back().mobile_stop;
      velocity.x() = stop ? 0.0 : 0.1;
      robot += velocity * 0.008;
      arm->advance_to(t);
      if (publish_positions) ctl->on_robot({t, position_valid, robot, velocity});
      ctl->on_arm({t, arm->q(), (T_U_B * arm->T_B_E()).translation()});
      outs.push_back(ctl->tick(t));
      if (outs.back().has_command) arm->command(t, outs.back().q_command);
    }
  }
};
}  // namespace

TEST_CASE(
    "arm_control fail-safe: stale, NONE -> FAILSAFE (arm holds, robot stops) within the timeout, resumes when fresh") {
  UrCell cell;
  cell.run_for(4);
  REQUIRE(cell.outs.back().mode != Mode::Failsafe);
  SECTION("positions stop coming") {
    cell.publish_positions = false;
    const Utime stopped = cell.t;
    cell.run_for(1);
    double failsafe_at = -1;
    for (const auto& o : cell.outs)
      if (o.utime >= stopped && o.mode == Mode::Failsafe && failsafe_at < 0)
        failsafe_at = to_seconds(o.utime - stopped);
    std::printf("arm_control: positions stopped -> FAILSAFE after %.3f s (timeout 0.3 s)\n", failsafe_at);
    CHECK(failsafe_at >= 0.29);
    CHECK(failsafe_at <= 0.31);
    CHECK(cell.outs.back().mobile_stop);
    CHECK(cell.ctl->counters().failsafe_stale == 1);
    // the arm holds: its setpoint stops moving once braked
    const Eigen::Vector3d held = cell.outs.back().target;
    cell.run_for(0.5);
    CHECK((cell.outs.back().target - held).norm() < 1e-9);
    cell.publish_positions = true;
    cell.run_for(1.0);
    CHECK(cell.outs.back().mode != Mode::Failsafe);
  }
  SECTION("source NONE") {
    cell.position_valid = false;
    cell.run_for(0.1);
    CHECK(cell.outs.back().mode == Mode::Failsafe);
    CHECK(cell.outs.back().mobile_stop);
    CHECK(cell.ctl->counters().failsafe_none == 1);
  }
}

TEST_CASE("arm_control on the UR10e: one straight pass gives one clean grasp cycle, no chatter between modes") {
  UrCell cell;
  cell.run_for(12);
  int changes = 0;
  for (size_t k = 1; k < cell.outs.size(); ++k) changes += cell.outs[k].mode != cell.outs[k - 1].mode;
  CHECK(changes <= 5);  // FAILSAFE(start) -> APPROACH -> STOP -> WITHDRAW -> APPROACH
  CHECK(cell.ctl->counters().grasps == 1);
  CHECK(cell.ctl->counters().stops_abandoned == 0);
}

TEST_CASE("joint-level arm: tracks a moving command within the joint speed and acceleration limits") {
  const auto kin = make_ur10e(ur10e_limits());
  Eigen::VectorXd q0 = Eigen::VectorXd::Zero(6);
  arm::JointArm a(*kin, arm::JointArmParams{}, q0, 0);
  double worst_v = 0, worst_a = 0;
  Eigen::VectorXd prev = Eigen::VectorXd::Zero(6);
  for (Utime t = 8000; t <= from_seconds(6); t += 8000) {
    Eigen::VectorXd cmd = Eigen::VectorXd::Constant(6, 3.0 * std::min(1.0, to_seconds(t)));  // a 3 rad step, ramped
    a.command(t, cmd);
    a.advance_to(t);
    for (int j = 0; j < 6; ++j) {
      worst_v = std::max(worst_v, std::fabs(a.qd()[j]) / kin->limits().max_speed[j]);
      worst_a = std::max(worst_a, std::fabs(a.qd()[j] - prev[j]) / 0.008 / kin->limits().max_accel[j]);
    }
    prev = a.qd();
  }
  CHECK(worst_v <= 1.0 + 1e-9);
  CHECK(worst_a <= 1.0 + 1e-6);
  CHECK((a.q() - Eigen::VectorXd::Constant(6, 3.0)).norm() < 1e-3);  // arrived, no overshoot left
  CHECK(!a.command(7000000, Eigen::VectorXd::Constant(5, 0.0)));     // wrong size: ignored
  CHECK(!a.command(7000000, Eigen::VectorXd::Constant(6, 100.0)));   // outside the limits: ignored
}

TEST_CASE(
    "arm and arm_control nodes: undecodable, NaN, wrong num_joints and backwards utime are counted and dropped, the "
    "arm never moves on them") {
  LoopHost host;
  Config profile = Config::load_file(test::sim_profile());
  for (const char* n : {"arm", "arm_control"}) {
    Config section = profile.section(n);
    host.add_node(n, node_spec(n).make(section, profile));
  }
  std::vector<arm_state_t> states;
  host.set_tap([&](const std::string& ch, const std::vector<uint8_t>& b, Utime) {
    if (ch != channel::kArmState) return;
    arm_state_t m;
    m.decode(b.data(), 0, static_cast<int>(b.size()));
    states.push_back(m);
  });
  const Utime t0 = 1700000000000000;
  host.start(t0);
  auto push = [&](const char* ch, const auto& m, Utime t) {
    std::vector<uint8_t> b(static_cast<size_t>(m.getEncodedSize()));
    m.encode(b.data(), 0, static_cast<int>(b.size()));
    host.push(ch, b, t);
  };
  host.run_until(t0 + 500000);
  REQUIRE(!states.empty());
  const arm_state_t rest = states.back();
  // bad input on all three channels
  const Utime t = t0 + 600000;
  host.push(channel::kRobotPosition, {1, 2, 3}, t);
  host.push(channel::kArmState, {1, 2, 3}, t);
  host.push(channel::kArmCommand, {1, 2, 3}, t);
  robot_position_t nan_pos{};
  nan_pos.utime = t;
  nan_pos.source = robot_position_t::VISION;
  nan_pos.position[0] = std::nan("");
  push(channel::kRobotPosition, nan_pos, t);
  arm_state_t wrong = rest;
  wrong.utime = t + 1;
  wrong.num_joints = 2;
  wrong.joint_position.resize(2);
  wrong.joint_velocity.resize(2);
  push(channel::kArmState, wrong, t);
  arm_state_t back = rest;
  back.utime = t0;  // backwards
  push(channel::kArmState, back, t);
  arm_command_t wild{};
  wild.utime = t + 2;
  wild.num_joints = 3;
  wild.joint_position = {1, 2, 3};
  push(channel::kArmCommand, wild, t);
  arm_command_t nan_cmd{};
  nan_cmd.utime = t + 3;
  nan_cmd.num_joints = 6;
  nan_cmd.joint_position = {0, 0, std::nan(""), 0, 0, 0};
  push(channel::kArmCommand, nan_cmd, t);
  arm_command_t late = nan_cmd;
  late.utime = t0;  // backwards
  late.joint_position = {1, 1, 1, 1, 1, 1};
  push(channel::kArmCommand, late, t);
  host.run_until(t0 + 2000000);
  const StatusCounters* arm = host.status_of("arm");
  const StatusCounters* ctl = host.status_of("arm_control");
  REQUIRE(arm);
  REQUIRE(ctl);
  CHECK(arm->dropped_bad_input() == 4);  // undecodable, wrong num_joints, NaN, backwards
  CHECK(ctl->dropped_bad_input() == 5);  // ROBOT_POSITION: undecodable, NaN; ARM_STATE: undecodable, wrong, backwards
  // no ROBOT_POSITION ever: arm_control holds the arm where it was
  for (int j = 0; j < 6; ++j) CHECK(std::fabs(states.back().joint_position[j] - rest.joint_position[j]) < 1e-9);
}
