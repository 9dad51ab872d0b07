#include "node.hpp"

#include <tandem/arm_state_t.hpp>
#include <tandem/cell_geometry.hpp>
#include <tandem/channels.hpp>
#include <tandem/frames.hpp>
#include <tandem/robot_position_t.hpp>
#include <tandem/validate.hpp>

namespace tandem::arm {
namespace {

HoverParams parse_hover(const Config& c, const Config& profile) {
  HoverParams p;
  auto home = c.numbers("home", 3, -100, 100);
  p.home = Eigen::Vector3d(home[0], home[1], home[2]);
  p.height_m = c.number("height_m", 0.05, 5);
  p.lead_s = c.number("lead_s", 0, 5);
  p.gain = c.number("gain", 0.01, 100);
  p.max_speed_mps = c.number("max_speed_mps", 0.001, 10);
  p.max_accel_mps2 = c.number("max_accel_mps2", 0.001, 100);
  p.target_timeout_s = c.number("target_timeout_s", 0.01, 60);
  const CellGeometry cell = parse_cell(profile.section("cell"));
  p.T_E_C = cell.T_E_C;
  p.marker_height_m = cell.T_M_A.translation().z();
  return p;
}

class HoverArmNode : public Node {
 public:
  HoverArmNode(const Config& c, const Config& profile) {
    c.choice("source", {"hover"});
    period_ = from_seconds(1.0 / c.number("rate_hz", 1, 1000));
    core_.emplace(parse_hover(c.section("hover"), profile));
  }

  void start(NodeContext& ctx) override {
    ctx.advertise(channel::kArmState);
    ctx.subscribe<robot_position_t>(channel::kRobotPosition, [this, &ctx](const robot_position_t& m) {
      if (!all_finite(m.position) || !all_finite(m.velocity) || !all_within(m.position, 1000.0) ||
          !all_within(m.velocity, 100.0))
        return ctx.status().drop_bad_input("ROBOT_POSITION: non-finite or absurd value");
      if (m.utime <= last_position_) return ctx.status().drop_bad_input("ROBOT_POSITION: utime not increasing");
      last_position_ = m.utime;
      if (m.source == robot_position_t::NONE) return ctx.status().count("position_none");
      core_->on_robot(m.utime, vec3(m.position), vec3(m.velocity));
    });
    ctx.every(period_, [this, &ctx](Utime t) {
      const Eigen::Isometry3d T_U_E = core_->step(t);
      arm_state_t s{};
      s.utime = t;
      s.num_joints = 0;  // the stand-in has no joints
      to_array(T_U_E.translation(), s.ee_position);
      quat_to_wxyz(Eigen::Quaterniond(T_U_E.linear()), s.ee_orientation);
      ctx.publish(channel::kArmState, s);
    });
  }

 private:
  std::optional<HoverArm> core_;
  Utime period_ = 8000;
  Utime last_position_ = 0;
};

}  // namespace

NodeSpec arm_spec() {
  return {"arm", [](const Config& c, const Config& profile) { return std::make_unique<HoverArmNode>(c, profile); }};
}

}  // namespace tandem::arm
