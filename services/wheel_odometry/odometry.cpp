#include "odometry.hpp"

#include <tandem/frames.hpp>

#include <cmath>

namespace tandem::odometry {

void WheelOdometry::set_initial_pose(double x, double y, double yaw) {
  x_ = x;
  y_ = y;
  yaw_ = yaw;
  initialised_ = true;
}

std::optional<pose_t> WheelOdometry::on_ticks(const wheel_ticks_t& t) {
  if (!last_) {
    last_ = t;
    return std::nullopt;
  }
  const double dt = to_seconds(t.utime - last_->utime);
  if (dt <= 0) return std::nullopt;
  // unsigned difference: correct across int32 wrap-around
  const int32_t dl_ticks = static_cast<int32_t>(static_cast<uint32_t>(t.left) - static_cast<uint32_t>(last_->left));
  const int32_t dr_ticks = static_cast<int32_t>(static_cast<uint32_t>(t.right) - static_cast<uint32_t>(last_->right));
  const double per_tick = 2 * M_PI * p_.wheel_radius_m / p_.ticks_per_rev;
  const double dl = dl_ticks * per_tick, dr = dr_ticks * per_tick;
  last_ = t;
  if (std::fabs(dl) > p_.max_wheel_speed_mps * dt + per_tick ||
      std::fabs(dr) > p_.max_wheel_speed_mps * dt + per_tick) {
    ++rejected_;
    return std::nullopt;
  }
  const double ds = 0.5 * (dl + dr);
  const double dyaw = (dr - dl) / p_.track_m;
  const double mid = yaw_ + 0.5 * dyaw;
  x_ += ds * std::cos(mid);
  y_ += ds * std::sin(mid);
  yaw_ = wrap_angle(yaw_ + dyaw);

  pose_t m{};
  m.utime = t.utime;
  m.position[0] = x_;
  m.position[1] = y_;
  quat_to_wxyz(quat_from_yaw(yaw_), m.orientation);
  m.velocity[0] = ds / dt * std::cos(yaw_);
  m.velocity[1] = ds / dt * std::sin(yaw_);
  m.angular_velocity[2] = dyaw / dt;
  return m;
}

}  // namespace tandem::odometry
