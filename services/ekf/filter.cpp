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

void propagate_covariance(Eigen::Matrix<double, 7, 7>& P, double dt, double h, const Eigen::Matrix<double, 2, 3>& g) {
  // blocks p (0-1), v (2-3), e (4-6: bias, yaw error). F P first, row block by row block
  // (F leaves the e rows alone), then (F P) F' (F' leaves the e columns alone).
  const Eigen::Matrix<double, 2, 7> gPe = g * P.bottomRows<3>();  // g P_ep, g P_ev, g P_ee
  const Eigen::Matrix2d App = P.block<2, 2>(0, 0) + dt * P.block<2, 2>(2, 0) + h * gPe.leftCols<2>();
  const Eigen::Matrix2d Apv = P.block<2, 2>(0, 2) + dt * P.block<2, 2>(2, 2) + h * gPe.middleCols<2>(2);
  const Eigen::Matrix<double, 2, 3> Ape = P.block<2, 3>(0, 4) + dt * P.block<2, 3>(2, 4) + h * gPe.rightCols<3>();
  const Eigen::Matrix2d Avv = P.block<2, 2>(2, 2) + dt * gPe.middleCols<2>(2);
  const Eigen::Matrix<double, 2, 3> Ave = P.block<2, 3>(2, 4) + dt * gPe.rightCols<3>();
  const Eigen::Matrix2d Apeg = Ape * g.transpose(), Aveg = Ave * g.transpose();
  P.block<2, 2>(0, 0) = App + dt * Apv + h * Apeg;
  P.block<2, 2>(0, 2) = Apv + dt * Apeg;
  P.block<2, 2>(2, 0) = P.block<2, 2>(0, 2).transpose();
  P.block<2, 2>(2, 2) = Avv + dt * Aveg;
  P.block<2, 3>(0, 4) = Ape;
  P.block<2, 3>(2, 4) = Ave;
  P.block<3, 4>(4, 0) = P.block<4, 3>(0, 4).transpose();
}

EkfFilter::EkfFilter(const EkfParams& p) : p_(p), reacq_(p.gate), slip_(p.side_slip), starter_(p.track_start) {
  yaw_offset_q_ = quat_from_yaw(-p_.yaw_offset);
  R_ = R0_ = Eigen::Matrix2d::Identity() * p_.r_sigma * p_.r_sigma;
  bias_var0_ = p_.bias_sigma_fallback * p_.bias_sigma_fallback;
  P_.setZero();
  P_.topLeftCorner<2, 2>() = Eigen::Matrix2d::Identity() * 1.0;
  P_.block<2, 2>(2, 2) = Eigen::Matrix2d::Identity() * p_.initial_velocity_sigma * p_.initial_velocity_sigma;
}

Phase EkfFilter::phase() const {
  if (!calibrated_ || !have_position_ || confirmed_ < p_.confirm_fixes) return Phase::Calibrating;
  if (!last_accepted_ || to_seconds(t_ - last_accepted_->utime) > p_.fix_timeout_s) return Phase::DeadReckoning;
  return Phase::Running;
}

Eigen::Quaterniond EkfFilter::orientation_of(const ImuSample& s, double dt) {
  if (s.orientation) return yaw_offset_q_ * (*s.orientation);
  // no orientation from the IMU: integrate the bias-corrected gyro about z
  if (calibrated_) yaw_ = wrap_angle(yaw_ + (s.gyro_body.z() - gyro_bias_.z()) * dt);
  return quat_from_yaw(yaw_ - p_.yaw_offset);
}

Eigen::Vector2d EkfFilter::predict(VecN& x, MatN& P, double dt, const Eigen::Vector2d& c,
                                   const Eigen::Matrix2d& M) const {
  // eq. 10 (constant acceleration over dt) with a = Rz(dpsi) (c - M b), and eq. 14 with
  // Q = G diag(sigma_a^2) G' plus the random walks of bias and yaw error
  const double h = 0.5 * dt * dt;
  const auto [cs, sn] = yaw_error_rotation(x[6]);
  Eigen::Matrix2d Rz;
  Rz << cs, -sn, sn, cs;
  const Eigen::Vector2d a = Rz * (c - M * x.segment<2>(4));
  x[0] += x[2] * dt + h * a.x();
  x[1] += x[3] * dt + h * a.y();
  x[2] += a.x() * dt;
  x[3] += a.y() * dt;
  // F's rows 0-3, columns 4-6 are [h g; dt g]: a bias or yaw error acts as an acceleration
  Eigen::Matrix<double, 2, 3> g = Eigen::Matrix<double, 2, 3>::Zero();
  if (p_.estimate_bias) g.leftCols<2>() = -(Rz * M);
  if (p_.estimate_yaw) g.col(2) = Eigen::Vector2d(-a.y(), a.x());  // d a / d dpsi
  propagate_covariance(P, dt, h, g);
  P.block<2, 2>(0, 0) += h * h * Q_;
  P.block<2, 2>(0, 2) += h * dt * Q_;
  P.block<2, 2>(2, 0) += h * dt * Q_;
  P.block<2, 2>(2, 2) += dt * dt * Q_;
  if (p_.estimate_bias) P.block<2, 2>(4, 4).diagonal().array() += p_.bias_walk * p_.bias_walk * dt;
  if (p_.estimate_yaw) P(6, 6) += p_.yaw_walk * p_.yaw_walk * dt;
  return a;
}

void EkfFilter::correct(VecN& x, MatN& P, const Eigen::Vector2d& z) const {
  // eq. 19-23 with H = [I 0 0]; Joseph form keeps P symmetric positive definite
  const Eigen::Matrix2d S = P.topLeftCorner<2, 2>() + R_;
  const Eigen::Matrix<double, N, 2> K = P.leftCols<2>() * S.inverse();
  x += K * (z - x.head<2>());
  MatN IKH = MatN::Identity();
  IKH.leftCols<2>() -= K;
  P = IKH * P * IKH.transpose() + K * R_ * K.transpose();
}

void EkfFilter::correct_still(VecN& x, MatN& P) const {
  // H = [0 I 0] (the velocity), z = 0, R = zupt_sigma^2 I; Joseph form
  const Eigen::Matrix2d Rv = Eigen::Matrix2d::Identity() * p_.zupt_sigma * p_.zupt_sigma;
  const Eigen::Matrix2d S = P.block<2, 2>(2, 2) + Rv;
  const Eigen::Matrix<double, N, 2> K = P.middleCols<2>(2) * S.inverse();
  x -= K * x.segment<2>(2);
  MatN IKH = MatN::Identity();
  IKH.middleCols<2>(2) -= K;
  P = IKH * P * IKH.transpose() + K * Rv * K.transpose();
}

