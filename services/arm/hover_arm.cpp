#include "hover_arm.hpp"

#include <algorithm>
#include <cmath>

namespace tandem::arm {

HoverArm::HoverArm(const HoverParams& p)
    : p_(p), R_U_E_(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX())), x_(p.home) {}

Eigen::Vector3d HoverArm::hover_target(const Eigen::Vector3d& robot) const {
  // camera centre above the marker: p_C = p_E + R_U_E * t_E_C
  const Eigen::Vector3d camera = robot + Eigen::Vector3d(0, 0, p_.marker_height_m + p_.height_m);
  return camera - R_U_E_ * p_.T_E_C.translation();
}

void HoverArm::on_robot(Utime t, const Eigen::Vector3d& position, const Eigen::Vector3d& velocity) {
  target_ = Target{t, position, velocity};
}

Eigen::Isometry3d HoverArm::step(Utime t) {
  const double dt = t_ ? std::clamp(to_seconds(t - t_), 0.0, 0.1) : 0.0;
  t_ = t;
  Eigen::Vector3d v_cmd = Eigen::Vector3d::Zero();
  if (target_ && to_seconds(t - target_->t) <= p_.target_timeout_s) {
    const double ahead = to_seconds(t - target_->t) + p_.lead_s;
    const Eigen::Vector3d goal = hover_target(target_->p + target_->v * ahead);
    v_cmd = p_.gain * (goal - x_) + target_->v;
    if (v_cmd.norm() > p_.max_speed_mps) v_cmd *= p_.max_speed_mps / v_cmd.norm();
  }
  Eigen::Vector3d dv = v_cmd - v_;
  const double dv_max = p_.max_accel_mps2 * dt;
  if (dv.norm() > dv_max) dv *= dv_max / dv.norm();
  v_ += dv;
  x_ += v_ * dt;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = R_U_E_.toRotationMatrix();
  T.translation() = x_;
  return T;
}

}  // namespace tandem::arm
