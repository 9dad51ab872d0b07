#pragma once
// A plain textbook Kalman filter for the same inputs, written for the tests as the baseline the
// EKF must beat: state [x, y, vx, vy], the IMU acceleration (bias removed, rotated to U) as the
// control input, accelerometer bias and sigma_a from the stationary start (told where it ends),
// R from the stationary fixes, a chi^2 gate, fixes applied at their measurement time by
// re-running the stored inputs, a repeated position dropped, and a re-start at the newest fix
// after a run of rejections (without one, a kidnap locks any gated filter out for good).
#include "ekf/filter.hpp"

#include <deque>
#include <vector>

namespace tandem::ekf_family {

struct ReferenceParams {
  double gravity = 9.80665;
  double sigma_a_min = 0.03;       // m/s^2, floor of the calibrated process noise
  double r_sigma_min = 0.002;      // m, floor of the calibrated R
  double r_sigma_default = 0.007;  // m, with fewer than 5 stationary fixes
  double chi2 = 13.82;             // 2 dof, p = 0.999
  int restart_after = 5;           // consecutive rejections
  double history_s = 1.0;
};

class ReferenceKf {
 public:
  using Vec4 = Eigen::Matrix<double, 4, 1>;
  using Mat4 = Eigen::Matrix<double, 4, 4>;

  ReferenceKf(const ReferenceParams& p, Utime motion_start) : p_(p), motion_start_(motion_start) {}
  void on_imu(const ekf::ImuSample& s);
  void on_fix(const ekf::Fix& f);
  bool running() const { return running_; }
  const Vec4& state() const { return x_; }
  const Mat4& covariance() const { return P_; }

 private:
  struct Step {
    Utime t;
    Eigen::Vector2d a;  // input over (previous step, t]
    Vec4 x;
    Mat4 P;
  };
  void start();
  void restart(const Eigen::Vector2d& z);
  void predict(Vec4& x, Mat4& P, double dt, const Eigen::Vector2d& a) const;
  bool update(Vec4& x, Mat4& P, const Eigen::Vector2d& z) const;  // false: gated out

  ReferenceParams p_;
  Utime motion_start_;
  bool running_ = false;
  Utime t_ = 0;
  Vec4 x_ = Vec4::Zero();
  Mat4 P_ = Mat4::Identity();
  Eigen::Vector3d bias_ = Eigen::Vector3d::Zero();
  double q_ = 0.03 * 0.03;
  Eigen::Matrix2d R_ = Eigen::Matrix2d::Identity() * 0.007 * 0.007;
  std::vector<Eigen::Vector3d> still_f_;  // specific force minus gravity, body, while stationary
  std::vector<Eigen::Vector2d> still_z_;
  std::deque<Step> steps_;
  std::deque<ekf::Fix> applied_;
  std::optional<Eigen::Vector2d> last_z_;
  int rejections_ = 0;
};

}  // namespace tandem::ekf_family