namespace {
Eigen::Vector2d turned(const Eigen::Vector2d& axis, std::pair<double, double> cos_sin) {
  Eigen::Matrix2d Rz;
  Rz << cos_sin.first, -cos_sin.second, cos_sin.second, cos_sin.first;
  return (Rz * axis).normalized();
}
}  // namespace

std::pair<double, double> EkfFilter::yaw_error_rotation(double angle) const {
  if (angle != rz_angle_) {
    rz_angle_ = angle;
    rz_cos_ = std::cos(angle);
    rz_sin_ = std::sin(angle);
  }
  return {rz_cos_, rz_sin_};
}

EkfFilter::ImuAxes EkfFilter::imu_axes(const Eigen::Matrix2d& M, double yaw_error) const {
  const auto cos_sin = yaw_error_rotation(yaw_error);
  return {turned(M.col(0), cos_sin), turned(M.col(1), cos_sin)};
}

Eigen::Vector2d EkfFilter::imu_forward(const Eigen::Matrix2d& M, double yaw_error) const {
  return turned(M.col(0), yaw_error_rotation(yaw_error));
}

double EkfFilter::lateral_variance(const VecN& x, const Eigen::Matrix2d& M, double rate, const SideSlipModel& m) const {
  const ImuAxes ax = imu_axes(M, x[6]);
  const Eigen::Vector2d phi(ax.fwd.dot(x.segment<2>(2)), rate);
  // the mounting's error is the same in every update, not white: counted once per second's
  // worth of updates (the correlation of a fit that moves slowly), not once per update
  const double per_second = 1.0 / std::max(1e-3, p_.lateral_every * dt_imu_);
  return p_.side_slip.sigma * p_.side_slip.sigma + per_second * phi.dot(m.cov * phi);
}

void EkfFilter::correct_lateral(VecN& x, MatN& P, const Eigen::Matrix2d& M, double rate, const SideSlipModel& m,
                                double var) const {
  // h = (lat - slope fwd)' v - lever rate: H touches the velocity only
  if (M.col(1).norm() < 0.5) return;  // no orientation to constrain with (a bridged gap)
  const ImuAxes ax = imu_axes(M, x[6]);
  const Eigen::Vector2d n = ax.lat - m.slope * ax.fwd;
  const double u = n.dot(x.segment<2>(2)) - m.lever * rate;
  const Eigen::Matrix<double, N, 1> PHt = P.middleCols<2>(2) * n;
  // bounded influence (Huber): a velocity the fixes have pulled far off the constraint is not
  // pulled back with full weight — the variance grows with the innovation beyond huber_k sigmas
  const double S0 = n.dot(PHt.segment<2>(2)) + var;
  const double r = std::abs(u) / std::sqrt(S0);
  if (r > p_.lateral_huber_k) var *= r / p_.lateral_huber_k;
  const double S = n.dot(PHt.segment<2>(2)) + var;
  Eigen::Matrix<double, N, 1> K = PHt / S;
  // nor the IMU's error states, through their correlation with the velocity: a yaw error or a
  // bias moved to fit the constraint would turn the very axes the check resolves pairs on, and
  // hide a constraint gone wrong (a Schmidt update for them; Joseph form keeps P right for any K)
  K.tail<3>().setZero();
  x -= K * u;
  Eigen::Matrix<double, 1, N> H = Eigen::Matrix<double, 1, N>::Zero();
  H.segment<2>(2) = n.transpose();
  MatN IKH = MatN::Identity() - K * H;
  P = IKH * P * IKH.transpose() + K * var * K.transpose();
}

void EkfFilter::widen_velocity(const Eigen::Matrix2d& W) {
  P_.block<2, 2>(2, 2) += W;
  if (!history_.empty()) {
    Entry& e = history_.back();
    e.widen = e.widened ? Eigen::Matrix2d(e.widen + W) : W;
    e.widened = true;
    e.P = P_;
  }
}

void EkfFilter::release_side_slip(double var) {
  // with an unconstrained filter running beside it, its estimate is taken over once this fix is
  // done (on_fix): the constraint's error goes with it. Without one: room along the lateral axis.
  if (shadow_ && shadow_->have_position_ && shadow_->confirmed_ >= p_.confirm_fixes) {
    adopt_pending_ = true;
    return;
  }
  for (size_t i = 0; i < history_.size(); ++i) history_[i].lateral_var = 0;
  const Eigen::Vector2d lat(-last_forward_.y(), last_forward_.x());
  widen_velocity(lat.squaredNorm() > 0.25 ? Eigen::Matrix2d(var * lat * lat.transpose())
                                          : Eigen::Matrix2d(Eigen::Matrix2d::Identity() * var));
}

void EkfFilter::suspend_side_slip() {
  lateral_rejected_in_row_ = 0;
  slip_.suspend();
  release_side_slip(p_.initial_velocity_sigma * p_.initial_velocity_sigma);
  ++c_.side_slip_suspensions;
}

void EkfFilter::adopt_shadow() {
  // the unconstrained filter's state, history (with the IMU's integrals, which it keeps too) and
  // calibration; this filter's parameters, counters and check stay
  const std::unique_ptr<EkfFilter> sh = shadow_.release();
  const EkfParams p = p_;
  const Counters c = c_;
  const SideSlipCheck slip = slip_;
  *this = *sh;
  p_ = p;
  c_ = c;
  slip_ = slip;
  slip_.break_track();  // its fixes carry this filter's integrals of the IMU's axes, not the shadow's
  adopt_pending_ = false;
  guard_count_ = 0;
  guard_settle_ = 0;
  ++c_.side_slip_adoptions;
}

