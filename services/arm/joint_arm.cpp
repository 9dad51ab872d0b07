#include "joint_arm.hpp"

#include <algorithm>
#include <cmath>

namespace tandem::arm {

JointArm::JointArm(const ArmKinematics& kin, const JointArmParams& p, const Eigen::VectorXd& q0, Utime t0)
    : kin_(kin),
      p_(p),
      q_(q0),
      qd_(Eigen::VectorXd::Zero(q0.size())),
      target_(q0),
      target_rate_(Eigen::VectorXd::Zero(q0.size())),
      t_(t0) {}

bool JointArm::command(Utime t, const Eigen::VectorXd& q_target) {
  if (q_target.size() != q_.size() || !q_target.allFinite()) return false;
  const JointLimits& lim = kin_.limits();
  if ((q_target.array() < lim.lower.array()).any() || (q_target.array() > lim.upper.array()).any()) return false;
  // the command's own rate is the feed-forward velocity (a moving target is tracked without lag)
  if (target_utime_ && t > target_utime_) {
    target_rate_ = (q_target - target_) / to_seconds(t - target_utime_);
    const Eigen::ArrayXd cap = lim.max_speed.array();
    target_rate_ = target_rate_.array().max(-cap).min(cap).matrix();
  } else {
    target_rate_.setZero();
  }
  target_ = q_target;
  target_utime_ = t;
  return true;
}

void JointArm::step(double dt) {
  const JointLimits& lim = kin_.limits();
  const bool fresh = target_utime_ && to_seconds(t_ - target_utime_) <= p_.command_timeout_s;
  for (Eigen::Index j = 0; j < q_.size(); ++j) {
    const double v_max = lim.max_speed[j], a_max = lim.max_accel[j];
    double want = 0;  // no fresh command: brake and hold where the arm is
    if (fresh) {
      // where the moving command is now; close the error, slowly enough to stop on it
      const double e = target_[j] + target_rate_[j] * to_seconds(t_ - target_utime_) - q_[j];
      want = target_rate_[j] + std::copysign(std::min(p_.gain * std::fabs(e), std::sqrt(2 * a_max * std::fabs(e))), e);
    }
    double v = std::clamp(want, -v_max, v_max);
    v = std::clamp(v, qd_[j] - a_max * dt, qd_[j] + a_max * dt);
    q_[j] += 0.5 * (qd_[j] + v) * dt;
    qd_[j] = v;
    q_[j] = std::clamp(q_[j], lim.lower[j], lim.upper[j]);
  }
}

void JointArm::advance_to(Utime t) {
  constexpr Utime kStep = 1000;  // 1 ms
  while (t_ < t) {
    const Utime h = std::min(kStep, t - t_);
    t_ += h;
    step(to_seconds(h));
  }
}

}  // namespace tandem::arm
