#include "node.hpp"

#include "ur_rtde_node.hpp"

#include <tandem/arm_command_t.hpp>
#include <tandem/arm_state_t.hpp>
#include <tandem/cell_geometry.hpp>
#include <tandem/channels.hpp>
#include <tandem/frames.hpp>
#include <tandem/input_checks.hpp>
#include <tandem/robot_position_t.hpp>
#include <tandem/validate.hpp>

#include <cmath>

namespace tandem::arm {
namespace {

HoverParams parse_hover(const Config& c, const Config& profile) {
  HoverParams p;
  auto home = c.numbers("home", 3, -100, 100, {"m", "end-effector position in U before any robot position"},
                        std::vector<double>{0.8, -0.8, 0.7});
  p.home = Eigen::Vector3d(home[0], home[1], home[2]);
  p.height_m = c.number("height_m", 0.05, 5, {"m", "camera above the marker"}, 0.45);
  p.lead_s = c.number("lead_s", 0, 5, {"s", "aim ahead by the robot's velocity times this"}, 0.3);
  p.gain = c.number("gain", 0.01, 100, {"1/s", "position error -> velocity"}, 3.0);
  p.max_speed_mps = c.number("max_speed_mps", 0.001, 10, {"m/s", "end-effector speed limit"}, 0.5);
  p.max_accel_mps2 = c.number("max_accel_mps2", 0.001, 100, {"m/s^2", "end-effector acceleration limit"}, 1.5);
  p.target_timeout_s =
      c.number("target_timeout_s", 0.01, 60, {"s", "an older ROBOT_POSITION is no target: hold still"}, 0.5);
  const CellGeometry cell = parse_cell(profile.section("cell"));
  p.T_E_C = cell.T_E_C;
  p.marker_height_m = cell.T_M_A.translation().z();
  return p;
}

class ArmNode : public Node {
 public:
  ArmNode(const Config& c, const Config& profile) {
    source_ = c.choice("source", {"sim", "hover", "ur_rtde"},
                       "sim: joints track ARM_COMMAND on arm_model; hover: a Cartesian stand-in above the robot; "
                       "ur_rtde: a UR e-Series controller over RTDE, ARM_COMMAND as servoj (docs/ur_rtde.md)");
    period_ = from_seconds(1.0 / c.number("rate_hz", 1, 1000, {"Hz", "ARM_STATE rate (sim, hover)"}, 125));
    // describe() reads every source's keys
    if (source_ == "hover" || c.describing()) {
      hover_.emplace(parse_hover(c.section("hover", "The hover source's motion."), profile));
      if (!c.describing()) {
        c.skip("sim");
        c.skip("ur_rtde");
        return;
      }
    }
    c.skip("hover");
    model_ = parse_arm_model(profile.section("arm_model"));
    if (source_ == "ur_rtde" || c.describing()) {
      const UrRtdeParams up = parse_ur_rtde(
          c.section("ur_rtde", "The UR e-Series controller (source: ur_rtde): RTDE state, servoj commands."));
      c.check(c.describing() || model_.kinematics->dof() == 6, "source", "ur_rtde needs a 6-joint arm_model");
      if (!c.describing()) {
        c.skip("sim");
        ur_ = std::make_unique<UrRtdeArm>(up, std::move(model_));
        return;
      }
    } else {
      c.skip("ur_rtde");
    }
    Config s = c.section("sim", "The joint simulator (source: sim).");
    JointArmParams jp;
    jp.gain =
        s.number("gain", 0.1, 1000, {"1/s", "joint position error -> velocity, on top of the command's rate"}, 20.0);
    jp.command_timeout_s =
        s.number("command_timeout_s", 0.001, 10, {"s", "no ARM_COMMAND for this long: brake and hold"}, 0.1);
    const int dof = model_.kinematics->dof();
    const auto q0 = s.numbers("initial_joints", static_cast<size_t>(dof), -20, 20,
                              {"rad", "joint positions at start, one per joint of arm_model"});
    const Eigen::VectorXd q = Eigen::Map<const Eigen::VectorXd>(q0.data(), dof);
    s.check(model_.kinematics->within_limits(q), "initial_joints", "outside arm_model's joint limits");
    s.finish();
    sim_params_ = jp;
    q0_ = q;
  }

