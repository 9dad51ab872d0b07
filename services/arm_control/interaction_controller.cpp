#include "interaction_controller.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace tandem::arm_control {

const char* to_string(Mode m) {
  switch (m) {
    case Mode::OutOfScope:
      return "OUT_OF_SCOPE";
    case Mode::Approach:
      return "APPROACH";
    case Mode::Stop:
      return "STOP";
    case Mode::Failsafe:
      return "FAILSAFE";
    case Mode::Withdraw:
      return "WITHDRAW";
    case Mode::Feed:
      return "FEED";
  }
  return "?";
}

InteractionController::InteractionController(const InteractionParams& p, const ArmKinematics& kin,
                                             const Eigen::Isometry3d& T_U_B)
    : p_(p), kin_(kin), T_U_B_(T_U_B), T_B_U_(T_U_B.inverse()), planar_(kin.name() == "two_link") {}

void InteractionController::on_robot(const RobotInput& r) { robot_ = r; }

void InteractionController::on_arm(const ArmInput& a) { arm_ = a; }

void InteractionController::enter(Mode m, Utime t, const std::string& reason) {
  if (m != mode_) ++c_.mode_changes;
  mode_ = m;
  mode_since_ = t;
  reason_ = reason;
}

bool InteractionController::in_scope(const Eigen::Vector3d& g) {
  const Eigen::Vector3d b = T_B_U_ * g;
  const double r = std::hypot(b.x(), b.y());
  // hysteresis: entering needs the band inside both radii, leaving needs crossing them
  if (scope_)
    scope_ = r <= p_.scope_radius_m && r >= p_.scope_min_radius_m;
  else
    scope_ = r <= p_.scope_radius_m - p_.scope_band_m && r >= p_.scope_min_radius_m + p_.scope_band_m;
  if (!scope_)
    scope_reason_ = r > p_.scope_min_radius_m + p_.scope_band_m ? "beyond the workspace" : "too close to the base axis";
  return scope_;
}

Eigen::Vector3d InteractionController::around_axis(const Eigen::Vector3d& v_U, const Eigen::Vector3d& target_U) const {
  // Close to the base axis, a velocity into it is turned along the circle towards the target's
  // side: the setpoint goes round the axis, at the same speed.
  const Eigen::Vector3d b = T_B_U_ * x_, tb = T_B_U_ * target_U;
  const double r = std::hypot(b.x(), b.y());
  if (r > p_.setpoint_min_radius_m + 0.15 || r < 1e-9) return v_U;
  const Eigen::Vector2d radial(b.x() / r, b.y() / r);
  Eigen::Vector3d vB = T_B_U_.linear() * v_U;
  const double inward = -vB.head<2>().dot(radial);
  // only when the target lies across the axis (its straight line would pass inside the circle)
  const Eigen::Vector2d to_target = tb.head<2>() - b.head<2>();
  if (inward <= 0 || to_target.norm() < 1e-9) return v_U;
  const double along = -b.head<2>().dot(to_target) / to_target.squaredNorm();
  const double closest = (b.head<2>() + std::clamp(along, 0.0, 1.0) * to_target).norm();
  if (closest >= p_.setpoint_min_radius_m) return v_U;
  const double side = b.x() * tb.y() - b.y() * tb.x() >= 0 ? 1.0 : -1.0;
  const Eigen::Vector2d tangent = side * Eigen::Vector2d(-radial.y(), radial.x());
  vB.head<2>() += inward * radial + inward * tangent;
  return T_B_U_.linear().transpose() * vB;
}

