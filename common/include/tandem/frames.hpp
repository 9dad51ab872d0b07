#pragma once
// Frames and transforms. T_a_b maps a point from frame b into frame a: p_a = T_a_b * p_b.
// Quaternions on the wire are w,x,y,z.
#include <Eigen/Geometry>
#include <array>
#include <vector>

namespace tandem {

inline Eigen::Quaterniond quat_from_wxyz(const double q[4]) {
  return Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized();
}
inline void quat_to_wxyz(const Eigen::Quaterniond& q, double out[4]) {
  out[0] = q.w();
  out[1] = q.x();
  out[2] = q.y();
  out[3] = q.z();
}
inline Eigen::Quaterniond quat_from_yaw(double yaw) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()));
}
// Heading about U's z axis of the body x axis.
inline double yaw_of(const Eigen::Quaterniond& q) {
  const Eigen::Vector3d x = q * Eigen::Vector3d::UnitX();
  return std::atan2(x.y(), x.x());
}
inline double wrap_angle(double a) {
  while (a > M_PI) a -= 2 * M_PI;
  while (a < -M_PI) a += 2 * M_PI;
  return a;
}
inline Eigen::Vector3d vec3(const double v[3]) { return Eigen::Vector3d(v[0], v[1], v[2]); }
inline void to_array(const Eigen::Vector3d& v, double out[3]) {
  out[0] = v.x();
  out[1] = v.y();
  out[2] = v.z();
}

// Isometry from a translation [x,y,z] (m) and a quaternion [w,x,y,z].
inline Eigen::Isometry3d make_isometry(const Eigen::Vector3d& t, const Eigen::Quaterniond& q) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = q.normalized().toRotationMatrix();
  T.translation() = t;
  return T;
}

}  // namespace tandem
