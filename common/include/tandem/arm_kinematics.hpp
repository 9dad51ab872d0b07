#pragma once
// Arm kinematics shared by the arm simulator, the arm controller and the eye-in-hand camera pose:
// a UR e-series arm (standard DH, closed-form IK with up to 8 solutions, Hawkins 2013) and the
// paper's planar two-link arm (Figs. 2-3). T_B_E = flange E in the arm base B (DESIGN.md frames).
#include <tandem/config.hpp>

#include <Eigen/Geometry>

#include <array>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace tandem {

struct JointLimits {
  Eigen::VectorXd lower, upper, max_speed, max_accel;  // rad, rad, rad/s, rad/s^2
};

struct IkResult {
  std::vector<Eigen::VectorXd> solutions;  // every valid solution, within the limits, each angle the 2*pi
                                           // representative nearest the seed that the limits allow
  bool reachable = false;                  // false: no solution at all (reason says why)
  bool singular = false;                   // a returned solution is at (or within kSingularTol of) a singularity
  std::string reason;                      // "" or why unreachable, or which singularity
};

// Why a target has no solution.
enum class IkFailure { None, OutOfReach, TooClose, OutsideLimits, NonFinite };
const char* describe(IkFailure f);

// Singularity kinds (bit flags in IkSolutions::singular).
constexpr unsigned kWristSingular = 1, kShoulderSingular = 2, kElbowSingular = 4;
// A target counts as singular within this: |sin q5| (wrist), |sin q3| (elbow, also the two-link's
// |sin q2|), and the wrist centre's distance in m from the plane of axes 1-2 (shoulder).
constexpr double kSingularTol = 1e-3;

// The allocation-free form of IkResult, for hot loops (a 500 Hz controller, nearest()).
struct IkSolutions {
  static constexpr int kMaxSolutions = 8, kMaxDof = 6;
  std::array<std::array<double, kMaxDof>, kMaxSolutions> q{};  // first `count` rows, first dof() entries
  int count = 0;
  unsigned singular = 0;  // kWristSingular | kShoulderSingular | kElbowSingular
  IkFailure failure = IkFailure::None;
};

class ArmKinematics {
 public:
  virtual ~ArmKinematics() = default;
  virtual int dof() const = 0;
  virtual std::string name() const = 0;
  // T_B_E: the tool flange in the arm base frame B. Throws std::invalid_argument on a wrong size.
  virtual Eigen::Isometry3d forward(const Eigen::VectorXd& q) const = 0;
  // Every solution for T_B_E into `out`, no allocation. `seed` = current joints (dof() entries): it
  // gives the undetermined angle at a singularity and picks each angle's 2*pi representative.
  virtual void solve(const Eigen::Isometry3d& T_B_E, const Eigen::VectorXd& seed, IkSolutions& out) const = 0;
  // The same as an IkResult (allocates; solve() with the rows copied). Singularities are reported,
  // never thrown.
  virtual IkResult inverse(const Eigen::Isometry3d& T_B_E, const Eigen::VectorXd& seed) const;
  // The solution nearest `current` (Euclidean over the joints; with the representatives chosen nearest
  // `current` that is the angle-wrapped distance where the limits allow), or nothing (why: details->reason).
  std::optional<Eigen::VectorXd> nearest(const Eigen::Isometry3d& T_B_E, const Eigen::VectorXd& current,
                                         IkResult* details = nullptr) const;
  bool within_limits(const Eigen::VectorXd& q) const;
  const JointLimits& limits() const { return limits_; }

 protected:
  // Throws std::invalid_argument unless every limit vector has `dof` entries, lower < upper, speeds
  // and accelerations > 0.
  ArmKinematics(const JointLimits& limits, int dof);
  // The representative theta + 2*pi*k within [lower, upper] of joint j nearest seed; false if none.
  bool pick(int j, double theta, double seed, double* out) const;
  // Appends theta (representatives picked) unless outside the limits (false) or, if may_coincide (a
  // branch degenerates), a duplicate of one already there (true).
  bool add_solution(const double* theta, const Eigen::VectorXd& seed, IkSolutions& out, bool may_coincide) const;
  void check_size(const Eigen::VectorXd& v, const char* what) const;

  JointLimits limits_;
  std::array<double, IkSolutions::kMaxDof> lo_{}, hi_{};  // limits_ as plain arrays for the hot path
};

// Standard DH per joint (T_i = Rot_z(q_i) Trans_z(d_i) Trans_x(a_i) Rot_x(alpha_i)).
struct DhTable {
  std::array<double, 6> d, a, alpha;  // m, m, rad
};
DhTable ur10e_dh();  // Universal Robots' published UR10e table

// UR e-series with standard DH. The closed form needs UR's structure: alpha = (pi/2, 0, 0, pi/2,
// -pi/2, 0) (to 1e-6 rad, then taken as exact), a1 = a4 = a5 = a6 = 0 and d2 = d3 = 0 (to 1e-9 m);
// anything else throws std::invalid_argument.
std::unique_ptr<ArmKinematics> make_ur_arm(const std::array<double, 6>& d, const std::array<double, 6>& a,
                                           const std::array<double, 6>& alpha, const JointLimits& limits,
                                           const std::string& name = "ur");
std::unique_ptr<ArmKinematics> make_ur10e(const JointLimits& limits);
// +-2*pi each; 120 deg/s base and shoulder, 180 deg/s elbow and wrists (UR10e data sheet); 1.4 rad/s^2
// each: UR publishes no joint acceleration limit (the arm is torque-limited), so this is an assumption,
// URScript's movej default acceleration, reachable with full payload.
JointLimits ur10e_limits();

// The planar two-link arm: joints about B's z, links in B's x-y plane; flange at
// (l1 c1 + l2 c12, l1 s1 + l2 s12, 0), orientation Rot_z(q1 + q2). Its IK matches the target's x-y
// position only (z and orientation are ignored): 2 solutions (elbow up/down), none beyond l1 + l2
// or inside |l1 - l2|.
std::unique_ptr<ArmKinematics> make_two_link_arm(double l1, double l2, const JointLimits& limits);

// {position: [x, y, z] m, orientation: [w, x, y, z] unit quaternion} (the shape cell_geometry's
// parse_transform reads, without its OpenCV dependency).
Eigen::Isometry3d parse_isometry(const Config& c);

// The profile section `arm_model` (arm simulator and controller):
//   model: ur10e | two_link
//   T_U_B: {position, orientation}
//   ur10e: {d: [6], a: [6], alpha: [6]}
//   two_link: {l1_m, l2_m}
//   joint_lower, joint_upper, max_joint_speed, max_joint_accel: [dof of the model]
// Both model sections are read and checked; only the chosen one builds the kinematics. Finishes the
// section (strict: unknown keys are errors).
struct ArmModel {
  std::unique_ptr<ArmKinematics> kinematics;
  Eigen::Isometry3d T_U_B = Eigen::Isometry3d::Identity();
};
ArmModel parse_arm_model(const Config& section);

}  // namespace tandem