double InteractionController::joint_feasible_share(const Eigen::VectorXd& q, double dt) const {
  // the largest share s of the step (joint velocity ~ s * qd) within 90 % of every joint's speed
  // and acceleration limits, given the velocity commanded in the previous cycle
  const JointLimits& lim = kin_.limits();
  const Eigen::VectorXd qd = (q - q_cmd_) / dt;
  double s = 1;
  for (Eigen::Index j = 0; j < qd.size(); ++j) {
    const double a = std::fabs(qd[j]);
    if (a < 1e-12) continue;
    s = std::min(s, 0.9 * lim.max_speed[j] / a);
    // |s qd - qd_prev| <= A  <=>  s within [(qd_prev - A) / qd, (qd_prev + A) / qd] (qd > 0)
    const double A = 0.9 * lim.max_accel[j] * dt, prev = qd_cmd_.size() == qd.size() ? qd_cmd_[j] : 0.0;
    const double hi = qd[j] > 0 ? (prev + A) / qd[j] : (prev - A) / qd[j];
    s = std::min(s, hi);
  }
  return std::clamp(s, 0.0, 1.0);
}

void InteractionController::keep_off_axis() {
  // The setpoint slides around the base axis instead of through it: near the axis the arm is at
  // its shoulder singularity (a straight line to a robot across the base would cross it).
  Eigen::Vector3d b = T_B_U_ * x_;
  const double r = std::hypot(b.x(), b.y());
  if (r >= p_.setpoint_min_radius_m) return;
  Eigen::Vector2d dir = r > 1e-9 ? Eigen::Vector2d(b.x() / r, b.y() / r) : Eigen::Vector2d(1, 0);
  b.x() = dir.x() * p_.setpoint_min_radius_m;
  b.y() = dir.y() * p_.setpoint_min_radius_m;
  x_ = T_U_B_ * b;
  // no velocity into the circle
  const Eigen::Vector3d radial_U = T_U_B_.linear() * Eigen::Vector3d(dir.x(), dir.y(), 0);
  const double inward = v_.dot(radial_U);
  if (inward < 0) v_ -= inward * radial_U;
}

Eigen::Isometry3d InteractionController::target_pose_B(const Eigen::Vector3d& p_U) const {
  // the tool (and the eye-in-hand camera) points straight down, at a fixed yaw
  Eigen::Isometry3d T_U_E = Eigen::Isometry3d::Identity();
  T_U_E.linear() =
      (Eigen::AngleAxisd(p_.yaw, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()))
          .toRotationMatrix();
  T_U_E.translation() = p_U;
  return T_B_U_ * T_U_E;
}

