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

bool Reacquirer::add_rejected(Utime t, const Eigen::Vector2d& z) {
  if (!run_.empty()) {
    const LastAccepted& prev = run_.back();
    const double dt = std::max(0.0, to_seconds(t - prev.utime));
    if ((z - prev.z).norm() > p_.consistency_m + p_.reacquire_max_speed_mps * dt) run_.clear();  // start a new run
  }
  run_.push_back({t, z});
  while (static_cast<int>(run_.size()) > p_.reacquire_after) run_.pop_front();
  return static_cast<int>(run_.size()) >= p_.reacquire_after;
}

Eigen::Vector2d Reacquirer::run_velocity() const {
  if (run_.size() < 2) return Eigen::Vector2d::Zero();
  const double dt = to_seconds(run_.back().utime - run_.front().utime);
  if (dt <= 0) return Eigen::Vector2d::Zero();
  return (run_.back().z - run_.front().z) / dt;
}

}  // namespace tandem::ekf
