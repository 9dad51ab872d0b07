#include "imu_model.hpp"

#include <tandem/frames.hpp>

namespace tandem::imu {

std::optional<imu_t> ImuModel::on_ground_truth(const pose_t& gt) {
  if (!started_) {
    started_ = true;
    start_ = next_due_ = gt.utime;
  }
  // half a GROUND_TRUTH period of slack so equal rates never skip a sample to jitter
  const Utime period = from_seconds(1.0 / p_.rate_hz);
  if (gt.utime + period / 2 < next_due_) return std::nullopt;
  next_due_ = std::max(next_due_ + period, gt.utime + period / 2);

  const Eigen::Quaterniond q_U_M = quat_from_wxyz(gt.orientation);
  // The acceleration over the sample's period: the change of the true velocity since the last
  // sample, which is what integrating the samples must give (a real IMU's output is its filtered
  // mean over the period too). The ground truth's own acceleration only for the first sample,
  // and after a gap (no mean across a stream that stopped).
  const Eigen::Vector3d v_U = vec3(gt.velocity);
  Eigen::Vector3d a_U = vec3(gt.acceleration);
  if (have_last_ && gt.utime > last_utime_ && gt.utime - last_utime_ <= 3 * period)
    a_U = (v_U - last_velocity_) / to_seconds(gt.utime - last_utime_);
  have_last_ = true;
  last_utime_ = gt.utime;
  last_velocity_ = v_U;
  const Eigen::Vector3d f_U = a_U + Eigen::Vector3d(0, 0, p_.gravity);  // specific force
  const Eigen::Vector3d f_M = q_U_M.conjugate() * f_U;
  const Eigen::Vector3d w_M = vec3(gt.angular_velocity);

  imu_t m{};
  m.utime = gt.utime;
  for (int i = 0; i < 3; ++i) {
    m.linear_accel[i] = f_M[i] + p_.accel_bias[i] + rng_.normal(p_.accel_noise_sigma);
    m.angular_velocity[i] = w_M[i] + p_.gyro_bias[i] + rng_.normal(p_.gyro_noise_sigma);
  }
  const double t = to_seconds(gt.utime - start_);
  const double yaw_error = p_.yaw_offset + p_.yaw_drift_rate * t + rng_.normal(p_.yaw_noise_sigma);
  quat_to_wxyz(quat_from_yaw(yaw_error) * q_U_M, m.orientation);
  m.has_orientation = true;
  m.seq = seq_++;
  return m;
}

}  // namespace tandem::imu
