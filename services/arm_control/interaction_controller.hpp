#pragma once
// The interaction mode of Sect. 3.1 and the grasp cycle. From the robot's position
// (ROBOT_POSITION) and the arm's state (ARM_STATE): d_rel (eq. 1) between the end-effector and
// the robot's grasp point, and
//   OUT_OF_SCOPE  the robot is beyond the configured workspace: the arm holds still;
//   APPROACH      in scope, d_rel > d_stop: the end-effector hovers above the robot (target led by
//                 the robot's velocity), Cartesian speed and acceleration limited, then descends
//                 once it is aligned;
//   STOP          d_rel <= d_stop: both stop (MOBILE_COMMAND stop) for the grasp dwell;
//   WITHDRAW      the arm rises again while the robot drives on; a cool-down before the next grasp;
//   FEED          non-stop feeding (beyond the paper, its future work): the robot never stops, the
//                 arm descends onto it and rides along through the dwell;
//   FAILSAFE      no fresh position, source NONE, an unreachable target or a singularity: the arm
//                 holds and the robot stops, until positions are fresh again.
// Hysteresis bands on the scope radius and on d_stop. Each cycle's output is an end-effector
// setpoint in U and its joints by IK (nearest the previous command). Pure: time comes with inputs.
#include <tandem/arm_kinematics.hpp>
#include <tandem/time.hpp>

#include <Eigen/Geometry>

#include <cstdint>
#include <optional>
#include <string>

namespace tandem::arm_control {

enum class Mode : int8_t { OutOfScope = 0, Approach = 1, Stop = 2, Failsafe = 3, Withdraw = 4, Feed = 5 };
const char* to_string(Mode m);

enum class Feeding { Stop, NonStop };

struct InteractionParams {
  Feeding feeding = Feeding::Stop;
  double grasp_point_z_m = 0.19;    // the part on the robot's top plate, above the robot origin M
  double hover_height_m = 0.50;     // end-effector above the grasp point while following
  double align_m = 0.03;            // horizontal error under which the arm descends from the hover
  double descend_speed_mps = 0.08;  // vertical speed of the descent and the withdrawal
  double d_stop_m = 0.35;           // eq. 1: both stop at or below this d_rel
  double stop_band_m = 0.03;        // STOP is abandoned only above d_stop + band (hysteresis)
  double grasp_height_m = 0.30;     // non-stop feeding: end-effector above the grasp point for the grasp
  double grasp_dwell_s = 2.0;
  double cooldown_s = 6.0;       // after a grasp, before the next descent
  double scope_radius_m = 1.05;  // workspace: horizontal distance of the grasp point from B's z axis
  double scope_min_radius_m = 0.35;
  double scope_band_m = 0.03;          // hysteresis of both radii
  double setpoint_min_radius_m = 0.2;  // the setpoint goes around the base axis, not through it
  double lead_s = 0.15;                // aim ahead by the robot's velocity times this
  double gain = 3.0;                   // 1/s, setpoint towards its target
  double max_speed_mps = 0.5;          // Cartesian limits of the setpoint
  double max_accel_mps2 = 1.0;
  double robot_decel_mps2 = 0.2;    // the robot's braking, to put the end-effector where it comes to rest
  double position_timeout_s = 0.3;  // an older ROBOT_POSITION is stale
  double failsafe_min_s = 0.5;      // a fail-safe lasts at least this long (no chatter)
  double yaw = 0;                   // rad, end-effector yaw in U (the tool points down)
};

struct RobotInput {
  Utime utime = 0;
  bool valid = false;                 // source != NONE
  Eigen::Vector3d position{0, 0, 0};  // m, robot origin M in U
  Eigen::Vector3d velocity{0, 0, 0};  // m/s, U
};

struct ArmInput {
  Utime utime = 0;
  Eigen::VectorXd q;                     // rad
  Eigen::Vector3d ee_position{0, 0, 0};  // m, E in U
};

struct ControlOutput {
  Utime utime = 0;
  Mode mode = Mode::Failsafe;
  double d_rel = 0;  // m (NaN when unknown)
  bool mobile_stop = true;
  std::string reason;
  int32_t grasps = 0;
  bool has_command = false;         // false until the arm's state is known
  Eigen::VectorXd q_command;        // rad
  Eigen::Vector3d target{0, 0, 0};  // m, end-effector setpoint in U
};

struct InteractionCounters {
  int64_t failsafe_stale = 0, failsafe_none = 0, failsafe_unreachable = 0, failsafe_singular = 0, failsafe_no_arm = 0;
  int64_t grasps = 0, stops = 0, feeds = 0, stops_abandoned = 0, mode_changes = 0;
};

class InteractionController {
 public:
  InteractionController(const InteractionParams& p, const ArmKinematics& kin, const Eigen::Isometry3d& T_U_B);
  void on_robot(const RobotInput& r);
  void on_arm(const ArmInput& a);
  // One control cycle at host time t.
  ControlOutput tick(Utime t);
  Mode mode() const { return mode_; }
  const InteractionCounters& counters() const { return c_; }

 private:
  void enter(Mode m, Utime t, const std::string& reason);
  bool in_scope(const Eigen::Vector3d& grasp_point);
  Eigen::Isometry3d target_pose_B(const Eigen::Vector3d& p_U) const;
  void keep_off_axis();
  double joint_feasible_share(const Eigen::VectorXd& q, double dt) const;
  Eigen::Vector3d around_axis(const Eigen::Vector3d& v_U, const Eigen::Vector3d& target_U) const;

  InteractionParams p_;
  const ArmKinematics& kin_;
  Eigen::Isometry3d T_U_B_, T_B_U_;
  bool planar_;  // the two-link arm: its IK matches x-y only
  InteractionCounters c_;

  std::optional<RobotInput> robot_;
  std::optional<ArmInput> arm_;
  Mode mode_ = Mode::Failsafe;
  std::string reason_ = "starting: no ARM_STATE yet";
  Utime mode_since_ = 0, last_tick_ = 0, no_grasp_until_ = 0;
  bool scope_ = false;
  std::string scope_reason_;
  // the Cartesian setpoint and its velocity, U
  bool have_setpoint_ = false;
  Eigen::Vector3d x_{0, 0, 0}, v_{0, 0, 0};
  double height_ = 0;  // end-effector above the grasp point being aimed for
  Eigen::VectorXd q_cmd_, qd_cmd_;
  Utime dwell_since_ = 0;
  Eigen::Vector3d rest_{0, 0, 0};  // STOP: where the end-effector holds
};

}  // namespace tandem::arm_control