void EkfFilter::guard_against_shadow() {
  // the constrained estimate must stay within what the constraint adds to the unconstrained one:
  // for nested estimators the difference has covariance P_shadow - P (Hausman); far outside it
  // on guard_after fixes in a row, the constraint is wrong (a mounting that changed, a slide)
  const EkfFilter& sh = *shadow_;
  if (!have_position_ || !sh.have_position_ || sh.confirmed_ < p_.confirm_fixes) {
    guard_count_ = 0;
    return;
  }
  const Eigen::Vector2d d = x_.head<2>() - sh.x_.head<2>();
  // Nested, the difference has covariance P_shadow - P. Not quite nested (this filter's adapted
  // R grown past the shadow's, as a constraint gone wrong makes it do; both re-acquired and
  // restarted from 2 R), a direction where P is the larger has about P - P_shadow: the absolute
  // eigenvalues, plus the floor, are continuous across the two. Skipping the test where P_shadow
  // - P was not positive left the guard blind for the rest of a run (a knock of 0.15 rad: 8.6 ->
  // 18.5 mm); testing against P_shadow alone there still withdrew it falsely next to that edge.
  // A re-acquisition's first fixes are let pass before this (on_fix).
  const Eigen::Matrix2d D = sh.P_.topLeftCorner<2, 2>() - P_.topLeftCorner<2, 2>();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(0.5 * (D + D.transpose()));
  const Eigen::Vector2d var =
      eig.eigenvalues().cwiseAbs() + Eigen::Vector2d::Constant(p_.lateral_guard_floor * p_.lateral_guard_floor);
  const Eigen::Vector2d u = eig.eigenvectors().transpose() * d;
  const double d2 = u.cwiseAbs2().cwiseQuotient(var).sum();
  if (!std::isfinite(d2)) {  // a covariance gone bad (NaN) in either: no evidence against the constraint
    guard_count_ = 0;
    return;
  }
  if (d2 <= p_.lateral_guard_chi2) {
    guard_count_ = 0;
    return;
  }
  if (++guard_count_ < p_.lateral_guard_after) return;
  slip_.withdraw();
  ++c_.side_slip_withdrawals;
  adopt_pending_ = true;
}

void EkfFilter::release_still() {
  // the fixes disagree with a stand: the robot may be moving with a quiet IMU (a gentle start).
  // The velocity gets room again, here and on every re-run (the history keeps it), and the
  // stand's updates are not re-applied when a late fix re-runs the history.
  for (size_t i = 0; i < history_.size(); ++i) history_[i].still = false;
  widen_velocity(Eigen::Matrix2d::Identity() * p_.initial_velocity_sigma * p_.initial_velocity_sigma);
  still_window_.clear();
  still_sum_.setZero();
  still_blocked_until_ = t_ + from_seconds(p_.zupt_hold_s);
  last_still_ = 0;
  ++c_.still_releases;
}

bool EkfFilter::standing(const Eigen::Vector2d& a, double yaw_rate) {
  if (t_ < still_blocked_until_) return false;
  const Eigen::Vector3d sample(a.x(), a.y(), yaw_rate);
  still_window_.push_back(sample);
  still_sum_ += sample;
  if (static_cast<int>(still_window_.size()) > p_.zupt_window) {
    still_sum_ -= still_window_.front();
    still_window_.pop_front();
  }
  if (static_cast<int>(still_window_.size()) < p_.zupt_window) return false;
  const Eigen::Vector3d mean = still_sum_ / static_cast<double>(p_.zupt_window);
  const double sv = std::sqrt(std::max(P_(2, 2), P_(3, 3)));
  return mean.head<2>().norm() <= p_.zupt_accel_max && std::abs(mean.z()) <= p_.zupt_rate_max &&
         x_.segment<2>(2).norm() + 2 * sv <= p_.zupt_speed_max;
}

bool EkfFilter::gate(const VecN& x, const MatN& P, const Fix& f) {
  Innovation in;
  in.utime = f.utime;
  in.y = f.z - x.head<2>();
  in.S = P.topLeftCorner<2, 2>() + R_;
  in.nis = mahalanobis2(in.y, in.S);
  in.accepted = p_.gate.kind == GateKind::Paper
                    ? paper_gate_accepts(p_.gate, last_accepted_, f.utime, f.z, x.segment<2>(2))
                    : in.nis <= p_.gate.chi2_threshold;
  innovation_ = in;
  note_gate(in.accepted);
  return in.accepted;
}

void EkfFilter::adapt_noise(const Innovation& in) {
  if (!p_.adapt_r) return;
  // E[y y'] = H P H' + R for a consistent filter: R from the innovations, diagonal, each term
  // bounded by r_term_bound S so that one bad fix moves it little
  // Only while the filter is settled (its own variance below 4 R): after a blackout or a
  // reset the innovations say little about R.
  const Eigen::Matrix2d HPH = in.S - R_;
  if (HPH(0, 0) > p_.r_settled_ratio * R_(0, 0) || HPH(1, 1) > p_.r_settled_ratio * R_(1, 1)) return;
  Eigen::Vector2d e;
  for (int i = 0; i < 2; ++i) e[i] = std::min(in.y[i] * in.y[i], p_.r_term_bound * in.S(i, i)) - HPH(i, i);
  // a running mean that starts from the start-up R counted as r_prior_fixes fixes and then
  // forgets at the rate of an r_window-fix window: the prior fades out instead of keeping a
  // fixed share (which held R above a quiet sensor's real noise for good)
  if (adapted_fixes_ == 0) r_running_ = R0_.diagonal();
  ++adapted_fixes_;
  const double w = 1.0 / std::min<double>(p_.r_prior_fixes + adapted_fixes_, std::max(1, p_.r_window));
  r_running_ += w * (e - r_running_);
  const Eigen::Vector2d r = r_running_;
  const double lo = p_.r_sigma_min * p_.r_sigma_min, hi = p_.r_sigma_max * p_.r_sigma_max;
  R_ = r.cwiseMax(lo).cwiseMin(hi).asDiagonal();
}

void EkfFilter::note_gate(bool accepted) {
  gate_log_.push_back(accepted);
  while (static_cast<int>(gate_log_.size()) > p_.inflate_window) gate_log_.pop_front();
  if (accepted) return;
  const int rejected = static_cast<int>(std::count(gate_log_.begin(), gate_log_.end(), false));
  if (rejected < p_.inflate_after) return;
  // good fixes keep being rejected: the filter is more sure of itself than it should be. Widen
  // the position covariance (adding a PSD term keeps P positive definite), but never so far
  // that the gate would take a decimetre outlier
  const double sigma = std::sqrt(0.5 * P_.topLeftCorner<2, 2>().trace());
  if (sigma > p_.inflate_max_sigma) return;
  P_.topLeftCorner<2, 2>() += P_.topLeftCorner<2, 2>();
  ++c_.inflations;
  gate_log_.clear();
}

