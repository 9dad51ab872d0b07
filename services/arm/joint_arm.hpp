#pragma once
// The arm simulator (`arm.source: sim`): every joint tracks the commanded position (ARM_COMMAND)
// with the arm's joint speed and acceleration limits, as a position-controlled industrial arm
// does; the end-effector pose comes from forward kinematics. Pure: time comes in as an argument.
#include <tandem/arm_kinematics.hpp>
#include <tandem/time.hpp>

#include <Eigen/Core>

namespace tandem::arm {

struct JointArmParams {
  double gain = 20.0;              // 1/s: position error -> velocity, on top of the command's own rate
  double command_timeout_s = 0.1;  // an older command: brake to a standstill where the arm is
};

class JointArm {
 public:
  JointArm(const ArmKinematics& kin, const JointArmParams& p, const Eigen::VectorXd& q0, Utime t0);
  // A joint target at utime t (rad). False (ignored) if it has the wrong size or is outside the limits.
  bool command(Utime t, const Eigen::VectorXd& q_target);
  // Integrates to time t (small internal steps).
  void advance_to(Utime t);
  const Eigen::VectorXd& q() const { return q_; }
  const Eigen::VectorXd& qd() const { return qd_; }
  Eigen::Isometry3d T_B_E() const { return kin_.forward(q_); }
  Utime time() const { return t_; }

 private:
  void step(double dt);
  const ArmKinematics& kin_;
  JointArmParams p_;
  Eigen::VectorXd q_, qd_, target_, target_rate_;
  Utime t_, target_utime_ = 0;
};

}  // namespace tandem::arm
