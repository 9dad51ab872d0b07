#pragma once
// Simulated 6-axis IMU with an orientation output (eq. 9): a_meas = a_true + b_a + noise, in the
// body frame, gravity included on z; gyro with bias and noise; orientation = truth with a slow
// yaw drift and white noise. Pure and seeded.
#include <tandem/imu_t.hpp>
#include <tandem/pose_t.hpp>
#include <tandem/rng.hpp>
#include <tandem/time.hpp>

#include <Eigen/Core>

#include <array>
#include <optional>

namespace tandem::imu {

struct ImuModelParams {
  double rate_hz = 200;
  std::array<double, 3> accel_bias{0.05, -0.03, 0.08};  // m/s^2, body
  double accel_noise_sigma = 0.02;                      // m/s^2 per sample
  std::array<double, 3> gyro_bias{0.0, 0.0, 0.002};     // rad/s, body
  double gyro_noise_sigma = 0.002;                      // rad/s per sample
  double yaw_drift_rate = 0.0005;                       // rad/s
  double yaw_noise_sigma = 0.002;                       // rad per sample
  double yaw_offset = 0.0;                              // rad, IMU yaw reference minus U's
  double gravity = 9.80665;                             // m/s^2
  uint64_t seed = 1;
};

class ImuModel {
 public:
  explicit ImuModel(const ImuModelParams& p) : p_(p), rng_(p.seed) {}
  // Returns a sample when one is due at the ground truth's time (decimated to rate_hz).
  std::optional<imu_t> on_ground_truth(const pose_t& gt);

 private:
  ImuModelParams p_;
  Rng rng_;
  Utime start_ = 0, next_due_ = 0;
  bool started_ = false;
  // the last sample's time and true velocity (U), for the mean acceleration over the next period
  bool have_last_ = false;
  Utime last_utime_ = 0;
  Eigen::Vector3d last_velocity_ = Eigen::Vector3d::Zero();
  int32_t seq_ = 0;
};

}  // namespace tandem::imu