void EkfFilter::calibrate(const ImuSample& s, const Eigen::Vector3d& f_minus_g) {
  if (calib_start_ == 0) calib_start_ = s.utime;  // the timeout counts from the first sample, not from a restart
  ++block_n_;
  block_f_ += f_minus_g;
  block_f2_ += f_minus_g.cwiseProduct(f_minus_g);
  block_g_ += s.gyro_body;
  constexpr int kBlock = 10;  // samples checked together for the start of motion
  if (block_n_ >= kBlock) {
    const Eigen::Vector3d bm = block_f_ / block_n_;
    const Eigen::Vector3d bsd = (block_f2_ / block_n_ - bm.cwiseProduct(bm)).cwiseMax(0.0).cwiseSqrt();
    bool accelerating = bsd.maxCoeff() > p_.stationary_accel_std_max;
    if (n_ >= kBlock) {
      const Eigen::Vector3d wm = sum_f_ / n_;
      const double wsd = std::max((sum_f2_ / n_ - wm.cwiseProduct(wm)).cwiseMax(0.0).cwiseSqrt().maxCoeff(), 0.005);
      accelerating = accelerating || (bm - wm).cwiseAbs().maxCoeff() > 0.03 + 4 * wsd / std::sqrt(double(kBlock));
    }
    const bool fixes_moving = calibration_fixes_moving();
    if (accelerating || fixes_moving) {
      // the IMU sees the start at once (a block); fixes see it a latency and a fix period later
      const Utime lookback = from_seconds(accelerating && !fixes_moving ? 0.2 : p_.motion_lookback_s);
      if (finish_before_motion(s.utime - lookback, fixes_moving)) return;
      // not a bias measurement (moving, or cruising: quiet accelerometer, moving fixes): again
      ++c_.calibration_restarts;
      n_ = block_n_ = 0;
      sum_f_.setZero();
      sum_f2_.setZero();
      sum_g_.setZero();
      block_f_.setZero();
      block_f2_.setZero();
      block_g_.setZero();
      calib_blocks_.clear();
      calib_fixes_.clear();
      return;
    }
    n_ += block_n_;
    sum_f_ += block_f_;
    sum_f2_ += block_f2_;
    sum_g_ += block_g_;
    calib_blocks_.push_back(CalibBlock{s.utime, block_n_, block_f_, block_f2_, block_g_});
    block_n_ = 0;
    block_f_.setZero();
    block_f2_.setZero();
    block_g_.setZero();
    window_end_ = s.utime;
    if (n_ >= p_.calibration_samples) {
      calibrated_at_ = s.utime;
      finish_calibration(false, true);
      return;
    }
  }
  if (to_seconds(s.utime - calib_start_) > p_.calibration_timeout_s) finish_calibration(true);
}

bool EkfFilter::calibration_fixes_moving() const {
  if (calib_fixes_.size() < 3) return false;
  if (robust_sigma(calib_fixes_).maxCoeff() > p_.stationary_fix_sigma_max) return true;
  if (calib_fixes_.size() < 4) return false;
  // a spread measured about the median misses a robot that started to move late in the window:
  // the older and the newer half of the fixes then sit apart
  const size_t h = calib_fixes_.size() / 2;
  const std::vector<Fix> older(calib_fixes_.begin(), calib_fixes_.begin() + static_cast<std::ptrdiff_t>(h));
  const std::vector<Fix> newer(calib_fixes_.end() - static_cast<std::ptrdiff_t>(h), calib_fixes_.end());
  return (robust_centre(newer) - robust_centre(older)).norm() > p_.stationary_fix_sigma_max;
}

bool EkfFilter::finish_before_motion(Utime motion_from, bool seen_in_fixes) {
  int n = n_;
  for (auto it = calib_blocks_.rbegin(); it != calib_blocks_.rend() && it->end > motion_from; ++it) n -= it->n;
  if (n < p_.calibration_min_samples) return false;
  if (seen_in_fixes) {
    // a window that began while the robot cruised (a quiet accelerometer) has no fixes before
    // the motion was seen, and is no calibration
    std::vector<Fix> before;
    for (const Fix& f : calib_fixes_)
      if (f.utime <= motion_from) before.push_back(f);
    if (before.size() < 2) return false;
  }
  while (!calib_blocks_.empty() && calib_blocks_.back().end > motion_from) {
    const CalibBlock& b = calib_blocks_.back();
    n_ -= b.n;
    sum_f_ -= b.f;
    sum_f2_ -= b.f2;
    sum_g_ -= b.g;
    calib_blocks_.pop_back();
  }
  // a smooth start stood out of the noise only late: the ramp's first blocks, still apart from
  // the rest of the window by more than 3 of their sigmas, go too
  while (calib_blocks_.size() > 1) {
    const CalibBlock& b = calib_blocks_.back();
    const int rest = n_ - b.n;
    if (rest < p_.calibration_min_samples) break;
    const Eigen::Vector3d mean = (sum_f_ - b.f) / rest;
    const double sd =
        std::max(((sum_f2_ - b.f2) / rest - mean.cwiseProduct(mean)).cwiseMax(0.0).cwiseSqrt().maxCoeff(), 0.005);
    if ((b.f / b.n - mean).cwiseAbs().maxCoeff() <= 3 * sd / std::sqrt(static_cast<double>(b.n))) break;
    n_ -= b.n;
    sum_f_ -= b.f;
    sum_f2_ -= b.f2;
    sum_g_ -= b.g;
    calib_blocks_.pop_back();
  }
  window_end_ = calib_blocks_.back().end;
  calibrated_at_ = window_end_;
  // the fixes of the still window only: they give R and the start
  calib_fixes_.erase(
      std::remove_if(calib_fixes_.begin(), calib_fixes_.end(), [&](const Fix& f) { return f.utime > window_end_; }),
      calib_fixes_.end());
  finish_calibration(false);
  return true;
}

Eigen::Matrix2d EkfFilter::calibrated_r() const {
  // a spread from a handful of fixes is itself uncertain (7 fixes: +-27 % in sigma, and a
  // median can land on the floor): the configured r_sigma counts as r_prior_fixes fixes of
  // prior knowledge, so few fixes move R a little and a long calibration decides it
  const Eigen::Vector2d sigma = robust_sigma(calib_fixes_).cwiseMax(p_.r_sigma_min);
  const double n = static_cast<double>(calib_fixes_.size()), n0 = p_.r_prior_fixes;
  const Eigen::Vector2d var =
      (n0 * p_.r_sigma * p_.r_sigma * Eigen::Vector2d::Ones() + n * sigma.cwiseProduct(sigma)) / (n0 + n);
  return var.asDiagonal();
}

