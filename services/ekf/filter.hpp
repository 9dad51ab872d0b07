#pragma once
// The backup-stage EKF of the paper (Sect. 4.1): state [x, y, vx, vy] in U; prediction with
// the IMU acceleration rotated from body to U as control input (eq. 10); correction with
// ultrasonic positions (eq. 12); covariance eq. 14-23 (Joseph form for the update). Start-up
// calibration of the accelerometer bias and Q (eq. 7, 9) from stationary samples and of R
// (eq. 8) from stationary fixes. Outlier gating (paper rule or Mahalanobis), stale-fix
// rejection, re-acquisition, and latency compensation by re-propagating a short history.
// Pure and deterministic: every input carries its utime.
#include "outlier_gate.hpp"

#include <tandem/time.hpp>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <array>
#include <deque>
#include <optional>
#include <vector>

namespace tandem::ekf {

struct EkfParams {
  // start-up calibration (eq. 7, 9)
  int calibration_samples = 400;          // stationary IMU samples for bias and sigma_a
  double stationary_accel_std_max = 0.1;  // m/s^2: a noisier window means "moving", start again
  // m: fixes of the window whose robust spread (1.4826 MAD per axis) exceeds this mean "moving"
  // too: a robot cruising at constant speed has a quiet accelerometer
  double stationary_fix_sigma_max = 0.02;
  double calibration_timeout_s = 30;      // then fall back to the configured bias and sigma
  Eigen::Vector3d fallback_bias{0, 0, 0};  // m/s^2, body
  double fallback_accel_sigma = 0.05;     // m/s^2
  double gravity = 9.80665;
  // process noise: sigma_a used = max(q_scale * calibrated sigma_a, q_sigma_min)
  double q_scale = 1.0;
  double q_sigma_min = 0.05;  // m/s^2
  // measurement noise (eq. 8)
  bool r_from_calibration = true;
  double r_sigma = 0.007;      // m, used when not from calibration (or too few fixes)
  double r_sigma_min = 0.003;  // m, floor for the calibrated value
  int min_calibration_fixes = 5;
  double initial_velocity_sigma = 0.05;  // m/s
  GateParams gate;
  bool latency_compensation = true;
  double history_s = 1.0;        // s of IMU history kept for late fixes
  double max_imu_gap_s = 0.1;    // s: a longer gap is bridged without acceleration
  double fix_timeout_s = 2.0;    // s without an accepted fix: DEAD_RECKONING
  double yaw_offset = 0.0;       // rad, IMU yaw reference minus U's
};

struct ImuSample {
  Utime utime = 0;
  Eigen::Vector3d accel_body = Eigen::Vector3d::Zero();  // m/s^2, raw
  Eigen::Vector3d gyro_body = Eigen::Vector3d::Zero();   // rad/s, raw
  std::optional<Eigen::Quaterniond> orientation;        // body -> IMU yaw reference
};

struct Fix {
  Utime utime = 0;  // measurement time
  Eigen::Vector2d z = Eigen::Vector2d::Zero();  // m, in U
};

enum class FixVerdict { Calibrating, Initialised, Accepted, RejectedOutlier, RejectedStale, RejectedLate, Reacquired };
enum class Phase { Calibrating, Running, DeadReckoning };

struct Counters {
  int32_t accepted = 0, rejected_outlier = 0, rejected_stale = 0, rejected_late = 0, reacquisitions = 0;
  int64_t imu_gaps = 0, calibration_restarts = 0, calibrations_restored = 0;
  bool calibration_fallback = false;
};

// Median and 1.4826 * MAD per axis of a set of fixes (robust to a few outliers).
Eigen::Vector2d robust_centre(const std::vector<Fix>& fixes);
Eigen::Vector2d robust_sigma(const std::vector<Fix>& fixes);

// What start-up calibration found; a restarted service can take it up again.
struct Calibration {
  Utime utime = 0;  // when it was made (IMU time)
  Eigen::Vector3d accel_bias = Eigen::Vector3d::Zero(), gyro_bias = Eigen::Vector3d::Zero();  // body
  Eigen::Vector2d accel_sigma = Eigen::Vector2d::Constant(0.05);  // m/s^2
  Eigen::Vector2d fix_sigma = Eigen::Vector2d::Constant(0.007);   // m
};

class EkfFilter {
 public:
  using Vec4 = Eigen::Matrix<double, 4, 1>;
  using Mat4 = Eigen::Matrix<double, 4, 4>;

