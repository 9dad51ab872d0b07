#include "node.hpp"

#include <tandem/arm_command_t.hpp>
#include <tandem/channels.hpp>
#include <tandem/frames.hpp>
#include <tandem/input_checks.hpp>
#include <tandem/interaction_t.hpp>
#include <tandem/mobile_command_t.hpp>
#include <tandem/validate.hpp>

#include <cmath>

namespace tandem::arm_control {

InteractionParams parse_interaction_params(const Config& c) {
  InteractionParams p;
  p.feeding = c.choice("feeding", {"stop", "non_stop"},
                       "stop: both stop for the grasp (the paper); non_stop: the arm rides along",
                       std::string("stop")) == "stop"
                  ? Feeding::Stop
                  : Feeding::NonStop;
  p.grasp_point_z_m = c.number("grasp_point_z_m", -1, 2, {"m", "the part on the robot, above the robot origin"}, 0.19);
  p.hover_height_m =
      c.number("hover_height_m", 0, 3, {"m", "end-effector above the grasp point while following"}, 0.50);
  p.align_m = c.number("align_m", 0.001, 1, {"m", "horizontal error under which the arm descends"}, 0.03);
  p.descend_speed_mps = c.number("descend_speed_mps", 0.001, 2, {"m/s", "speed of the descent"}, 0.08);
  p.d_stop_m = c.number("d_stop_m", 0.001, 3, {"m", "both stop at d_rel <= d_stop (eq. 1)"}, 0.35);
  p.stop_band_m =
      c.number("stop_band_m", 0, 1, {"m", "hysteresis: the stop is abandoned only above d_stop + band"}, 0.03);
  p.grasp_height_m =
      c.number("grasp_height_m", 0, 3, {"m", "non_stop: end-effector above the grasp point through the dwell"}, 0.30);
  p.grasp_dwell_s = c.number("grasp_dwell_s", 0, 600, {"s", "time the grasp takes"}, 2.0);
  p.cooldown_s = c.number("cooldown_s", 0, 3600, {"s", "after a grasp, before the next descent"}, 8.0);
  p.scope_radius_m = c.number("scope_radius_m", 0.01, 10,
                              {"m", "workspace: horizontal distance of the grasp point from the base axis"}, 1.0);
  p.scope_min_radius_m = c.number("scope_min_radius_m", 0, 10,
                                  {"m", "closer to the base axis is out of scope (the tool-down dead zone)"}, 0.15);
  p.scope_band_m = c.number("scope_band_m", 0, 1, {"m", "hysteresis of both scope radii"}, 0.03);
  p.setpoint_min_radius_m = c.number("setpoint_min_radius_m", 0, 10,
                                     {"m", "the end-effector goes around the base axis, not through it"}, 0.13);
  p.lead_s = c.number("lead_s", 0, 5, {"s", "aim ahead by the robot's velocity times this (the arm's lag)"}, 0.02);
  p.gain = c.number("gain", 0.01, 100, {"1/s", "setpoint error -> velocity"}, 3.0);
  p.max_speed_mps = c.number("max_speed_mps", 0.001, 10, {"m/s", "end-effector setpoint speed limit"}, 0.5);
  p.max_accel_mps2 = c.number("max_accel_mps2", 0.001, 100, {"m/s^2", "end-effector setpoint acceleration limit"}, 1.0);
  p.robot_decel_mps2 =
      c.number("robot_decel_mps2", 0.01, 100, {"m/s^2", "the robot's braking (sim_world.accel_mps2)"}, 0.2);
  p.position_timeout_s = c.number("position_timeout_s", 0.005, 60, {"s", "an older ROBOT_POSITION: fail-safe"}, 0.3);
  p.failsafe_min_s = c.number("failsafe_min_s", 0, 60, {"s", "a fail-safe lasts at least this long (no chatter)"}, 0.5);
  p.yaw = c.number("yaw", -M_PI, M_PI, {"rad", "end-effector yaw in U"}, 0.0);
  c.check(p.scope_min_radius_m < p.scope_radius_m, "scope_min_radius_m", "must be below scope_radius_m");
  c.check(p.grasp_height_m <= p.hover_height_m, "grasp_height_m", "must not be above hover_height_m");
  return p;
}

std::string check_robot_position(const robot_position_t& m) {
  if (!all_finite(m.position) || !all_finite(m.velocity) || !std::isfinite(m.age_s))
    return "ROBOT_POSITION: non-finite value";
  if (!all_within(m.position, 1000.0) || !all_within(m.velocity, 100.0)) return "ROBOT_POSITION: value out of range";
  if (m.source != robot_position_t::NONE && m.source != robot_position_t::VISION && m.source != robot_position_t::EKF)
    return "ROBOT_POSITION: unknown source";
  return "";
}

std::string check_arm_state(const arm_state_t& m, int dof) {
  if (m.num_joints != dof) return "ARM_STATE: num_joints is not the model's " + std::to_string(dof);
  for (int j = 0; j < m.num_joints; ++j)
    if (!std::isfinite(m.joint_position[j]) || !std::isfinite(m.joint_velocity[j]))
      return "ARM_STATE: non-finite value";
  if (!all_finite(m.ee_position) || !all_finite(m.ee_orientation)) return "ARM_STATE: non-finite value";
  if (!all_within(m.ee_position, 100.0)) return "ARM_STATE: value out of range";
  return "";
}

namespace {

class ArmControlNode : public Node {
 public:
  ArmControlNode(const Config& c, const Config& profile)
      : model_(parse_arm_model(profile.section("arm_model"))),
        core_(parse_interaction_params(c), *model_.kinematics, model_.T_U_B) {
    period_ = from_seconds(1.0 / c.number("rate_hz", 1, 1000, {"Hz", "ARM_COMMAND rate"}, 125));
    report_period_ = from_seconds(
        1.0 / c.number("report_hz", 0.1, 1000, {"Hz", "INTERACTION and MOBILE_COMMAND rate besides every change"}, 10));
  }

