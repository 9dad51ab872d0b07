#include "reference_kf.hpp"

#include <Eigen/Dense>
#include <Eigen/Geometry>

#include <algorithm>

namespace tandem::ekf_family {

void ReferenceKf::start() {
  if (!still_f_.empty()) {
    Eigen::Vector3d mean = Eigen::Vector3d::Zero(), sq = Eigen::Vector3d::Zero();
    for (const auto& f : still_f_) mean += f;
    mean /= static_cast<double>(still_f_.size());
    for (const auto& f : still_f_) sq += (f - mean).cwiseAbs2();
    bias_ = mean;
    const double var = std::max(sq.x(), sq.y()) / static_cast<double>(still_f_.size());
    q_ = std::max(var, p_.sigma_a_min * p_.sigma_a_min);
  }
  Eigen::Vector2d z0 = last_z_.value_or(Eigen::Vector2d::Zero());
  if (still_z_.size() >= 5) {
    Eigen::Vector2d mean = Eigen::Vector2d::Zero(), sq = Eigen::Vector2d::Zero();
    for (const auto& z : still_z_) mean += z;
    mean /= static_cast<double>(still_z_.size());
    for (const auto& z : still_z_) sq += (z - mean).cwiseAbs2();
    const Eigen::Vector2d var =
        (sq / static_cast<double>(still_z_.size() - 1)).cwiseMax(p_.r_sigma_min * p_.r_sigma_min);
    R_ = var.asDiagonal();
    z0 = mean;
  } else {
    R_ = Eigen::Matrix2d::Identity() * p_.r_sigma_default * p_.r_sigma_default;
  }
  x_ << z0.x(), z0.y(), 0, 0;
  P_.setZero();
  P_.topLeftCorner<2, 2>() = R_;
  P_.bottomRightCorner<2, 2>() = Eigen::Matrix2d::Identity() * 0.05 * 0.05;
  running_ = last_z_.has_value();
}

void ReferenceKf::predict(Vec4& x, Mat4& P, double dt, const Eigen::Vector2d& a) const {
  Mat4 F = Mat4::Identity();
  F(0, 2) = F(1, 3) = dt;
  Eigen::Matrix<double, 4, 2> G;
  G << 0.5 * dt * dt, 0, 0, 0.5 * dt * dt, dt, 0, 0, dt;
  x = F * x + G * a;
  P = F * P * F.transpose() + q_ * G * G.transpose();
}

bool ReferenceKf::update(Vec4& x, Mat4& P, const Eigen::Vector2d& z) const {
  Eigen::Matrix<double, 2, 4> H = Eigen::Matrix<double, 2, 4>::Zero();
  H(0, 0) = H(1, 1) = 1;
  const Eigen::Vector2d y = z - H * x;
  const Eigen::Matrix2d S = H * P * H.transpose() + R_;
  if (y.dot(S.inverse() * y) > p_.chi2) return false;
  const Eigen::Matrix<double, 4, 2> K = P * H.transpose() * S.inverse();
  x += K * y;
  P = (Mat4::Identity() - K * H) * P;
  P = 0.5 * (P + P.transpose());
  return true;
}

void ReferenceKf::on_imu(const ekf::ImuSample& s) {
  const Eigen::Quaterniond q = s.orientation.value_or(Eigen::Quaterniond::Identity());
  const Eigen::Vector3d g(0, 0, p_.gravity);
  const double dt = t_ ? to_seconds(s.utime - t_) : 0.0;
  t_ = s.utime;
  if (!running_) {
    if (s.utime < motion_start_) {
      still_f_.push_back(s.accel_body - q.conjugate() * g);
      return;
    }
    start();
    if (!running_) return;
  }
  const Eigen::Vector2d a = (q * (s.accel_body - bias_) - g).head<2>();
  predict(x_, P_, dt, a);
  steps_.push_back({s.utime, a, x_, P_});
  while (!steps_.empty() && steps_.front().t < s.utime - from_seconds(p_.history_s)) steps_.pop_front();
  while (!applied_.empty() && applied_.front().utime < s.utime - from_seconds(p_.history_s)) applied_.pop_front();
}

void ReferenceKf::restart(const Eigen::Vector2d& z) {
  x_ << z.x(), z.y(), 0, 0;
  P_.setZero();
  P_.topLeftCorner<2, 2>() = 4 * R_;
  P_.bottomRightCorner<2, 2>() = Eigen::Matrix2d::Identity() * 0.1 * 0.1;
  steps_.clear();
  applied_.clear();
  rejections_ = 0;
}

void ReferenceKf::on_fix(const ekf::Fix& f) {
  if (last_z_ && *last_z_ == f.z) return;  // the same reading again
  last_z_ = f.z;
  if (!running_) {
    if (f.utime < motion_start_) still_z_.push_back(f.z);
    return;
  }
  // go back to the stored step at or before the fix, apply it and run the inputs forward again
  // with the fixes applied since
  if (steps_.empty() || f.utime >= steps_.back().t) {  // not late: applied at the newest input
    if (update(x_, P_, f.z)) {
      rejections_ = 0;
      if (!steps_.empty()) {
        steps_.back().x = x_;
        steps_.back().P = P_;
      }
      applied_.push_back(f);
    } else if (++rejections_ >= p_.restart_after) {
      restart(f.z);
    }
    return;
  }
  size_t k = steps_.size();
  while (k > 0 && steps_[k - 1].t > f.utime) --k;
  if (k == 0) return;  // older than the history
  Vec4 x = steps_[k - 1].x;
  Mat4 P = steps_[k - 1].P;
  Utime t = steps_[k - 1].t;
  const Eigen::Vector2d a = k < steps_.size() ? steps_[k].a : steps_[k - 1].a;
  predict(x, P, to_seconds(f.utime - t), a);
  t = f.utime;
  if (!update(x, P, f.z)) {
    if (++rejections_ >= p_.restart_after) restart(f.z);
    return;
  }
  rejections_ = 0;
  std::vector<ekf::Fix> later;
  for (const auto& g : applied_)
    if (g.utime > f.utime) later.push_back(g);
  size_t li = 0;
  for (size_t j = k; j < steps_.size(); ++j) {
    while (li < later.size() && later[li].utime <= steps_[j].t) {
      predict(x, P, to_seconds(later[li].utime - t), steps_[j].a);
      t = later[li].utime;
      update(x, P, later[li].z);
      ++li;
    }
    predict(x, P, to_seconds(steps_[j].t - t), steps_[j].a);
    t = steps_[j].t;
    steps_[j].x = x;
    steps_[j].P = P;
  }
  x_ = x;
  P_ = P;
  applied_.insert(std::upper_bound(applied_.begin(), applied_.end(), f.utime,
                                   [](Utime u, const ekf::Fix& g) { return u < g.utime; }),
                  f);
}

}  // namespace tandem::ekf_family