void EkfFilter::finish_calibration(bool fallback, bool still) {
  const double v_sigma = still ? p_.still_velocity_sigma : p_.initial_velocity_sigma;
  Eigen::Vector3d bias = p_.fallback_bias;
  if (fallback) {
    sigma_a_ = Eigen::Vector2d::Constant(p_.fallback_accel_sigma);
    c_.calibration_fallback = true;
    bias_var0_ = p_.bias_sigma_fallback * p_.bias_sigma_fallback;
  } else {
    bias = sum_f_ / n_;
    gyro_bias_ = sum_g_ / n_;
    const Eigen::Vector3d var = (sum_f2_ / n_ - bias.cwiseProduct(bias)).cwiseMax(0.0);
    sigma_a_ = var.head<2>().cwiseSqrt();
    // the mean of n samples, plus what a slightly tilted or not quite still window leaves
    const double sb = std::max(sigma_a_.maxCoeff() / std::sqrt(static_cast<double>(n_)), p_.bias_sigma_min);
    bias_var0_ = sb * sb;
  }
  x_[4] = bias.x();
  x_[5] = bias.y();
  calibrated_bias_ = bias.head<2>();
  bias_z_ = bias.z();
  set_process_noise();
  calibrated_ = true;
  if (p_.start_position) {
    // told where the robot stands: start there, unconfirmed until fixes agree with it; the
    // calibration fixes still give R
    if (p_.r_from_calibration && !fallback && static_cast<int>(calib_fixes_.size()) >= p_.min_calibration_fixes)
      R_ = R0_ = calibrated_r();
    start_at(*p_.start_position, Eigen::Vector2d::Zero(), Eigen::Matrix2d::Identity() * p_.start_sigma * p_.start_sigma,
             false, v_sigma);
  } else if (!calib_fixes_.empty()) {
    // median and MAD, not mean and variance: an outlier among the few calibration fixes must not
    // inflate R (which would open the Mahalanobis gate) or move the start
    const Eigen::Vector2d centre = robust_centre(calib_fixes_);
    if (p_.r_from_calibration && !fallback && static_cast<int>(calib_fixes_.size()) >= p_.min_calibration_fixes) {
      R_ = R0_ = calibrated_r();
    }
    const Fix& newest = calib_fixes_.back();
    // two fixes that disagree: one of them is an outlier and a median cannot tell which; the
    // fixes from now on start the track (TrackStarter: a few agreeing on a line)
    const bool undecided = calib_fixes_.size() == 2 && (calib_fixes_[0].z - calib_fixes_[1].z).norm() > 0.05;
    if (!undecided) {
      // the median of three or more still fixes is agreed; one fix (or a fallback) is not yet
      start_at(fallback ? newest.z : centre, Eigen::Vector2d::Zero(), R_, !fallback && calib_fixes_.size() >= 3,
               v_sigma);
      // the paper gate's reference: where the filter starts (the newest fix may be an outlier)
      last_accepted_ = LastAccepted{newest.utime, fallback ? newest.z : centre};
    }
  }
  calib_fixes_.clear();
}

void EkfFilter::confirm(const Innovation& in) {
  if (confirmed_ >= p_.confirm_fixes) return;
  confirmed_ = in.y.norm() <= p_.confirm_m ? confirmed_ + 1 : 0;
}

void EkfFilter::start_at(const Eigen::Vector2d& p, const Eigen::Vector2d& v, const Eigen::Matrix2d& P_pos, bool agreed,
                         double velocity_sigma) {
  confirmed_ = agreed ? p_.confirm_fixes : 0;
  x_.head<2>() = p;
  x_.segment<2>(2) = v;
  P_.setZero();
  P_.topLeftCorner<2, 2>() = P_pos;
  P_.block<2, 2>(2, 2) = Eigen::Matrix2d::Identity() * velocity_sigma * velocity_sigma;
  if (p_.estimate_bias) P_.block<2, 2>(4, 4) = Eigen::Matrix2d::Identity() * bias_var0_;
  if (p_.estimate_yaw) P_(6, 6) = p_.yaw_sigma0 * p_.yaw_sigma0;
  have_position_ = true;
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
  c.accel_bias = bias();
  c.gyro_bias = gyro_bias_;
  c.accel_sigma = sigma_a_;
  c.fix_sigma = R_.diagonal().cwiseSqrt();
  return c;
}

void EkfFilter::preset_calibration(const Calibration& c) {
  x_[4] = c.accel_bias.x();
  x_[5] = c.accel_bias.y();
  calibrated_bias_ = c.accel_bias.head<2>();
  bias_z_ = c.accel_bias.z();
  gyro_bias_ = c.gyro_bias;
  sigma_a_ = c.accel_sigma;
  R_ = R0_ = c.fix_sigma.cwiseProduct(c.fix_sigma).asDiagonal();
  // the bias may have wandered since it was stored
  bias_var0_ = std::pow(std::max(3 * p_.bias_sigma_min, 0.01), 2);
  set_process_noise();
  calibrated_ = true;
  calibrated_at_ = c.utime;
  ++c_.calibrations_restored;
}

bool EkfFilter::on_imu(const ImuSample& s) {
  if (!shadow_ && p_.lateral && p_.lateral_guard && slip_.applicable()) {
    // the filter without the constraint, from here on beside it: what it is measured against
    // (and what takes over when it goes wrong); this state has not used the constraint since
    // the shadow last took over, so the copy is the unconstrained filter itself
    shadow_.reset(std::make_unique<EkfFilter>(*this));
    shadow_->p_.lateral = false;
    shadow_->slip_ = SideSlipCheck(p_.side_slip);  // never verified: nothing of the constraint acts in it
    shadow_->track_axes_ = true;  // its history's integrals serve this filter's check once it takes over
  }
  if (shadow_) shadow_->on_imu(s);
  if (have_time_ && s.utime <= t_) return false;
  double dt = have_time_ ? to_seconds(s.utime - t_) : 0.0;
  const bool was_running = calibrated_ && have_position_;
  const Eigen::Quaterniond q = orientation_of(s, dt);
  t_ = s.utime;
  have_time_ = true;
  if (!calibrated_) {
    const Eigen::Vector3d g_body = q.conjugate() * Eigen::Vector3d(0, 0, p_.gravity);
    calibrate(s, s.accel_body - g_body);
    return true;
  }
  if (!was_running) return true;  // calibrated, waiting for a first fix
  // a = (q (f - b))_xy - g_xy = c - M b_xy, with the z bias (from calibration) inside c
  // the rotation into U: rebuilt only when the IMU's orientation changed
  if (q.coeffs() != last_orientation_) {
    last_orientation_ = q.coeffs();
    last_R_U_B_ = q.toRotationMatrix();
  }
  const Eigen::Matrix3d& Rq = last_R_U_B_;
  Eigen::Vector2d c = (Rq * (s.accel_body - Eigen::Vector3d(0, 0, bias_z_))).head<2>();
  Eigen::Matrix2d M = Rq.topLeftCorner<2, 2>();
  if (dt > p_.max_imu_gap_s) {
    ++c_.imu_gaps;  // bridged without acceleration
    c.setZero();
    M.setZero();
    still_window_.clear();  // a gap is no evidence of standing
    still_sum_.setZero();
  }
  // the acceleration in U that moved the state: prediction leaves the bias and yaw error it is
  // made with as they were, so it is the one the stillness test needs too
  const Eigen::Vector2d a = predict(x_, P_, dt, c, M);
  bool still = false;
  if (p_.zupt) {
    still = standing(a, s.gyro_body.z() - gyro_bias_.z());
    if (still) {
      correct_still(x_, P_);
      ++c_.still_updates;
      last_still_ = s.utime;
    }
  }
  const double rate = s.gyro_body.z() - gyro_bias_.z();
  if (dt > 0 && dt <= p_.max_imu_gap_s) dt_imu_ += 0.01 * (dt - dt_imu_);  // the IMU's period, smoothed
  if (p_.lateral || track_axes_) {
    const Eigen::Vector2d f = M.col(0).norm() > 0.5 ? imu_forward(M, x_[6]) : Eigen::Vector2d::Zero();
    if (dt <= p_.max_imu_gap_s) {  // trapezoid between the two samples; a bridged gap integrates none
      forward_integral_ += 0.5 * (f + last_forward_) * dt;
      yaw_integral_ += 0.5 * (rate + last_rate_) * dt;
    }
    last_forward_ = f;
    last_rate_ = rate;
  }
  double lateral_var = 0;
  if (p_.lateral && slip_.applicable() && !still && ++lateral_count_ >= p_.lateral_every && M.col(1).norm() > 0.5) {
    lateral_count_ = 0;
    lateral_var = lateral_variance(x_, M, rate, slip_.model());
    correct_lateral(x_, P_, M, rate, slip_.model(), lateral_var);
    ++c_.side_slip_updates;
  }
  if (!p_.latency_compensation) return true;
  remember(s.utime, c, M, x_, P_, still);  // with the IMU's integrals up to here
  history_.back().rate = rate;
  if (lateral_var > 0) {  // read only where an update was applied
    history_.back().lateral_var = lateral_var;
    history_.back().lateral_model = slip_.model();
  }
  const Utime horizon = s.utime - from_seconds(p_.history_s);
  // keep the newest entry at or before the horizon: a fix measured there can still be applied
  while (history_.size() > 1 && history_[1].utime <= horizon) history_.pop_front();
  while (!applied_.empty() && applied_.front().utime < horizon) applied_.pop_front();
  return true;
}

