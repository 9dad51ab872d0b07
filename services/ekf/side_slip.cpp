#include "side_slip.hpp"

#include <Eigen/LU>

#include <algorithm>
#include <cmath>

namespace tandem::ekf {

SideSlipCheck::SideSlipCheck(const SideSlipParams& p) : p_(p) {
  prior_ =
      Eigen::Vector2d(1 / (p.prior_slope_sigma * p.prior_slope_sigma), 1 / (p.prior_lever_sigma * p.prior_lever_sigma))
          .asDiagonal();
  A_ = prior_;
  model_.cov = A_.inverse();
}

bool SideSlipCheck::fit_ok() const {
  return std::abs(model_.slope) <= p_.max_slope && std::abs(model_.lever) <= p_.max_lever &&
         model_.cov(0, 0) <= p_.fit_slope_sigma * p_.fit_slope_sigma;
}

void SideSlipCheck::add(Utime t, const Eigen::Vector2d& z, const Eigen::Matrix2d& R,
                        const Eigen::Vector2d& forward_integral, double yaw_integral) {
  if (!fixes_.empty() && t <= fixes_.back().t) return;  // a late fix older than one seen: pairs stay in time order
  // the oldest fix still within pair_max_s; older ones are of no use any more
  while (!fixes_.empty() && to_seconds(t - fixes_.front().t) > p_.pair_max_s) fixes_.pop_front();
  if (!fixes_.empty() && to_seconds(t - fixes_.front().t) >= p_.pair_min_s) {
    const Seen& a = fixes_.front();
    const double dt = to_seconds(t - a.t);
    const Eigen::Vector2d chord = z - a.z;
    const double fix_sigma = std::sqrt(R.diagonal().maxCoeff());
    const Eigen::Vector2d mean_forward = (forward_integral - a.forward_integral) / dt;
    // a pair that moved, over which the IMU had an orientation (a bridged gap integrates none)
    if (chord.norm() >= p_.min_chord_sigmas * fix_sigma * std::sqrt(2.0) && mean_forward.norm() > 0.5) {
      const Eigen::Vector2d fwd = mean_forward.normalized(), lat(-fwd.y(), fwd.x());
      const Eigen::Vector2d v = chord / dt;
      const Eigen::Vector2d phi(fwd.dot(v), (yaw_integral - a.yaw_integral) / dt);  // regressors of (slope, lever)
      const double u = lat.dot(v);
      // the pair's noise: both fixes' along the lateral axis, and what the constraint leaves
      const double var = 2 * lat.dot(R * lat) / (dt * dt) + p_.sigma * p_.sigma;
      // tested against the fit before it takes the pair in
      const double residual = u - phi.dot(Eigen::Vector2d(model_.slope, model_.lever));
      const double nis = residual * residual / (var + phi.dot(model_.cov * phi));
      if (pairs_ >= 2) {  // a fit of two parameters needs two pairs before it predicts
        nis_.emplace_back(nis, residual * residual);
        nis_sum_ += nis;
        residual2_sum_ += residual * residual;
        if (static_cast<int>(nis_.size()) > p_.windows) {
          nis_sum_ -= nis_.front().first;
          residual2_sum_ -= nis_.front().second;
          nis_.pop_front();
        }
      }
      // older pairs fade (the priors stay): a slowly drifting yaw reference moves the slope
      const double keep = pairs_ > 0 ? std::exp(-to_seconds(t - last_pair_) / p_.fit_memory_s) : 1.0;
      A_ = prior_ + keep * (A_ - prior_) + phi * phi.transpose() / var;
      b_ = keep * b_ + phi * u / var;
      last_pair_ = t;
      ++pairs_;
      model_.cov = A_.inverse();
      const Eigen::Vector2d beta = model_.cov * b_;
      model_.slope = beta.x();
      model_.lever = beta.y();
      const bool tested = static_cast<int>(nis_.size()) >= p_.windows;
      if (suspended_ && ++fresh_ >= p_.windows && mean_nis() <= p_.on_nis) suspended_ = false;
      // a sudden change (an IMU knocked askew) shows in the newest pairs long before the mean of
      // 30 moves: the last few above twice the bound withdraw it as well
      double recent = 0;
      const int k = std::min<int>(p_.recent_pairs, static_cast<int>(nis_.size()));
      for (int i = 0; i < k; ++i) recent += nis_[nis_.size() - 1 - static_cast<size_t>(i)].first;
      const bool sudden = k == p_.recent_pairs && recent / k > 2 * p_.off_nis;
      if (!verified_ && withdrawals_ < p_.max_withdrawals && tested && mean_nis() <= p_.on_nis && !sudden && fit_ok())
        verified_ = true;
      if (verified_ && (mean_nis() > p_.off_nis || sudden || !fit_ok())) {
        verified_ = false;
        ++withdrawals_;
      }
    }
    fixes_.pop_front();  // each fix starts one pair
  }
  fixes_.push_back({t, z, forward_integral, yaw_integral});
}

}  // namespace tandem::ekf
