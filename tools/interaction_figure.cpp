#include "interaction_figure.hpp"

#include "arm/joint_arm.hpp"

#include <tandem/arm_kinematics.hpp>

#include <cmath>
#include <fstream>
#include <stdexcept>

namespace tandem {

InteractionRun run_interaction_figure(const std::string& direction) {
  if (direction != "vertical" && direction != "horizontal")
    throw std::invalid_argument("direction: vertical | horizontal");
  JointLimits lim;
  lim.lower = Eigen::Vector2d(-2 * M_PI, -2 * M_PI);  // turns both ways, like the UR's joints
  lim.upper = Eigen::Vector2d(2 * M_PI, 2 * M_PI);
  lim.max_speed = Eigen::Vector2d(2.0, 2.0);
  lim.max_accel = Eigen::Vector2d(6.0, 6.0);
  const auto kin = make_two_link_arm(0.6, 0.5, lim);

  InteractionRun run;
  run.name = direction;
  arm_control::InteractionParams& p = run.params;
  p.scope_radius_m = 1.0;  // within the 1.1 m reach
  p.scope_min_radius_m = 0.2;
  p.scope_band_m = 0.03;
  p.setpoint_min_radius_m = 0.15;
  p.d_stop_m = 0.05;
  p.stop_band_m = 0.02;
  p.grasp_dwell_s = 3.0;
  p.cooldown_s = 1000;  // one grasp per pass, as in the figures
  p.lead_s = 0.0;
  p.max_speed_mps = 0.6;
  p.max_accel_mps2 = 1.5;
  p.hover_height_m = 0;
  p.grasp_height_m = 0;
  p.grasp_point_z_m = 0;
  arm_control::InteractionController ctl(p, *kin, Eigen::Isometry3d::Identity());

  const Utime t0 = 1700000000000000, period = 8000;            // 125 Hz
  const Eigen::VectorXd q0 = Eigen::Vector2d(-M_PI / 2, 0.3);  // resting pointing down the -y axis
  arm::JointArm arm(*kin, arm::JointArmParams{}, q0, t0);
  const bool vertical = direction == "vertical";
  Eigen::Vector2d point = vertical ? Eigen::Vector2d(0.7, -1.5) : Eigen::Vector2d(-1.5, 0.5);
  const Eigen::Vector2d heading = vertical ? Eigen::Vector2d(0, 1) : Eigen::Vector2d(1, 0);
  double speed = 0.1;
  bool stop = false;
  for (Utime t = t0; t <= t0 + from_seconds(34); t += period) {
    const double dt = to_seconds(period);
    // the point brakes at 0.2 m/s^2 when told to stop, and drives on at 0.1 m/s
    speed = stop ? std::max(0.0, speed - 0.2 * dt) : std::min(0.1, speed + 0.2 * dt);
    point += heading * speed * dt;
    arm.advance_to(t);
    const Eigen::Vector3d ee = arm.T_B_E().translation();
    arm_control::RobotInput r{t, true, Eigen::Vector3d(point.x(), point.y(), 0),
                              Eigen::Vector3d(heading.x() * speed, heading.y() * speed, 0)};
    ctl.on_robot(r);
    ctl.on_arm(arm_control::ArmInput{t, arm.q(), ee});
    const arm_control::ControlOutput o = ctl.tick(t);
    if (o.has_command) arm.command(t, o.q_command);
    stop = o.mobile_stop;
    run.samples.push_back({to_seconds(t - t0), point, ee.head<2>(), o.mode, o.d_rel, o.mobile_stop});
  }
  return run;
}

void write_csv(const InteractionRun& r, const std::string& path) {
  std::ofstream f(path);
  if (!f) throw std::runtime_error("cannot write " + path);
  f << "t_s,point_x,point_y,ee_x,ee_y,mode,d_rel,stop\n";
  for (const auto& s : r.samples)
    f << s.t_s << "," << s.point.x() << "," << s.point.y() << "," << s.ee.x() << "," << s.ee.y() << ","
      << static_cast<int>(s.mode) << "," << s.d_rel << "," << (s.stop ? 1 : 0) << "\n";
}

}  // namespace tandem
