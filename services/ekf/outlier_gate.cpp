#include "outlier_gate.hpp"

#include <Eigen/Dense>

#include <algorithm>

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

bool Reacquirer::add_rejected(Utime t, const Eigen::Vector2d& y) {
  // the recent rejections (an outlier among them does not break a run: it is just not part of it)
  run_.push_back({t, y});
  while (static_cast<int>(run_.size()) > 2 * p_.reacquire_after ||
         to_seconds(t - run_.front().t) > p_.reacquire_window_s)
    run_.pop_front();
  consistent_.clear();  // those that agree with the newest
  for (const Rejected& r : run_) {
    const double dt = std::max(0.0, to_seconds(t - r.t));
    if ((y - r.y).norm() <= p_.consistency_m + p_.reacquire_max_drift_mps * dt) consistent_.push_back(r);
  }
  return static_cast<int>(consistent_.size()) >= p_.reacquire_after;
}

Eigen::Vector2d Reacquirer::offset() const {
  if (consistent_.empty()) return Eigen::Vector2d::Zero();
  std::vector<double> xs, ys;
  for (const Rejected& r : consistent_) {
    xs.push_back(r.y.x());
    ys.push_back(r.y.y());
  }
  auto median = [](std::vector<double>& v) {
    std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
    return v[v.size() / 2];
  };
  return Eigen::Vector2d(median(xs), median(ys));
}

}  // namespace tandem::ekf
