#include "outlier_gate.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>

namespace tandem::ekf {

bool paper_gate_accepts(const GateParams& p, const std::optional<LastAccepted>& last, Utime t, const Eigen::Vector2d& z,
                        const Eigen::Vector2d& v) {
  if (!last) return true;
  const double dt = std::max(0.0, to_seconds(t - last->utime));
  const Eigen::Vector2d expected = last->z + v * dt;
  const double d = (z - expected).norm();
  const double threshold = std::max(p.rho * std::max(v.norm(), p.speed_floor_mps) * dt, p.min_threshold_m);
  return d < threshold;  // eq. 17 (the "= 0" case is handled as a stale fix before gating)
}

double mahalanobis2(const Eigen::Vector2d& y, const Eigen::Matrix2d& S) { return y.dot(S.ldlt().solve(y)); }

namespace {

// Least-squares slope (per axis) of innovations over time, and the spread sum (t - mean t)^2 (s^2).
template <class R>
Eigen::Vector2d fit_slope(const std::vector<R>& m, double* spread_s2) {
  double tm = 0;
  Eigen::Vector2d ym = Eigen::Vector2d::Zero();
  for (const R& r : m) {
    tm += to_seconds(r.t - m.front().t);
    ym += r.y;
  }
  tm /= static_cast<double>(m.size());
  ym /= static_cast<double>(m.size());
  double stt = 0;
  Eigen::Vector2d sty = Eigen::Vector2d::Zero();
  for (const R& r : m) {
    const double d = to_seconds(r.t - m.front().t) - tm;
    stt += d * d;
    sty += d * (r.y - ym);
  }
  *spread_s2 = stt;
  return stt > 0 ? Eigen::Vector2d(sty / stt) : Eigen::Vector2d::Zero();
}

}  // namespace

bool Reacquirer::add_rejected(Utime t, const Eigen::Vector2d& y) {
  // the recent rejections (an outlier among them does not break a run: it is just not part of it)
  run_.push_back({t, y});
  while (static_cast<int>(run_.size()) > 2 * p_.reacquire_after ||
         to_seconds(t - run_.front().t) > p_.reacquire_window_s)
    run_.pop_front();
  // hypotheses for the line through the newest: a constant offset (with some drift allowed),
  // or the line through the newest and each older rejection; the one most agree with wins, a
  // constant offset on a tie
  auto members = [&](const Eigen::Vector2d& rate, bool constant) {
    std::vector<Rejected> m;
    for (const Rejected& r : run_) {
      const double dt = to_seconds(t - r.t);  // < 0 for a late fix that arrived after a newer one
      const double tol = p_.consistency_m + (constant ? p_.reacquire_max_drift_mps * std::abs(dt) : 0.0);
      if ((y - rate * dt - r.y).norm() <= tol) m.push_back(r);
    }
    return m;
  };
  consistent_ = members(Eigen::Vector2d::Zero(), true);
  rate_.setZero();
  spread_s2_ = 0;
  bool line = false;
  if (p_.reacquire_max_rate_mps > 0) {
    for (size_t i = 0; i + 1 < run_.size(); ++i) {
      const double dt = to_seconds(t - run_[i].t);
      if (dt == 0) continue;
      const Eigen::Vector2d rate = (y - run_[i].y) / dt;
      if (rate.norm() > p_.reacquire_max_rate_mps) continue;
      std::vector<Rejected> m = members(rate, false);
      // a line has one more freedom than an offset: it takes one more fix to trust (two outliers
      // define a line, and a third near it by chance is not rare)
      if (m.size() <= consistent_.size() || static_cast<int>(m.size()) < p_.reacquire_after + 1) continue;
      consistent_ = std::move(m);
      line = true;
    }
  }
  const bool moved = static_cast<int>(consistent_.size()) >= p_.reacquire_after;
  if (moved) {
    std::sort(consistent_.begin(), consistent_.end(), [](const Rejected& a, const Rejected& b) { return a.t < b.t; });
    if (line) rate_ = fit_slope(consistent_, &spread_s2_);
  }
  return moved;
}

Eigen::Vector2d Reacquirer::offset() const {
  if (consistent_.empty()) return Eigen::Vector2d::Zero();
  const Utime t = newest();
  std::vector<double> xs, ys;
  for (const Rejected& r : consistent_) {
    const Eigen::Vector2d at_newest = r.y + rate_ * to_seconds(t - r.t);
    xs.push_back(at_newest.x());
    ys.push_back(at_newest.y());
  }
  auto median = [](std::vector<double>& v) {
    std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
    return v[v.size() / 2];
  };
  return Eigen::Vector2d(median(xs), median(ys));
}

double Reacquirer::rate_sigma(double fix_sigma) const { return spread_s2_ > 0 ? fix_sigma / std::sqrt(spread_s2_) : 0; }

}  // namespace tandem::ekf