  void start(NodeContext& ctx) override {
    ctx.advertise(channel::kArmCommand);
    ctx.advertise(channel::kInteraction);
    ctx.advertise(channel::kMobileCommand);
    ctx.subscribe<robot_position_t>(channel::kRobotPosition, [this, &ctx](const robot_position_t& m) {
      if (auto why = check_robot_position(m); !why.empty()) return ctx.status().drop_bad_input(why);
      if (!position_gate_.admit(m.utime, ctx.now(), ctx.status())) return;
      core_.on_robot(RobotInput{m.utime, m.source != robot_position_t::NONE, vec3(m.position), vec3(m.velocity)});
    });
    ctx.subscribe<arm_state_t>(channel::kArmState, [this, &ctx](const arm_state_t& m) {
      if (auto why = check_arm_state(m, model_.kinematics->dof()); !why.empty())
        return ctx.status().drop_bad_input(why);
      if (!arm_gate_.admit(m.utime, ctx.now(), ctx.status())) return;
      ArmInput a;
      a.utime = m.utime;
      a.q = Eigen::Map<const Eigen::VectorXd>(m.joint_position.data(), m.num_joints);
      a.ee_position = vec3(m.ee_position);
      core_.on_arm(a);
    });
    ctx.every(period_, [this, &ctx](Utime t) { cycle(ctx, t); });
  }

 private:
  void cycle(NodeContext& ctx, Utime t) {
    const ControlOutput o = core_.tick(t);
    if (o.has_command) {
      arm_command_t cmd{};
      cmd.utime = t;
      cmd.num_joints = static_cast<int32_t>(o.q_command.size());
      cmd.joint_position.assign(o.q_command.data(), o.q_command.data() + o.q_command.size());
      to_array(o.target, cmd.target_position);
      ctx.publish(channel::kArmCommand, cmd);
    }
    const bool report = !last_report_ || t - last_report_ >= report_period_;
    if (report || o.mode != last_mode_ || o.reason != last_reason_) {
      interaction_t m{};
      m.utime = t;
      m.mode = static_cast<int8_t>(o.mode);
      m.relative_distance = o.d_rel;
      m.reason = o.reason;
      m.grasps = o.grasps;
      ctx.publish(channel::kInteraction, m);
    }
    if (report || o.mobile_stop != last_stop_) {
      mobile_command_t m{};
      m.utime = t;
      m.stop = o.mobile_stop;
      ctx.publish(channel::kMobileCommand, m);
    }
    const bool changed = o.mode != last_mode_ || o.reason != last_reason_;
    if (report) last_report_ = t;
    last_mode_ = o.mode;
    last_reason_ = o.reason;
    last_stop_ = o.mobile_stop;
    // STATUS goes out at 1 Hz: its counters need not be set on every 125 Hz cycle
    if (report || changed) update_status(ctx, o);
  }

  void update_status(NodeContext& ctx, const ControlOutput& o) {
    const InteractionCounters& c = core_.counters();
    StatusCounters& st = ctx.status();
    st.set("grasps", c.grasps);
    st.set("stops", c.stops);
    st.set("feeds", c.feeds);
    st.set("stops_abandoned", c.stops_abandoned);
    st.set("failsafe_stale", c.failsafe_stale);
    st.set("failsafe_none", c.failsafe_none);
    st.set("failsafe_unreachable", c.failsafe_unreachable);
    st.set("failsafe_singular", c.failsafe_singular);
    st.set("failsafe_no_arm_state", c.failsafe_no_arm);
    if (o.mode == Mode::Failsafe)
      st.set_state(status_t::DEGRADED, std::string("FAILSAFE: ") + o.reason);
    else
      st.set_state(status_t::OK, std::string(to_string(o.mode)) + ": " + o.reason);
  }

  ArmModel model_;
  InteractionController core_;
  Utime period_ = 8000, report_period_ = 100000;
  UtimeGate position_gate_{channel::kRobotPosition}, arm_gate_{channel::kArmState};
  Utime last_report_ = 0;
  Mode last_mode_ = Mode::Failsafe;
  std::string last_reason_;
  bool last_stop_ = true;
};

}  // namespace

NodeSpec arm_control_spec() {
  return {"arm_control",
          [](const Config& c, const Config& profile) { return std::make_unique<ArmControlNode>(c, profile); }};
}

}  // namespace tandem::arm_control
