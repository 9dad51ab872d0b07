#include "side_slip.hpp"

#include <Eigen/LU>

#include <cmath>

namespace tandem::ekf {

SideSlipCheck::SideSlipCheck(const SideSlipParams& p) : p_(p) {
  A_ = Eigen::Vector2d(1 / (p.prior_slope_sigma * p.prior_slope_sigma), 1 / (p.prior_lever_sigma * p.prior_lever_sigma))
           .asDiagonal();
  model_.cov = A_.inverse();
}

bool SideSlipCheck::fit_ok() const {
  return std::abs(model_.slope) <= p_.max_slope && std::abs(model_.lever) <= p_.max_lever &&
         model_.cov(0, 0) <= p_.fit_slope_sigma * p_.fit_slope_sigma;
}

void SideSlipCheck::add(Utime t, const Eigen::Vector2d& z, const Eigen::Matrix2d& R, const Eigen::Vector2d& forward,
                        const Eigen::Vector2d& lateral, double rate) {
  // the oldest fix still within pair_max_s; older ones are of no use any more
  while (!fixes_.empty() && to_seconds(t - fixes_.front().t) > p_.pair_max_s) fixes_.pop_front();
  if (!fixes_.empty() && to_seconds(t - fixes_.front().t) >= p_.pair_min_s) {
    const Seen& a = fixes_.front();
    const double dt = to_seconds(t - a.t);
    const Eigen::Vector2d chord = z - a.z;
    const double fix_sigma = std::sqrt(R.diagonal().maxCoeff());
    if (chord.norm() >= p_.min_chord_sigmas * fix_sigma * std::sqrt(2.0)) {
      // the chord of a constant-curvature arc points along the heading at its middle
      const Eigen::Vector2d fwd = (a.forward + forward).normalized(), lat = (a.lateral + lateral).normalized();
      const Eigen::Vector2d v = chord / dt;
      const Eigen::Vector2d phi(fwd.dot(v), 0.5 * (a.rate + rate));  // regressors of (slope, lever)
      const double u = lat.dot(v);
      // the pair's noise: both fixes' along the lateral axis, and what the constraint leaves
      const double var = 2 * lat.dot(R * lat) / (dt * dt) + p_.sigma * p_.sigma;
      // tested against the fit before it takes the pair in
      const double residual = u - phi.dot(Eigen::Vector2d(model_.slope, model_.lever));
      const double nis = residual * residual / (var + phi.dot(model_.cov * phi));
      if (pairs_ >= 2) {  // a fit of two parameters needs two pairs before it predicts
        nis_.push_back(nis);
        nis_sum_ += nis;
        if (static_cast<int>(nis_.size()) > p_.windows) {
          nis_sum_ -= nis_.front();
          nis_.pop_front();
        }
      }
      A_ += phi * phi.transpose() / var;
      b_ += phi * u / var;
      ++pairs_;
      model_.cov = A_.inverse();
      const Eigen::Vector2d beta = model_.cov * b_;
      model_.slope = beta.x();
      model_.lever = beta.y();
      const bool tested = static_cast<int>(nis_.size()) >= p_.windows;
      if (!verified_ && withdrawals_ < p_.max_withdrawals && tested && mean_nis() <= p_.on_nis && fit_ok())
        verified_ = true;
      if (verified_ && (mean_nis() > p_.off_nis || !fit_ok())) {
        verified_ = false;
        ++withdrawals_;
      }
    }
    fixes_.pop_front();  // each fix starts one pair
  }
  fixes_.push_back({t, z, forward, lateral, rate});
}

}  // namespace tandem::ekf
