#include "filter.hpp"

#include <tandem/frames.hpp>

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>

namespace tandem::ekf {
namespace {

double median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

}  // namespace

Eigen::Vector2d robust_centre(const std::vector<Fix>& fixes) {
  std::vector<double> xs, ys;
  for (const auto& f : fixes) {
    xs.push_back(f.z.x());
    ys.push_back(f.z.y());
  }
  return Eigen::Vector2d(median(xs), median(ys));
}

Eigen::Vector2d robust_sigma(const std::vector<Fix>& fixes) {
  const Eigen::Vector2d c = robust_centre(fixes);
  std::vector<double> dx, dy;
  for (const auto& f : fixes) {
    dx.push_back(std::fabs(f.z.x() - c.x()));
    dy.push_back(std::fabs(f.z.y() - c.y()));
  }
  return 1.4826 * Eigen::Vector2d(median(dx), median(dy));
}

EkfFilter::EkfFilter(const EkfParams& p) : p_(p), reacq_(p.gate) {
  R_ = Eigen::Matrix2d::Identity() * p_.r_sigma * p_.r_sigma;
  P_.setZero();
  P_.topLeftCorner<2, 2>() = Eigen::Matrix2d::Identity() * 1.0;
  P_.bottomRightCorner<2, 2>() = Eigen::Matrix2d::Identity() * p_.initial_velocity_sigma * p_.initial_velocity_sigma;
}

Phase EkfFilter::phase() const {
  if (!calibrated_ || !have_position_) return Phase::Calibrating;
  if (!last_accepted_ || to_seconds(t_ - last_accepted_->utime) > p_.fix_timeout_s) return Phase::DeadReckoning;
  return Phase::Running;
}

Eigen::Quaterniond EkfFilter::orientation_of(const ImuSample& s, double dt) {
  if (s.orientation) return quat_from_yaw(-p_.yaw_offset) * (*s.orientation);
  // no orientation from the IMU: integrate the bias-corrected gyro about z
  if (calibrated_) yaw_ = wrap_angle(yaw_ + (s.gyro_body.z() - gyro_bias_.z()) * dt);
  return quat_from_yaw(yaw_ - p_.yaw_offset);
}

Eigen::Vector2d EkfFilter::control(const ImuSample& s, const Eigen::Quaterniond& q) const {
  const Eigen::Vector3d a_U = q * (s.accel_body - bias_) - Eigen::Vector3d(0, 0, p_.gravity);
  return a_U.head<2>();
}

void EkfFilter::predict(Vec4& x, Mat4& P, double dt, const Eigen::Vector2d& a) const {
  // eq. 10 (constant acceleration over dt) and eq. 14 with Q = G diag(sigma_a^2) G'
  const double h = 0.5 * dt * dt;
  x[0] += x[2] * dt + h * a.x();
  x[1] += x[3] * dt + h * a.y();
  x[2] += a.x() * dt;
  x[3] += a.y() * dt;
  Mat4 F = Mat4::Identity();
  F(0, 2) = dt;
  F(1, 3) = dt;
  Eigen::Matrix<double, 4, 2> G;
  G << h, 0, 0, h, dt, 0, 0, dt;
  P = F * P * F.transpose() + G * Q_ * G.transpose();
}

void EkfFilter::correct(Vec4& x, Mat4& P, const Eigen::Vector2d& z) const {
  // eq. 19-23 with H = [I 0]; Joseph form keeps P symmetric positive definite
  const Eigen::Matrix2d S = P.topLeftCorner<2, 2>() + R_;
  const Eigen::Matrix<double, 4, 2> K = P.leftCols<2>() * S.inverse();
  x += K * (z - x.head<2>());
  Mat4 IKH = Mat4::Identity();
  IKH.leftCols<2>() -= K;
  P = IKH * P * IKH.transpose() + K * R_ * K.transpose();
}

bool EkfFilter::gate(const Vec4& x, const Mat4& P, const Fix& f) const {
  if (p_.gate.kind == GateKind::Paper) return paper_gate_accepts(p_.gate, last_accepted_, f.utime, f.z, x.tail<2>());
  const Eigen::Vector2d y = f.z - x.head<2>();
  const Eigen::Matrix2d S = P.topLeftCorner<2, 2>() + R_;
  return mahalanobis2(y, S) <= p_.gate.chi2_threshold;
}

void EkfFilter::calibrate(const ImuSample& s, const Eigen::Vector3d& f_minus_g, const Eigen::Quaterniond& q) {
  if (n_ == 0) calib_start_ = s.utime;
  ++n_;
  sum_f_ += f_minus_g;
  sum_f2_ += f_minus_g.cwiseProduct(f_minus_g);
  sum_g_ += s.gyro_body;
  if (n_ < p_.calibration_samples) {
    if (to_seconds(s.utime - calib_start_) > p_.calibration_timeout_s) finish_calibration(true);
    return;
  }
  const Eigen::Vector3d mean = sum_f_ / n_;
  const Eigen::Vector3d var = (sum_f2_ / n_ - mean.cwiseProduct(mean)).cwiseMax(0.0);
  const bool fixes_moving = calib_fixes_.size() >= 3 && robust_sigma(calib_fixes_).maxCoeff() > p_.stationary_fix_sigma_max;
  if (var.cwiseSqrt().maxCoeff() > p_.stationary_accel_std_max || fixes_moving) {
    // the robot moved during the window: not a bias measurement, start again
    ++c_.calibration_restarts;
    n_ = 0;
    sum_f_.setZero();
    sum_f2_.setZero();
    sum_g_.setZero();
    calib_fixes_.clear();
    return;
  }
  bias_ = mean;
  gyro_bias_ = sum_g_ / n_;
  calibrated_at_ = s.utime;
  sigma_a_ = var.head<2>().cwiseSqrt();
  finish_calibration(false);
}

void EkfFilter::finish_calibration(bool fallback) {
  if (fallback) {
    bias_ = p_.fallback_bias;
    sigma_a_ = Eigen::Vector2d::Constant(p_.fallback_accel_sigma);
    c_.calibration_fallback = true;
  }
  set_process_noise();
  calibrated_ = true;
  if (!calib_fixes_.empty()) {
    // median and MAD, not mean and variance: an outlier among the few calibration fixes must not
    // inflate R (which would open the Mahalanobis gate) or move the start
    const Eigen::Vector2d mean = robust_centre(calib_fixes_);
    if (p_.r_from_calibration && !fallback && static_cast<int>(calib_fixes_.size()) >= p_.min_calibration_fixes) {
      const Eigen::Vector2d sigma = robust_sigma(calib_fixes_).cwiseMax(p_.r_sigma_min);
      R_ = sigma.cwiseProduct(sigma).asDiagonal();
    }
    x_ << mean.x(), mean.y(), 0, 0;
    P_.setZero();
    P_.topLeftCorner<2, 2>() = R_;
    P_.bottomRightCorner<2, 2>() = Eigen::Matrix2d::Identity() * p_.initial_velocity_sigma * p_.initial_velocity_sigma;
    have_position_ = true;
    last_accepted_ = LastAccepted{calib_fixes_.back().utime, calib_fixes_.back().z};
  }
  calib_fixes_.clear();
}

void EkfFilter::set_process_noise() {
  // eq. 7 with a floor: the calibrated sensor noise alone leaves out model error
  const Eigen::Vector2d s = (p_.q_scale * sigma_a_).cwiseMax(p_.q_sigma_min);
  Q_ = s.cwiseProduct(s).asDiagonal();
}

std::optional<Calibration> EkfFilter::calibration() const {
  if (!calibrated_ || c_.calibration_fallback) return std::nullopt;
  Calibration c;
  c.utime = calibrated_at_;
  c.accel_bias = bias_;
  c.gyro_bias = gyro_bias_;
  c.accel_sigma = sigma_a_;
  c.fix_sigma = R_.diagonal().cwiseSqrt();
  return c;
}

void EkfFilter::preset_calibration(const Calibration& c) {
  bias_ = c.accel_bias;
  gyro_bias_ = c.gyro_bias;
  sigma_a_ = c.accel_sigma;
  R_ = c.fix_sigma.cwiseProduct(c.fix_sigma).asDiagonal();
  set_process_noise();
  calibrated_ = true;
  calibrated_at_ = c.utime;
  ++c_.calibrations_restored;
}

bool EkfFilter::on_imu(const ImuSample& s) {
  if (have_time_ && s.utime <= t_) return false;
  double dt = have_time_ ? to_seconds(s.utime - t_) : 0.0;
  const bool was_running = calibrated_ && have_position_;
  const Eigen::Quaterniond q = orientation_of(s, dt);
  t_ = s.utime;
  have_time_ = true;
  if (!calibrated_) {
    const Eigen::Vector3d g_body = q.conjugate() * Eigen::Vector3d(0, 0, p_.gravity);
    calibrate(s, s.accel_body - g_body, q);
    return true;
  }
  if (!was_running) return true;  // calibrated, waiting for a first fix
  Eigen::Vector2d a = control(s, q);
  if (dt > p_.max_imu_gap_s) {
    ++c_.imu_gaps;
    a.setZero();
  }
  predict(x_, P_, dt, a);
  if (!p_.latency_compensation) return true;
  history_.push_back(Entry{s.utime, a, x_, P_});
  const Utime horizon = s.utime - from_seconds(p_.history_s);
  while (!history_.empty() && history_.front().utime < horizon) history_.pop_front();
  while (!applied_.empty() && applied_.front().utime < horizon) applied_.pop_front();
  return true;
}

void EkfFilter::accept(const Fix& f) {
  ++c_.accepted;
  reacq_.clear();
  last_accepted_ = LastAccepted{f.utime, f.z};
}

FixVerdict EkfFilter::rejected(const Fix& f) {
  if (reacq_.add_rejected(f.utime, f.z)) {
    // a consistent run of "outliers" is the truth (kidnap, long blackout): reset to it
    const Eigen::Vector2d v = reacq_.run_velocity();
    const Eigen::Vector2d p = f.z + v * std::max(0.0, to_seconds(t_ - f.utime));
    x_ << p.x(), p.y(), v.x(), v.y();
    P_.setZero();
    P_.topLeftCorner<2, 2>() = 2 * R_;
    P_.bottomRightCorner<2, 2>() = Eigen::Matrix2d::Identity() * p_.initial_velocity_sigma * p_.initial_velocity_sigma;
    history_.clear();
    applied_.clear();
    ++c_.reacquisitions;
    reacq_.clear();
    last_accepted_ = LastAccepted{f.utime, f.z};
    return FixVerdict::Reacquired;
  }
  ++c_.rejected_outlier;
  return FixVerdict::RejectedOutlier;
}

FixVerdict EkfFilter::apply_now(const Fix& f) {
  if (!gate(x_, P_, f)) return rejected(f);
  correct(x_, P_, f.z);
  if (!history_.empty()) {
    history_.back().x = x_;
    history_.back().P = P_;
  }
  applied_.push_back(f);
  accept(f);
  return FixVerdict::Accepted;
}

FixVerdict EkfFilter::apply_late(const Fix& f) {
  // last history entry at or before the fix
  auto it = std::upper_bound(history_.begin(), history_.end(), f.utime,
                             [](Utime t, const Entry& e) { return t < e.utime; });
  const size_t k = static_cast<size_t>(std::distance(history_.begin(), it)) - 1;
  Vec4 x = history_[k].x;
  Mat4 P = history_[k].P;
  Utime t = history_[k].utime;
  const Eigen::Vector2d a_next = k + 1 < history_.size() ? history_[k + 1].a : history_[k].a;
  predict(x, P, to_seconds(f.utime - t), a_next);
  if (!gate(x, P, f)) return rejected(f);
  correct(x, P, f.z);
  t = f.utime;
  // fixes accepted earlier whose time lies after this one are applied again in order
  std::vector<Fix> later;
  for (const auto& g : applied_)
    if (g.utime > f.utime) later.push_back(g);
  size_t li = 0;
  for (size_t j = k + 1; j < history_.size(); ++j) {
    Entry& e = history_[j];
    while (li < later.size() && later[li].utime <= e.utime) {
      predict(x, P, to_seconds(later[li].utime - t), e.a);
      t = later[li].utime;
      correct(x, P, later[li].z);
      ++li;
    }
    predict(x, P, to_seconds(e.utime - t), e.a);
    t = e.utime;
    e.x = x;
    e.P = P;
  }
  x_ = x;
  P_ = P;
  auto pos = std::upper_bound(applied_.begin(), applied_.end(), f.utime,
                              [](Utime u, const Fix& g) { return u < g.utime; });
  applied_.insert(pos, f);
  accept(f);
  return FixVerdict::Accepted;
}

FixVerdict EkfFilter::on_fix(const Fix& f) {
  // a repeated reading (eq. 16-17's "difference equals 0"): same stamp or same coordinates
  if (last_received_ && (f.utime == last_received_->utime || f.z == last_received_->z)) {
    ++c_.rejected_stale;
    return FixVerdict::RejectedStale;
  }
  last_received_ = f;
  if (!calibrated_) {
    calib_fixes_.push_back(f);
    return FixVerdict::Calibrating;
  }
  if (!have_position_) {
    x_ << f.z.x(), f.z.y(), 0, 0;
    P_.setZero();
    P_.topLeftCorner<2, 2>() = R_;
    P_.bottomRightCorner<2, 2>() = Eigen::Matrix2d::Identity() * p_.initial_velocity_sigma * p_.initial_velocity_sigma;
    have_position_ = true;
    accept(f);
    return FixVerdict::Initialised;
  }
  if (p_.latency_compensation && f.utime < t_ && !history_.empty()) {
    if (f.utime < history_.front().utime) {
      ++c_.rejected_late;
      return FixVerdict::RejectedLate;
    }
    return apply_late(f);
  }
  return apply_now(f);
}

}  // namespace tandem::ekf
