#include "beacon_model.hpp"

#include <tandem/frames.hpp>

#include <Eigen/Dense>

namespace tandem::ultrasonic {

bool trilaterate(const std::array<Eigen::Vector3d, 4>& beacons, const std::array<double, 4>& ranges, double z,
                 Eigen::Vector2d& xy) {
  Eigen::Vector2d p = xy;
  for (int iter = 0; iter < 20; ++iter) {
    Eigen::Matrix<double, 4, 2> J;
    Eigen::Vector4d r;
    for (int i = 0; i < 4; ++i) {
      Eigen::Vector3d d(p.x() - beacons[i].x(), p.y() - beacons[i].y(), z - beacons[i].z());
      double n = std::max(d.norm(), 1e-6);
      r[i] = n - ranges[i];
      J(i, 0) = d.x() / n;
      J(i, 1) = d.y() / n;
    }
    Eigen::Vector2d step = (J.transpose() * J).ldlt().solve(-J.transpose() * r);
    if (!step.allFinite()) return false;
    p += step;
    if (step.norm() < 1e-9) break;
  }
  if (!p.allFinite()) return false;
  xy = p;
  return true;
}

std::optional<ScheduledFix> BeaconModel::on_ground_truth(const pose_t& gt) {
  if (!started_) {
    started_ = true;
    start_ = gt.utime;
    next_ = gt.utime + from_seconds(1.0 / p_.rate_hz);
  }
  if (gt.utime < next_) return std::nullopt;
  next_ += from_seconds(1.0 / p_.rate_hz + rng_.uniform(-p_.period_jitter_s, p_.period_jitter_s));

  const double t = to_seconds(gt.utime - start_);
  for (const auto& b : p_.blackouts)
    if (t >= b.start_s && t < b.start_s + b.duration_s) return std::nullopt;

  ScheduledFix out;
  const Utime deliver = gt.utime + from_seconds(rng_.uniform(p_.latency_min_s, p_.latency_max_s));
  if (last_ && rng_.chance(p_.stale_probability)) {
    // a non-updated reading: the router repeats its previous fix
    out.fix = *last_;
    out.fix.seq = seq_++;
    out.fix.receive_utime = deliver;
    out.deliver_at = deliver;
    return out;
  }

  const Eigen::Vector3d mobile = make_isometry(vec3(gt.position), quat_from_wxyz(gt.orientation)) * p_.mobile_offset;
  std::array<double, 4> ranges;
  for (int i = 0; i < 4; ++i) {
    ranges[i] = (mobile - p_.beacons[i]).norm() * (1 + p_.sound_speed_error) + p_.range_bias[i] +
                rng_.normal(p_.range_noise_sigma);
  }
  if (rng_.chance(p_.outlier_probability)) {
    ranges[rng_.index(4)] += rng_.uniform(p_.outlier_min_m, p_.outlier_max_m);
    ++outliers_;
  }
  Eigen::Vector2d xy = guess_;
  position_fix_t f{};
  f.utime = gt.utime;
  f.receive_utime = deliver;
  f.address = p_.address;
  f.flags = position_fix_t::FLAG_TIMESTAMP_MS;
  f.seq = seq_++;
  if (trilaterate(p_.beacons, ranges, mobile.z(), xy)) {
    f.position[0] = xy.x();
    f.position[1] = xy.y();
    f.position[2] = mobile.z();
  } else {
    f.flags |= position_fix_t::FLAG_NOT_AVAILABLE;
  }
  last_ = f;
  out.fix = f;
  out.deliver_at = deliver;
  return out;
}

}  // namespace tandem::ultrasonic
