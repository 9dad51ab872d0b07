#include "world.hpp"

#include <tandem/frames.hpp>

#include <algorithm>
#include <cmath>

namespace tandem::sim {

DiffDriveWorld::DiffDriveWorld(WorldParams p, Utime start) : p_(std::move(p)), start_(start), t_(start) {
  std::sort(p_.kidnaps.begin(), p_.kidnaps.end(), [](const Kidnap& a, const Kidnap& b) { return a.time_s < b.time_s; });
}

double DiffDriveWorld::target_speed() const {
  if (stop_) return 0;
  if (to_seconds(t_ - start_) < p_.start_delay_s) return 0;
  if (p_.loop) return p_.speed_mps;
  double remaining = std::max(0.0, p_.path.length() - s_);
  // brake so that the robot comes to rest exactly at the end of the path
  return std::min(p_.speed_mps, std::sqrt(2 * p_.accel_mps2 * remaining));
}

void DiffDriveWorld::step(double dt) {
  double target = target_speed();
  double dv = std::clamp(target - speed_, -p_.accel_mps2 * dt, p_.accel_mps2 * dt);
  double v0 = speed_;
  speed_ += dv;
  if (!p_.loop && s_ >= p_.path.length()) speed_ = 0;
  accel_ = dt > 0 ? (speed_ - v0) / dt : 0;
  double ds = 0.5 * (v0 + speed_) * dt;
  double curvature = p_.path.at(s_ + 0.5 * ds).curvature;
  s_ += ds;
  if (p_.loop && s_ >= p_.path.length()) s_ -= p_.path.length();
  if (!p_.loop) s_ = std::min(s_, p_.path.length());
  // wheel rotation from the true geometry
  double dtheta = ds * curvature;
  wheel_angle_left_ += (ds - dtheta * p_.wheels.track_m / 2) / p_.wheels.radius_left_m;
  wheel_angle_right_ += (ds + dtheta * p_.wheels.track_m / 2) / p_.wheels.radius_right_m;
}

void DiffDriveWorld::advance_to(Utime t) {
  constexpr Utime kMaxStep = 1000;  // 1 ms integration step
  while (t_ < t) {
    Utime h = std::min(kMaxStep, t - t_);
    step(to_seconds(h));
    t_ += h;
    while (next_kidnap_ < p_.kidnaps.size() && to_seconds(t_ - start_) >= p_.kidnaps[next_kidnap_].time_s) {
      offset_x_ += p_.kidnaps[next_kidnap_].dx;
      offset_y_ += p_.kidnaps[next_kidnap_].dy;
      ++next_kidnap_;
    }
  }
}

pose_t DiffDriveWorld::ground_truth() {
  // The last integration step alone may be a sliver (a timer between two 1 ms steps, live) in
  // which the path's end stops the robot: 7 mm/s in 0.18 ms read as -40 m/s^2, which an IMU
  // sample then held for its whole 5 ms (a velocity change of 0.2 m/s where there was 7 mm/s).
  if (!have_truth_)
    truth_accel_ = accel_;
  else if (t_ > truth_t_)
    truth_accel_ = (speed_ - truth_speed_) / to_seconds(t_ - truth_t_);
  have_truth_ = true;
  truth_t_ = t_;
  truth_speed_ = speed_;
  PathPose pp = p_.path.at(s_);
  pose_t m{};
  m.utime = t_;
  m.position[0] = pp.x + offset_x_;
  m.position[1] = pp.y + offset_y_;
  m.position[2] = p_.table_height_m;
  quat_to_wxyz(quat_from_yaw(pp.yaw), m.orientation);
  double c = std::cos(pp.yaw), s = std::sin(pp.yaw);
  m.velocity[0] = speed_ * c;
  m.velocity[1] = speed_ * s;
  m.velocity[2] = 0;
  double centripetal = speed_ * speed_ * pp.curvature;
  m.acceleration[0] = truth_accel_ * c - centripetal * s;
  m.acceleration[1] = truth_accel_ * s + centripetal * c;
  m.acceleration[2] = 0;
  m.angular_velocity[0] = 0;
  m.angular_velocity[1] = 0;
  m.angular_velocity[2] = speed_ * pp.curvature;
  return m;
}

wheel_ticks_t DiffDriveWorld::ticks() {
  wheel_ticks_t m{};
  m.utime = t_;
  const double per_rad = p_.wheels.ticks_per_rev / (2 * M_PI);
  // int32 wrap-around is part of the encoder contract
  m.left = static_cast<int32_t>(static_cast<int64_t>(std::floor(wheel_angle_left_ * per_rad)));
  m.right = static_cast<int32_t>(static_cast<int64_t>(std::floor(wheel_angle_right_ * per_rad)));
  m.seq = tick_seq_++;
  return m;
}

}  // namespace tandem::sim