void EkfFilter::remember(Utime t, const Eigen::Vector2d& c, const Eigen::Matrix2d& M, const VecN& x, const MatN& P,
                         bool still) {
  // filled in its slot: an entry is ~500 bytes, built and copied 200 times a second otherwise
  Entry& e = history_.emplace_back();
  e.utime = t;
  e.c = c;
  e.M = M;
  e.x = x;
  e.P = P;
  e.still = still;
  e.lateral_var = 0;
  e.rate = 0;
  e.forward_integral = forward_integral_;
  e.yaw_integral = yaw_integral_;
  e.widened = false;
}

void EkfFilter::accept(const Fix& f, const std::optional<std::pair<Eigen::Vector2d, double>>& integrals) {
  ++c_.accepted;
  lateral_rejected_in_row_ = 0;
  if (p_.lateral && integrals) {
    const bool was = slip_.verified();
    // with R as adapted: a slide that R grew to swallow is the guard's to see (the
    // unconstrained filter beside it), and the start-up R from few fixes is often too tight
    slip_.add(f.utime, f.z, R_, integrals->first, integrals->second);
    if (was && !slip_.verified()) {
      // the constraint held the velocity to the mounting's axis: it gets the room the check saw
      // it miss by (the pairs' mean squared lateral residual), here and on every re-run
      release_side_slip(std::max(slip_.residual_var(), p_.initial_velocity_sigma * p_.initial_velocity_sigma));
      ++c_.side_slip_withdrawals;
    }
  }
  rejected_in_row_ = 0;
  reacq_.clear();
  last_accepted_ = LastAccepted{f.utime, f.z};
}

