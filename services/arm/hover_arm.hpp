#pragma once
// Stand-in arm (`arm.source: hover`) until the joint-level arm simulator lands: a Cartesian
// end-effector that hovers the eye-in-hand camera above the robot it is told about
// (ROBOT_POSITION), with a lag and speed/acceleration limits, looking straight down; it holds
// its home pose until it knows where the robot is. Pure: inputs carry their utime.
#include <tandem/time.hpp>

#include <Eigen/Geometry>

#include <optional>

namespace tandem::arm {

struct HoverParams {
  Eigen::Vector3d home{0.8, -0.8, 0.7};  // m, U: end-effector before any robot position
  double height_m = 0.45;                // m, camera above the marker
  double lead_s = 0.3;                   // s, target leads the robot by its velocity times this
  double gain = 3.0;                     // 1/s, proportional approach to the target
  double max_speed_mps = 0.5;
  double max_accel_mps2 = 1.5;
  double target_timeout_s = 0.5;                            // an older robot position: hold still
  Eigen::Isometry3d T_E_C = Eigen::Isometry3d::Identity();  // hand-eye
  double marker_height_m = 0.19;                            // marker above the robot origin (T_M_A's z)
};

class HoverArm {
 public:
  explicit HoverArm(const HoverParams& p);
  // A position of the robot origin in U (and its velocity), at utime t.
  void on_robot(Utime t, const Eigen::Vector3d& position, const Eigen::Vector3d& velocity);
  // Advances the end-effector to time t; returns T_U_E.
  Eigen::Isometry3d step(Utime t);
  const Eigen::Vector3d& velocity() const { return v_; }
  // The end-effector pose that puts the camera `height_m` above the marker of a robot at p.
  Eigen::Vector3d hover_target(const Eigen::Vector3d& robot) const;

 private:
  HoverParams p_;
  Eigen::Quaterniond R_U_E_;  // camera looking down
  Eigen::Vector3d x_, v_{0, 0, 0};
  Utime t_ = 0;
  struct Target {
    Utime t;
    Eigen::Vector3d p, v;
  };
  std::optional<Target> target_;
};

}  // namespace tandem::arm