  void start(NodeContext& ctx) override {
    if (ur_) return ur_->start(ctx);
    ctx.advertise(channel::kArmState);
    if (hover_) return start_hover(ctx);
    sim_.emplace(*model_.kinematics, sim_params_, q0_, ctx.now());
    ctx.subscribe<arm_command_t>(channel::kArmCommand, [this, &ctx](const arm_command_t& m) {
      if (auto why = check_command(m); !why.empty()) return ctx.status().drop_bad_input(why);
      if (!command_gate_.admit(m.utime, ctx.now(), ctx.status())) return;
      const Eigen::VectorXd q = Eigen::Map<const Eigen::VectorXd>(m.joint_position.data(), m.num_joints);
      if (!sim_->command(m.utime, q)) return ctx.status().drop_bad_input("ARM_COMMAND: outside the joint limits");
    });
    ctx.every(period_, [this, &ctx](Utime t) {
      sim_->advance_to(t);
      const Eigen::Isometry3d T_U_E = model_.T_U_B * sim_->T_B_E();
      arm_state_t s{};
      s.utime = t;
      s.num_joints = static_cast<int32_t>(sim_->q().size());
      s.joint_position.assign(sim_->q().data(), sim_->q().data() + sim_->q().size());
      s.joint_velocity.assign(sim_->qd().data(), sim_->qd().data() + sim_->qd().size());
      to_array(T_U_E.translation(), s.ee_position);
      quat_to_wxyz(Eigen::Quaterniond(T_U_E.linear()), s.ee_orientation);
      ctx.publish(channel::kArmState, s);
    });
  }

 private:
  std::string check_command(const arm_command_t& m) const {
    if (m.num_joints != model_.kinematics->dof()) return "ARM_COMMAND: num_joints is not the model's";
    for (double v : m.joint_position)
      if (!std::isfinite(v)) return "ARM_COMMAND: non-finite value";
    if (!all_finite(m.target_position)) return "ARM_COMMAND: non-finite value";
    return "";
  }

  void start_hover(NodeContext& ctx) {
    ctx.subscribe<robot_position_t>(channel::kRobotPosition, [this, &ctx](const robot_position_t& m) {
      if (!all_finite(m.position) || !all_finite(m.velocity) || !all_within(m.position, 1000.0) ||
          !all_within(m.velocity, 100.0))
        return ctx.status().drop_bad_input("ROBOT_POSITION: non-finite or absurd value");
      if (!position_gate_.admit(m.utime, ctx.now(), ctx.status())) return;
      if (m.source == robot_position_t::NONE) return ctx.status().count("position_none");
      hover_->on_robot(m.utime, vec3(m.position), vec3(m.velocity));
    });
    ctx.every(period_, [this, &ctx](Utime t) {
      const Eigen::Isometry3d T_U_E = hover_->step(t);
      arm_state_t s{};
      s.utime = t;
      s.num_joints = 0;  // the stand-in has no joints
      to_array(T_U_E.translation(), s.ee_position);
      quat_to_wxyz(Eigen::Quaterniond(T_U_E.linear()), s.ee_orientation);
      ctx.publish(channel::kArmState, s);
    });
  }

  std::string source_;
  Utime period_ = 8000;
  std::optional<HoverArm> hover_;
  std::unique_ptr<UrRtdeArm> ur_;
  ArmModel model_;
  JointArmParams sim_params_;
  Eigen::VectorXd q0_;
  std::optional<JointArm> sim_;
  UtimeGate position_gate_{channel::kRobotPosition}, command_gate_{channel::kArmCommand};
};

}  // namespace

NodeSpec arm_spec() {
  return {"arm", [](const Config& c, const Config& profile) { return std::make_unique<ArmNode>(c, profile); }};
}

}  // namespace tandem::arm