FixVerdict EkfFilter::rejected(const Fix& f) {
  // a good fix in the noise's tail that the gate turned away still tells of R: left out, R comes
  // out low (and NIS high); decimetre outliers lie far beyond this bound
  // (only an isolated rejection: a run of them is the filter being off, not the noise's tail)
  const bool isolated = gate_log_.size() < 2 || gate_log_[gate_log_.size() - 2];
  if (innovation_ && isolated && innovation_->nis <= p_.r_rejected_nis_max) adapt_noise(*innovation_);
  const double fix_sigma = std::sqrt(R_.diagonal().maxCoeff());
  // fixes turned away in a row while the no-side-slip constraint holds: the filter is off, and the
  // constraint may be why (an IMU knocked askew) while no accepted fix lets the check see it.
  // It is suspended until fresh pairs bear it out again, and the velocity gets room.
  // (a count of its own: the gate's log is emptied by each covariance inflation)
  // A fix the unconstrained filter beside it turned away as well is not counted: the constraint
  // is not why (a kidnap, a burst of outliers), and suspending it would hand a kidnap's recovery
  // to the filter without it for the 30 pairs a new verification takes.
  if (p_.lateral && slip_.applicable() && !shadow_rejected_ && ++lateral_rejected_in_row_ >= p_.lateral_suspend_after)
    suspend_side_slip();
  if (innovation_ && reacq_.add_rejected(f.utime, innovation_->y)) {
    // a run of fixes that agree on one offset from the estimate: the estimate is wrong (kidnap,
    // drift during a long blackout). Move the position by the run's offset. Velocity, bias and
    // yaw error keep their values: a kidnap moves the robot, not its IMU (an offset change
    // estimated from three noisy fixes, one of them perhaps an outlier that happened to agree,
    // would be worse than the velocity it would mend).
    // An offset that grew at a steady rate is a velocity error as well (a start that took a
    // moving robot for a still one): the velocity takes the rate, with the rate's uncertainty.
    const Eigen::Vector2d rate = reacq_.rate();
    const double since = to_seconds(t_ - reacq_.newest());  // the offset is carried along the rate to now
    const double rate_sigma = reacq_.rate_sigma(fix_sigma);
    x_.head<2>() += reacq_.offset() + rate * since;
    x_.segment<2>(2) += rate;
    P_.topRows<2>().setZero();
    P_.leftCols<2>().setZero();
    P_.topLeftCorner<2, 2>() = 2 * R_ + Eigen::Matrix2d::Identity() * std::pow(rate_sigma * since, 2);
    // some room for the velocity: a filter that needed re-acquiring may have had it wrong too
    P_.block<2, 2>(2, 2) += Eigen::Matrix2d::Identity() *
                            (p_.reacquire_velocity_sigma * p_.reacquire_velocity_sigma + rate_sigma * rate_sigma);
    if (!rate.isZero()) {
      P_.block<2, 5>(2, 2).rightCols<3>().setZero();  // a new velocity keeps no link to bias and yaw error
      P_.block<5, 2>(2, 2).bottomRows<3>().setZero();
      if (p_.estimate_bias) {
        // a velocity gone wrong steadily is what a wrong bias does: it is learned again
        P_.block<2, 7>(4, 0).setZero();
        P_.block<7, 2>(0, 4).setZero();
        P_.block<2, 2>(4, 4) = Eigen::Matrix2d::Identity() * p_.bias_sigma_fallback * p_.bias_sigma_fallback;
      }
    }
    const bool lost_again =
        p_.reacquire_reset_s > 0 && last_reacquired_ && to_seconds(t_ - *last_reacquired_) < p_.reacquire_reset_s;
    // a start not yet borne out by agreeing fixes (a line of a few fixes, a start told where the
    // robot stands): its velocity rests on few fixes and is what most likely sent it off
    const bool unconfirmed = confirmed_ < p_.confirm_fixes;
    if (lost_again || unconfirmed) {
      // the velocity (or, lost again soon, the bias: a start that mistook motion for bias) gets
      // its start-up uncertainty back
      P_.block<2, 5>(2, 2).setZero();
      P_.block<5, 2>(2, 2).setZero();
      P_.block<2, 2>(2, 2) = Eigen::Matrix2d::Identity() * p_.initial_velocity_sigma * p_.initial_velocity_sigma;
    }
    if (lost_again) {
      if (p_.estimate_bias) {
        P_.block<2, 2>(4, 4) = Eigen::Matrix2d::Identity() * p_.bias_sigma_fallback * p_.bias_sigma_fallback;
        P_.block<2, 1>(4, 6).setZero();  // a new bias block with the old link to the yaw error is no covariance
        P_.block<1, 2>(6, 4).setZero();
      }
      ++c_.model_resets;
    }
    // re-acquired again within the re-acquirer's window with the constraint held: it may be what
    // holds the velocity wrong (a robot set down moving otherwise than it was picked up), whether
    // or not the unconstrained filter lost the track too
    if (p_.lateral && slip_.applicable() && last_reacquired_ &&
        to_seconds(t_ - *last_reacquired_) < p_.gate.reacquire_window_s)
      suspend_side_slip();
    last_reacquired_ = t_;
    rejected_in_row_ = 0;
    if (unconfirmed) confirmed_ = 0;  // agreeing fixes count from the moved estimate on
    history_.clear();
    applied_.clear();
    gate_log_.clear();
    ++c_.reacquisitions;
    reacq_.clear();
    slip_.break_track();           // the fixes no longer lie on one track; whether the constraint was to
    lateral_rejected_in_row_ = 0;  // blame, the unconstrained filter beside it judges (guard)
    last_accepted_ = LastAccepted{f.utime, f.z};
    return FixVerdict::Reacquired;
  }
  // a start not yet borne out that rejects fix after fix, in no pattern the re-acquirer moves
  // to (a velocity far off makes the innovations grow faster than any line it accepts): it
  // starts over, from fixes that agree on a line (the track starter, emptied: three new ones)
  if (confirmed_ < p_.confirm_fixes && ++rejected_in_row_ > 2 * p_.gate.reacquire_after) {
    have_position_ = false;
    // the run that went off may have moved the bias and the yaw error too, with covariances the
    // start would make tight again: they start over from the calibration as well
    x_.segment<2>(4) = calibrated_bias_;
    x_[6] = 0;
    history_.clear();
    applied_.clear();
    gate_log_.clear();
    reacq_.clear();
    starter_.clear();
    rejected_in_row_ = 0;
    innovation_.reset();
    last_reacquired_.reset();
    ++c_.reacquisitions;
    return start_from_fixes(f);
  }
  ++c_.rejected_outlier;
  return FixVerdict::RejectedOutlier;
}

FixVerdict EkfFilter::apply_now(const Fix& f) {
  if (!gate(x_, P_, f)) return rejected(f);
  correct(x_, P_, f.z);
  adapt_noise(*innovation_);
  confirm(*innovation_);
  if (!history_.empty()) {
    history_.back().x = x_;
    history_.back().P = P_;
  }
  applied_.push_back(f);
  // the integrals carried from the newest sample to the fix's time (which may lie a little either side)
  const double ahead = to_seconds(f.utime - t_);
  accept(f, p_.lateral ? std::make_optional(std::make_pair(Eigen::Vector2d(forward_integral_ + ahead * last_forward_),
                                                           yaw_integral_ + ahead * last_rate_))
                       : std::nullopt);
  return FixVerdict::Accepted;
}

FixVerdict EkfFilter::apply_late(const Fix& f) {
  // last history entry at or before the fix
  size_t lo = 0, hi = history_.size();  // upper bound: the first entry after the fix
  while (lo < hi) {
    const size_t mid = lo + (hi - lo) / 2;
    if (f.utime < history_[mid].utime)
      hi = mid;
    else
      lo = mid + 1;
  }
  const size_t k = lo - 1;
  VecN x = history_[k].x;
  MatN P = history_[k].P;
  Utime t = history_[k].utime;
  const Entry& next = k + 1 < history_.size() ? history_[k + 1] : history_[k];
  // the IMU's integrals at the fix's time: entry k's, carried on with the next sample's axis and rate
  std::optional<std::pair<Eigen::Vector2d, double>> integrals;
  if (p_.lateral) {
    const double into = to_seconds(f.utime - history_[k].utime);
    const Eigen::Vector2d next_forward =
        next.M.col(0).norm() > 0.5 ? imu_forward(next.M, next.x[6]) : Eigen::Vector2d::Zero();
    integrals = std::make_pair(Eigen::Vector2d(history_[k].forward_integral + into * next_forward),
                               history_[k].yaw_integral + into * next.rate);
  }
  predict(x, P, to_seconds(f.utime - t), next.c, next.M);
  if (!gate(x, P, f)) return rejected(f);
  correct(x, P, f.z);
  adapt_noise(*innovation_);
  confirm(*innovation_);
  t = f.utime;
  // fixes accepted earlier whose time lies after this one are applied again in order
  std::vector<Fix> later;
  for (const auto& g : applied_)
    if (g.utime > f.utime) later.push_back(g);
  size_t li = 0;
  for (size_t j = k + 1; j < history_.size(); ++j) {
    Entry& e = history_[j];
    while (li < later.size() && later[li].utime <= e.utime) {
      predict(x, P, to_seconds(later[li].utime - t), e.c, e.M);
      t = later[li].utime;
      correct(x, P, later[li].z);
      ++li;
    }
    predict(x, P, to_seconds(e.utime - t), e.c, e.M);
    if (e.still) correct_still(x, P);
    if (e.lateral_var > 0) correct_lateral(x, P, e.M, e.rate, e.lateral_model, e.lateral_var);
    if (e.widened) P.block<2, 2>(2, 2) += e.widen;
    t = e.utime;
    e.x = x;
    e.P = P;
  }
  x_ = x;
  P_ = P;
  auto pos =
      std::upper_bound(applied_.begin(), applied_.end(), f.utime, [](Utime u, const Fix& g) { return u < g.utime; });
  applied_.insert(pos, f);
  accept(f, integrals);
  return FixVerdict::Accepted;
}