ControlOutput InteractionController::tick(Utime t) {
  const double dt = last_tick_ ? std::clamp(to_seconds(t - last_tick_), 0.0, 0.05) : 0.0;
  last_tick_ = t;
  ControlOutput o;
  o.utime = t;
  o.d_rel = std::numeric_limits<double>::quiet_NaN();
  if (!arm_) {
    if (mode_ != Mode::Failsafe || c_.failsafe_no_arm == 0) ++c_.failsafe_no_arm;
    enter(Mode::Failsafe, t, "no ARM_STATE yet");
    o.mode = mode_;
    o.reason = reason_;
    o.mobile_stop = true;
    return o;
  }
  if (!have_setpoint_) {
    // start where the arm is, at rest
    x_ = arm_->ee_position;
    v_.setZero();
    q_cmd_ = arm_->q;
    qd_cmd_ = Eigen::VectorXd::Zero(q_cmd_.size());
    height_ = planar_ ? 0.0 : p_.hover_height_m;
    have_setpoint_ = true;
  }

  const bool fresh = robot_ && robot_->valid && to_seconds(t - robot_->utime) <= p_.position_timeout_s;
  Eigen::Vector3d g = x_, v_robot = Eigen::Vector3d::Zero();
  if (robot_ && robot_->valid) {
    // the grasp point now: the position carried forward to this cycle
    v_robot = Eigen::Vector3d(robot_->velocity.x(), robot_->velocity.y(), 0);
    const double age = std::clamp(to_seconds(t - robot_->utime), 0.0, p_.position_timeout_s);
    g = robot_->position + v_robot * age + Eigen::Vector3d(0, 0, planar_ ? 0.0 : p_.grasp_point_z_m);
    if (planar_) g.z() = 0;
    o.d_rel = (arm_->ee_position - g).norm();  // eq. 1
  }

  // modes
  if (!fresh) {
    const bool none = robot_ && !robot_->valid;
    const std::string why = !robot_ ? "no ROBOT_POSITION yet"
                            : none  ? "ROBOT_POSITION source NONE"
                                    : "ROBOT_POSITION stale";
    if (mode_ != Mode::Failsafe) ++(none ? c_.failsafe_none : c_.failsafe_stale);
    enter(Mode::Failsafe, mode_ == Mode::Failsafe ? mode_since_ : t, why);
  } else {
    const bool scope = in_scope(g);
    switch (mode_) {
      case Mode::Failsafe:
        if (to_seconds(t - mode_since_) >= p_.failsafe_min_s)
          enter(scope ? Mode::Approach : Mode::OutOfScope, t, "positions fresh again");
        break;
      case Mode::OutOfScope:
        if (scope) enter(Mode::Approach, t, "in scope");
        break;
      case Mode::Approach:
        if (!scope) {
          enter(Mode::OutOfScope, t, scope_reason_);
        } else if (o.d_rel <= p_.d_stop_m && t >= no_grasp_until_) {
          dwell_since_ = 0;
          if (p_.feeding == Feeding::Stop) {
            ++c_.stops;
            dwell_since_ = t;
            // where the braking robot comes to rest: the arm goes there and holds (fixed, so the
            // position's noise does not move the arm while both stand still)
            rest_ = g + v_robot * (v_robot.norm() / (2 * p_.robot_decel_mps2));
            enter(Mode::Stop, t, "d_rel <= d_stop: both stop for the grasp");
          } else {
            ++c_.feeds;
            enter(Mode::Feed, t, "d_rel <= d_stop: riding along for the grasp");
          }
        }
        break;
      case Mode::Stop:
        if (o.d_rel > p_.d_stop_m + p_.stop_band_m) {
          ++c_.stops_abandoned;
          enter(Mode::Approach, t, "the robot moved away during the stop");
        } else if (to_seconds(t - dwell_since_) >= p_.grasp_dwell_s) {
          ++c_.grasps;
          no_grasp_until_ = t + from_seconds(p_.cooldown_s);
          enter(Mode::Withdraw, t, "grasp done: withdrawing, the robot drives on");
        }
        break;
      case Mode::Feed:
        if (!scope) {
          ++c_.stops_abandoned;
          enter(Mode::OutOfScope, t, scope_reason_ + " during the feed");
        } else {
          if (!dwell_since_ && std::fabs(arm_->ee_position.z() - (g.z() + p_.grasp_height_m)) < 0.01) dwell_since_ = t;
          if (dwell_since_ && to_seconds(t - dwell_since_) >= p_.grasp_dwell_s) {
            ++c_.grasps;
            no_grasp_until_ = t + from_seconds(p_.cooldown_s);
            enter(Mode::Withdraw, t, "grasp done on the move: withdrawing");
          }
        }
        break;
      case Mode::Withdraw:
        if (!scope)
          enter(Mode::OutOfScope, t, scope_reason_);
        else if (height_ >= p_.hover_height_m - 1e-6 || planar_)
          enter(Mode::Approach, t, "withdrawn: following");
        break;
    }
  }

  // the setpoint's target
  bool hold = false;
  Eigen::Vector3d target = x_, v_ff = Eigen::Vector3d::Zero();
  const Eigen::Vector3d led = g + v_robot * p_.lead_s;
  auto rise = [&] { height_ = std::min(p_.hover_height_m, height_ + p_.descend_speed_mps * dt); };
  auto descend_to = [&](double h) { height_ = std::max(h, height_ - p_.descend_speed_mps * dt); };
  switch (mode_) {
    case Mode::Failsafe:
    case Mode::OutOfScope:
      hold = true;
      break;
    case Mode::Approach: {
      const double err = (x_.head<2>() - led.head<2>()).norm();
      if (err < p_.align_m && t >= no_grasp_until_)
        descend_to(p_.grasp_height_m);
      else if (err > p_.align_m + 0.02 || t < no_grasp_until_)
        rise();
      target = led;
      v_ff = v_robot;
      break;
    }
    case Mode::Stop:
      target = rest_;
      break;
    case Mode::Feed:
      descend_to(p_.grasp_height_m);
      target = led;
      v_ff = v_robot;
      break;
    case Mode::Withdraw:
      rise();
      target = led;
      v_ff = v_robot;
      break;
  }
  if (planar_) {
    height_ = 0;
    target.z() = 0;
  } else {
    target.z() = g.z() + height_;
  }
  if (hold) target = x_;

  // speed- and acceleration-limited setpoint
  Eigen::Vector3d v_des = hold ? Eigen::Vector3d::Zero() : Eigen::Vector3d(v_ff + p_.gain * (target - x_));
  if (mode_ == Mode::Stop) {
    // brake onto the rest point at a constant deceleration: still in finite time, no slow tail
    const Eigen::Vector3d e = target - x_;
    const double d = e.norm();
    // (linear in the last millimetres, so that the discrete steps settle instead of chattering)
    const double speed = std::min(std::sqrt(2 * 0.8 * p_.max_accel_mps2 * d), 20.0 * d);
    v_des = d > 1e-12 ? Eigen::Vector3d(e / d * speed) : Eigen::Vector3d::Zero();
  }
  if (v_des.norm() > p_.max_speed_mps) v_des *= p_.max_speed_mps / v_des.norm();
  if (!hold) v_des = around_axis(v_des, target);
  Eigen::Vector3d dv = v_des - v_;
  const double dv_max = p_.max_accel_mps2 * dt;
  if (dv.norm() > dv_max) dv *= dv_max / dv.norm();
  const Eigen::Vector3d x_before = x_;
  v_ += dv;
  x_ += v_ * dt;
  keep_off_axis();

  // joints
  IkResult ik;
  auto q = kin_.nearest(target_pose_B(x_), q_cmd_, &ik);
  if (q && dt > 0) {
    // A Cartesian step within its own limits can still ask more of a joint than it has (round the
    // base axis, the base turns fastest): shorten the step to what every joint can follow.
    const double s = joint_feasible_share(*q, dt);
    if (s < 1) {
      x_ = x_before + s * (x_ - x_before);
      v_ = (x_ - x_before) / dt;
      q = kin_.nearest(target_pose_B(x_), q_cmd_, &ik);
    }
  }
  bool too_fast = false;
  if (q && dt > 0) {
    // near a singularity a small Cartesian step needs a large joint step
    const Eigen::ArrayXd step = (*q - q_cmd_).array().abs();
    too_fast = (step > 2.0 * kin_.limits().max_speed.array() * dt + 1e-9).any();
  }
  if (!q || ik.singular || too_fast) {
    x_ = x_before;
    v_.setZero();
    const bool singular = q && (ik.singular || too_fast);
    if (mode_ != Mode::Failsafe) ++(singular ? c_.failsafe_singular : c_.failsafe_unreachable);
    enter(Mode::Failsafe, t, singular ? "singularity near the target" : "target unreachable: " + ik.reason);
  } else {
    qd_cmd_ = dt > 0 ? Eigen::VectorXd((*q - q_cmd_) / dt) : Eigen::VectorXd::Zero(q->size());
    q_cmd_ = *q;
  }

  o.mode = mode_;
  o.reason = reason_;
  o.mobile_stop = mode_ == Mode::Stop || mode_ == Mode::Failsafe;
  o.grasps = static_cast<int32_t>(c_.grasps);
  o.has_command = true;
  o.q_command = q_cmd_;
  o.target = x_;
  return o;
}

}  // namespace tandem::arm_control