  explicit EkfFilter(const EkfParams& p);

  // Predicts to the sample's time. False (and nothing changes) if utime does not increase.
  bool on_imu(const ImuSample& s);
  FixVerdict on_fix(const Fix& f);

  Phase phase() const;
  Utime time() const { return t_; }
  const Vec4& state() const { return x_; }
  const Mat4& covariance() const { return P_; }
  const Counters& counters() const { return c_; }
  const Eigen::Vector3d& bias() const { return bias_; }
  Eigen::Vector2d accel_sigma() const { return sigma_a_; }
  Eigen::Matrix2d measurement_noise() const { return R_; }
  Utime last_fix_utime() const { return last_accepted_ ? last_accepted_->utime : 0; }
  // Calibration result once calibrated (to persist it), and starting from a stored one: no
  // stationary window needed, the first fix sets the position.
  std::optional<Calibration> calibration() const;
  void preset_calibration(const Calibration& c);
  // Sets the state directly (tests: a known initial error).
  void set_state(const Vec4& x) { x_ = x; }
  // Widens the position covariance to sigma (m) — an uncertain start.
  void inflate_position(double sigma) {
    P_.topLeftCorner<2, 2>() = Eigen::Matrix2d::Identity() * sigma * sigma;
    P_.topRightCorner<2, 2>().setZero();
    P_.bottomLeftCorner<2, 2>().setZero();
  }

 private:
  struct Entry {
    Utime utime;
    Eigen::Vector2d a;  // control input over (previous entry, this entry], m/s^2 in U
    Vec4 x;
    Mat4 P;
  };
  void calibrate(const ImuSample& s, const Eigen::Vector3d& f_minus_g, const Eigen::Quaterniond& q);
  void finish_calibration(bool fallback);
  void set_process_noise();
  Eigen::Quaterniond orientation_of(const ImuSample& s, double dt);
  Eigen::Vector2d control(const ImuSample& s, const Eigen::Quaterniond& q) const;
  void predict(Vec4& x, Mat4& P, double dt, const Eigen::Vector2d& a) const;
  void correct(Vec4& x, Mat4& P, const Eigen::Vector2d& z) const;
  bool gate(const Vec4& x, const Mat4& P, const Fix& f) const;
  FixVerdict apply_now(const Fix& f);
  FixVerdict apply_late(const Fix& f);
  FixVerdict rejected(const Fix& f);
  void accept(const Fix& f);

  EkfParams p_;
  Reacquirer reacq_;
  bool calibrated_ = false, have_position_ = false, have_time_ = false;
  Utime t_ = 0, calib_start_ = 0, calibrated_at_ = 0;
  Vec4 x_ = Vec4::Zero();
  Mat4 P_ = Mat4::Identity();
  Eigen::Vector3d bias_ = Eigen::Vector3d::Zero(), gyro_bias_ = Eigen::Vector3d::Zero();
  Eigen::Vector2d sigma_a_{0.05, 0.05};
  Eigen::Matrix2d Q_ = Eigen::Matrix2d::Identity(), R_ = Eigen::Matrix2d::Identity();
  double yaw_ = 0;  // integrated from the gyro when the IMU has no orientation
  // calibration accumulators
  int n_ = 0;
  Eigen::Vector3d sum_f_ = Eigen::Vector3d::Zero(), sum_f2_ = Eigen::Vector3d::Zero(), sum_g_ = Eigen::Vector3d::Zero();
  std::vector<Fix> calib_fixes_;
  std::deque<Entry> history_;
  std::deque<Fix> applied_;  // accepted fixes inside the history window
  std::optional<LastAccepted> last_accepted_;
  std::optional<Fix> last_received_;
  Counters c_;
};

}  // namespace tandem::ekf