bool EkfFilter::is_repeat(const Fix& f) const {
  // eq. 16-17's "difference equals 0": the same stamp again, or coordinates already seen (a
  // system that hands out its last reading again may stamp it fresh)
  if (last_received_ && f.utime == last_received_->utime) return true;
  return std::find(recent_z_.begin(), recent_z_.end(), f.z) != recent_z_.end();
}

FixVerdict EkfFilter::start_from_fixes(const Fix& f) {
  // one older than the history (a repeat with its old stamp) is late, as it would be while running
  if (p_.latency_compensation && f.utime < t_ && to_seconds(t_ - f.utime) > p_.history_s) {
    ++c_.rejected_late;
    return FixVerdict::RejectedLate;
  }
  // one stamped far ahead of the IMU's time would stay the starter's newest fix, on no line with
  // the real ones, and hold the start off until the clock passed it
  if (have_time_ && f.utime > t_ && to_seconds(f.utime - t_) > p_.history_s) return FixVerdict::Calibrating;
  const auto line = starter_.add(f.utime, f.z, std::sqrt(R_.diagonal().maxCoeff()));
  if (!line) return FixVerdict::Calibrating;  // waiting for fixes that agree
  // the line's position refers to its newest member's stamp: carried to the filter's time along
  // the line's velocity (the fixes' latency), with the covariance F P F' of that carry
  // The line's velocity is a mean over its span, while the robot's speed changes within it: the
  // start-up velocity uncertainty on top, before the carry (without it, a line over a turn held a
  // wrong velocity with a least-squares confidence: 288 mm worst error over the family's
  // restarts, 40 mm with)
  const double since = line->utime < t_ ? to_seconds(t_ - line->utime) : 0.0;
  Eigen::Matrix4d P_line = line->P;
  P_line.bottomRightCorner<2, 2>() +=
      Eigen::Matrix2d::Identity() * p_.initial_velocity_sigma * p_.initial_velocity_sigma;
  Eigen::Matrix4d F = Eigen::Matrix4d::Identity();
  F.topRightCorner<2, 2>() = Eigen::Matrix2d::Identity() * since;
  const Eigen::Matrix4d P4 = F * P_line * F.transpose();
  // not yet RUNNING: the next fixes must agree with the line too (confirm_fixes); one fix fewer
  // let a line's first seconds reach 2.5 cm while RUNNING in the bus restart test
  start_at(line->p + line->v * since, line->v, P4.topLeftCorner<2, 2>(), false, 0);
  P_.topLeftCorner<4, 4>() = P4;
  starter_.clear();
  history_.clear();
  applied_.clear();
  if (p_.latency_compensation && since > 0) {
    // the history begins at the line's newest member, so a fix measured between it and now
    // (within the latency) is applied at its own time rather than turned away as late; the
    // step to now is the line's carry (no IMU input: c = M = 0)
    VecN x_line = x_;
    x_line.head<2>() = line->p;
    MatN P_at_line = P_;
    P_at_line.topLeftCorner<4, 4>() = P_line;
    remember(line->utime, Eigen::Vector2d::Zero(), Eigen::Matrix2d::Zero(), x_line, P_at_line, false);
    remember(t_, Eigen::Vector2d::Zero(), Eigen::Matrix2d::Zero(), x_, P_, false);
  }
  slip_.break_track();
  accept(f, std::nullopt);
  return FixVerdict::Initialised;
}

FixVerdict EkfFilter::on_fix(const Fix& f) {
  const int64_t shadow_reacquisitions = shadow_ ? shadow_->c_.reacquisitions : 0, reacquisitions = c_.reacquisitions;
  shadow_rejected_ = false;
  if (shadow_) {
    const FixVerdict sv = shadow_->on_fix(f);
    shadow_rejected_ = sv == FixVerdict::RejectedOutlier || sv == FixVerdict::Reacquired;
  }
  const FixVerdict v = on_fix_own(f);
  // The guard looks at fixes that reached this filter's gate and moved neither filter to a new
  // place. A re-acquisition (of either) makes them not nested for a while: each moved by the
  // offset of its own run of rejected fixes and took 2 R as its position's covariance, so
  // P_shadow - P is ~0 while the two positions differ by millimetres; the guard waits until
  // kGuardSettleFixes later gated fixes have brought them together again.
  if (shadow_ && (c_.reacquisitions != reacquisitions || shadow_->c_.reacquisitions != shadow_reacquisitions)) {
    guard_settle_ = kGuardSettleFixes;
    guard_count_ = 0;
  }
  const bool gated = v == FixVerdict::Accepted || v == FixVerdict::RejectedOutlier;
  if (shadow_ && !adopt_pending_ && gated) {
    if (guard_settle_ > 0)
      --guard_settle_;
    else
      guard_against_shadow();
  }
  if (adopt_pending_) adopt_shadow();
  return v;
}

FixVerdict EkfFilter::on_fix_own(const Fix& f) {
  innovation_.reset();
  if (is_repeat(f)) {
    ++c_.rejected_stale;
    return FixVerdict::RejectedStale;
  }
  last_received_ = f;
  recent_z_.push_back(f.z);
  while (static_cast<int>(recent_z_.size()) > p_.stale_memory) recent_z_.pop_front();
  if (!calibrated_) {
    calib_fixes_.push_back(f);
    return FixVerdict::Calibrating;
  }
  if (!have_position_) return start_from_fixes(f);
  FixVerdict v;
  if (p_.latency_compensation && f.utime < t_ && !history_.empty()) {
    if (f.utime < history_.front().utime) {
      ++c_.rejected_late;
      return FixVerdict::RejectedLate;
    }
    v = apply_late(f);
  } else {
    v = apply_now(f);
  }
  // a fix that disagrees with a recent stand, more than the noise's tail and less than an
  // outlier: the robot may have started without the IMU noticing (a gentle ramp)
  if (have_position_ && innovation_ && last_still_ != 0 && to_seconds(t_ - last_still_) <= p_.zupt_release_s &&
      v != FixVerdict::Reacquired && v != FixVerdict::Initialised && innovation_->nis > p_.zupt_release_nis &&
      (innovation_->accepted || innovation_->nis <= p_.r_rejected_nis_max))
    release_still();
  return v;
}

}  // namespace tandem::ekf
