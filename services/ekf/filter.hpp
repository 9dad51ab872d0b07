#pragma once
// The backup-stage EKF of the paper (Sect. 4.1), extended by the IMU's errors: state
// [x, y, vx, vy, bx, by, dpsi] — position and velocity in U, the horizontal accelerometer bias
// in the body frame and the error of the IMU's yaw reference (both random walks, so a bias that
// wanders, a short start-up calibration and a drifting fused yaw are learned online while the
// robot moves and turns). Prediction with the IMU acceleration (bias removed,
// rotated body -> U) as control input (eq. 10); correction with ultrasonic positions (eq. 12);
// covariance eq. 14-23 (Joseph form for the update). Start-up calibration of the bias and Q
// (eq. 7, 9) from stationary samples, ended early when the robot starts moving; R (eq. 8) from
// the stationary fixes and then adapted online from the innovations (bounded). Outlier gating
// (paper rule or Mahalanobis), stale-fix rejection (also a repeated position with a fresh
// stamp), re-acquisition, covariance inflation when good fixes keep being rejected, and latency
// compensation by re-propagating a short history. Pure and deterministic: every input carries
// its utime.
#include "outlier_gate.hpp"
#include "side_slip.hpp"
#include "track_start.hpp"

#include <tandem/time.hpp>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <algorithm>
#include <deque>
#include <memory>
#include <optional>
#include <utility>
#include <vector>

namespace tandem::ekf {

// A FIFO in one growing ring of slots: push_back and pop_front reuse the slots, so a history of
// ~500-byte entries costs no allocation per sample (std::deque allocated a block for each one).
// The slots are a power of two (16, then doubled), so an index wraps with a mask, not a division.
template <class T>
class Ring {
 public:
  size_t size() const { return size_; }
  bool empty() const { return size_ == 0; }
  void clear() { head_ = size_ = 0; }
  T& operator[](size_t i) { return slots_[(head_ + i) & (slots_.size() - 1)]; }
  const T& operator[](size_t i) const { return slots_[(head_ + i) & (slots_.size() - 1)]; }
  T& front() { return (*this)[0]; }
  const T& front() const { return (*this)[0]; }
  T& back() { return (*this)[size_ - 1]; }
  void pop_front() {
    head_ = (head_ + 1) & (slots_.size() - 1);
    --size_;
  }
  // the slot push_back(v) would fill, for the caller to fill in place (no entry built and copied)
  T& emplace_back() {
    if (size_ == slots_.size()) {  // full: the same entries, in order, in twice the slots
      const size_t n = std::max<size_t>(16, 2 * slots_.size());
      std::vector<T> grown;
      grown.reserve(n);
      for (size_t i = 0; i < size_; ++i) grown.push_back((*this)[i]);
      grown.resize(n);
      slots_.swap(grown);
      head_ = 0;
    }
    ++size_;
    return back();
  }
  void push_back(const T& v) { emplace_back() = v; }

 private:
  std::vector<T> slots_;
  size_t head_ = 0, size_ = 0;
};

// P <- F P F' for the EKF's transition over dt: F = I + dt at (0,2) and (1,3) + G in rows 0-3,
// columns 4-6 (bias and yaw error into position and velocity), where G = [h g; dt g] with
// h = dt^2/2 (constant acceleration over dt: the error's effect on position is h/dt of that on
// velocity). Worked out block by block, with only the blocks F changes: ~120 multiply-adds where
// the dense product takes ~700, the same result to rounding. P must be symmetric (the lower
// blocks are mirrored from the upper ones), as every covariance the filter keeps is.
void propagate_covariance(Eigen::Matrix<double, 7, 7>& P, double dt, double h, const Eigen::Matrix<double, 2, 3>& g);

struct EkfParams {
  // start-up calibration (eq. 7, 9)
  int calibration_samples = 400;  // stationary IMU samples for bias and sigma_a
  // when the robot starts moving earlier, the stationary samples so far are used if at least
  // this many (else the window starts again)
  int calibration_min_samples = 40;
  double stationary_accel_std_max = 0.1;  // m/s^2: a noisier window means "moving", start again
  // m: fixes of the window whose robust spread (1.4826 MAD per axis) exceeds this mean "moving"
  // too: a robot cruising at constant speed has a quiet accelerometer
  double stationary_fix_sigma_max = 0.02;
  double calibration_timeout_s = 30;       // then fall back to the configured bias and sigma
  Eigen::Vector3d fallback_bias{0, 0, 0};  // m/s^2, body
  double fallback_accel_sigma = 0.05;      // m/s^2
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
  double still_velocity_sigma = 0.01;    // m/s, after a calibration window that ran up to the start
  // a known start (a dock, a taught pose): the filter begins there with this sigma after its
  // calibration, not at the calibration fixes' median; the fixes then correct it (Fig. 11)
  std::optional<Eigen::Vector2d> start_position;  // m, U
  double start_sigma = 0.05;                      // m
  // online accelerometer bias (body x, y): random walk density, and its uncertainty at start
  bool estimate_bias = true;
  double bias_walk = 0.001;          // m/s^2 / sqrt(s)
  double bias_sigma_min = 0.003;     // m/s^2, floor of the uncertainty left by calibration
  double bias_sigma_fallback = 0.1;  // m/s^2, without a calibration
  // online yaw error of the IMU's orientation (rotates the measured acceleration)
  bool estimate_yaw = true;
  double yaw_walk = 0.003;   // rad / sqrt(s)
  double yaw_sigma0 = 0.02;  // rad, at start
  // R adapted from the innovations of accepted fixes: a running mean of y y' - H P H' that
  // starts from the start-up R counted as `r_prior_fixes` fixes and forgets at the rate of an
  // `r_window`-fix window (r_sigma is so counted against the calibration's fixes too); one fix
  // can add at most r_term_bound S (an outlier that slipped through cannot open the gate), and
  // the tail of good fixes the gate rejected counts as well (else R is biased low)
  bool adapt_r = true;
  int r_window = 40;
  int r_prior_fixes = 8;
  double r_sigma_max = 0.03;         // m
  double r_settled_ratio = 4;        // adapt only while H P H' <= this * R (after a blackout it says little)
  double r_term_bound = 16;          // one fix's term is at most this * S (per axis)
  double r_rejected_nis_max = 27.6;  // rejected fixes up to this NIS count too (0: accepted fixes only)
  // covariance inflation: when `inflate_after` of the last `inflate_window` gated fixes were
  // rejected, the position covariance grows so that a drifted filter takes good fixes again
  int inflate_window = 6;
  int inflate_after = 3;
  double inflate_max_sigma = 0.015;  // m: no inflation beyond this position sigma
  // m/s added to the velocity's uncertainty on re-acquiring an offset (0: a kidnap moves the robot,
  // not its velocity; a velocity that went wrong shows as a rate and is mended as one)
  double reacquire_velocity_sigma = 0.0;
  // a second re-acquisition within this time: the motion model is wrong (velocity, bias), not
  // only the position; velocity and bias get their start-up uncertainty again
  // (initial_velocity_sigma, bias_sigma_fallback)
  double reacquire_reset_s = 0.0;  // 0: never (on the family it mends some starts and slows some kidnaps)
  // s: how long before its detection a start of motion may have begun (fix latency, a gentle ramp)
  double motion_lookback_s = 0.5;
  // a start not borne out yet (from a line of fixes, told where the robot stands, fewer than
  // three still calibration fixes) is not RUNNING until this many fixes in a row agree with it
  // within confirm_m
  int confirm_fixes = 2;
  double confirm_m = 0.02;
  // a fix with the coordinates of one of the last `stale_memory` fixes is a repeat, whatever its stamp
  int stale_memory = 4;
  // zero-velocity update: while the robot stands (the filter's speed below zupt_speed_max with
  // its uncertainty, and the IMU shows no acceleration or rotation over zupt_window samples),
  // a velocity of zero is a measurement of zupt_sigma. A wheeled robot cruising straight has a
  // quiet IMU too: the speed test tells the two apart.
  bool zupt = true;
  int zupt_window = 20;          // IMU samples
  double zupt_speed_max = 0.01;  // m/s, |v| + 2 sigma_v
  double zupt_accel_max = 0.02;  // m/s^2, |mean acceleration in U| over the window
  double zupt_rate_max = 0.02;   // rad/s, |mean yaw rate| over the window (gyro bias removed)
  double zupt_sigma = 0.002;     // m/s
  // a fix that disagrees with a stand (NIS above zupt_release_nis, and not an outlier beyond
  // r_rejected_nis_max) within zupt_release_s of the last update ends it: no updates for
  // zupt_hold_s, and the velocity's uncertainty grows by initial_velocity_sigma (a gentle start
  // the IMU did not see)
  double zupt_release_nis = 9.21;  // chi^2, 2 dof, p = 0.99
  double zupt_release_s = 1.0;
  double zupt_hold_s = 2.0;
  // no side slip: a wheeled robot does not slide sideways, so the IMU's lateral velocity (its
  // orientation turned by the yaw error state) less what its mounting on the robot gives is a
  // measurement of zero every `lateral_every` IMU samples — once the fixes have shown that the
  // robot moves so and how the IMU sits (SideSlipCheck), and only while they keep showing it
  bool lateral = false;    // off in the code (a robot unknown), on in the sim profile: the README (EKF, no side slip)
                           // says what it gives and where it fails
  int lateral_every = 20;  // IMU samples
  SideSlipParams side_slip;
  // an unconstrained filter runs beside it (twice the EKF's work while it is applied): the
  // constrained position further than chi^2 lateral_guard_chi2 from it (covariance P_shadow - P,
  // plus floor^2) on lateral_guard_after fixes in a row withdraws the constraint, and every
  // withdrawal or suspension takes the unconstrained estimate over
  bool lateral_guard = true;
  double lateral_guard_chi2 = 13.8;  // 2 dof, p = 0.999
  int lateral_guard_after = 2;
  double lateral_guard_floor = 0.001;  // m
  int lateral_suspend_after = 3;
  double lateral_huber_k = 2;  // sigmas: a larger lateral innovation weighs as if its sigma grew with it
  GateParams gate;
  // a start from fixes alone (a restart while the robot drives): a few agreeing on one line
  TrackStartParams track_start;
  bool latency_compensation = true;
  double history_s = 1.0;      // s of IMU history kept for late fixes
  double max_imu_gap_s = 0.1;  // s: a longer gap is bridged without acceleration
  double fix_timeout_s = 2.0;  // s without an accepted fix: DEAD_RECKONING
  double yaw_offset = 0.0;     // rad, IMU yaw reference minus U's
};

struct ImuSample {
  Utime utime = 0;
  Eigen::Vector3d accel_body = Eigen::Vector3d::Zero();  // m/s^2, raw
  Eigen::Vector3d gyro_body = Eigen::Vector3d::Zero();   // rad/s, raw
  std::optional<Eigen::Quaterniond> orientation;         // body -> IMU yaw reference
};

struct Fix {
  Utime utime = 0;                              // measurement time
  Eigen::Vector2d z = Eigen::Vector2d::Zero();  // m, in U
};

enum class FixVerdict { Calibrating, Initialised, Accepted, RejectedOutlier, RejectedStale, RejectedLate, Reacquired };
enum class Phase { Calibrating, Running, DeadReckoning };

struct Counters {
  int32_t accepted = 0, rejected_outlier = 0, rejected_stale = 0, rejected_late = 0, reacquisitions = 0;
  int64_t imu_gaps = 0, calibration_restarts = 0, calibrations_restored = 0, inflations = 0, model_resets = 0;
  int64_t still_updates = 0;          // zero-velocity updates (IMU samples)
  int64_t still_releases = 0;         // stands the fixes contradicted
  int64_t side_slip_updates = 0;      // no-side-slip measurements applied
  int64_t side_slip_withdrawals = 0;  // times the fixes stopped bearing the constraint out
  int64_t side_slip_adoptions = 0;    // times the unconstrained filter beside it took over
  int64_t side_slip_suspensions = 0;  // times fixes rejected in a row suspended it until fresh pairs agree
  bool calibration_fallback = false;
};

// The innovation of the last fix that reached the gate (NIS = y' S^-1 y; a consistent filter
// averages 2 over good fixes).
struct Innovation {
  Utime utime = 0;
  Eigen::Vector2d y = Eigen::Vector2d::Zero();      // m, fix minus predicted position
  Eigen::Matrix2d S = Eigen::Matrix2d::Identity();  // m^2
  double nis = 0;
  bool accepted = false;
};

// Median and 1.4826 * MAD per axis of a set of fixes (robust to a few outliers).
Eigen::Vector2d robust_centre(const std::vector<Fix>& fixes);
Eigen::Vector2d robust_sigma(const std::vector<Fix>& fixes);

// What start-up calibration found; a restarted service can take it up again.
struct Calibration {
  Utime utime = 0;  // when it was made (IMU time)
  Eigen::Vector3d accel_bias = Eigen::Vector3d::Zero(), gyro_bias = Eigen::Vector3d::Zero();  // body
  Eigen::Vector2d accel_sigma = Eigen::Vector2d::Constant(0.05);                              // m/s^2
  Eigen::Vector2d fix_sigma = Eigen::Vector2d::Constant(0.007);                               // m
};

// Owns at most one T; copying the owner copies the T too (a filter's copy never shares the
// unconstrained filter beside it with the original).
template <class T>
class DeepCopy {
 public:
  DeepCopy() = default;
  DeepCopy(const DeepCopy& o) : p_(o.p_ ? std::make_unique<T>(*o.p_) : nullptr) {}
  DeepCopy& operator=(const DeepCopy& o) {
    if (this != &o) p_ = o.p_ ? std::make_unique<T>(*o.p_) : nullptr;
    return *this;
  }
  DeepCopy(DeepCopy&&) noexcept = default;
  DeepCopy& operator=(DeepCopy&&) noexcept = default;
  explicit operator bool() const { return static_cast<bool>(p_); }
  T* operator->() const { return p_.get(); }
  T& operator*() const { return *p_; }
  void reset(std::unique_ptr<T> p = nullptr) { p_ = std::move(p); }
  std::unique_ptr<T> release() { return std::move(p_); }

 private:
  std::unique_ptr<T> p_;
};

class EkfFilter {
 public:
  static constexpr int N = 7;  // x, y, vx, vy, bx, by, dpsi
  using Vec4 = Eigen::Matrix<double, 4, 1>;
  using Mat4 = Eigen::Matrix<double, 4, 4>;
  using VecN = Eigen::Matrix<double, N, 1>;
  using MatN = Eigen::Matrix<double, N, N>;

  explicit EkfFilter(const EkfParams& p);

  // Predicts to the sample's time. False (and nothing changes) if utime does not increase.
  bool on_imu(const ImuSample& s);
  FixVerdict on_fix(const Fix& f);

  Phase phase() const;
  // within Calibrating: the IMU calibration done (or taken up), and a position to start from
  bool calibrated() const { return calibrated_; }
  bool has_position() const { return have_position_; }
  Utime time() const { return t_; }
  // position and velocity (m, m/s in U) and their covariance: what EKF_STATE carries
  Vec4 state() const { return x_.head<4>(); }
  Mat4 covariance() const { return P_.topLeftCorner<4, 4>(); }
  const VecN& full_state() const { return x_; }
  const MatN& full_covariance() const { return P_; }
  const Counters& counters() const { return c_; }
  // the no-side-slip constraint: whether the fixes bear it out (and it is applied), and their mean chi^2
  bool side_slip_verified() const { return p_.lateral && slip_.applicable(); }
  double side_slip_nis() const { return slip_.mean_nis(); }
  const SideSlipModel& side_slip_model() const { return slip_.model(); }
  // accelerometer bias, body frame (m/s^2): x, y as estimated now, z from calibration
  Eigen::Vector3d bias() const { return Eigen::Vector3d(x_[4], x_[5], bias_z_); }
  // rad, estimated error of the IMU's yaw: U's yaw of the body = IMU yaw + this
  double yaw_correction() const { return x_[6]; }
  Eigen::Vector2d accel_sigma() const { return sigma_a_; }
  Eigen::Matrix2d measurement_noise() const { return R_; }
  // Set by each on_fix that reached the gate, empty after one that did not.
  const std::optional<Innovation>& last_innovation() const { return innovation_; }
  Utime last_fix_utime() const { return last_accepted_ ? last_accepted_->utime : 0; }
  // Calibration result once calibrated (to persist it), and starting from a stored one: no
  // stationary window needed, the first fixes that agree on a line start the track.
  std::optional<Calibration> calibration() const;
  void preset_calibration(const Calibration& c);
  // Sets position and velocity directly (tests: a known initial error).
  void set_state(const Vec4& x) { x_.head<4>() = x; }
  // Widens the position covariance to sigma (m) — an uncertain start.
  void inflate_position(double sigma) {
    P_.topRows<2>().setZero();
    P_.leftCols<2>().setZero();
    P_.topLeftCorner<2, 2>() = Eigen::Matrix2d::Identity() * sigma * sigma;
  }

 private:
  struct Entry {
    Utime utime;
    // control over (previous entry, this entry]: a = Rz(dpsi) (c - M b_xy) (m/s^2 in U), M the
    // body -> U rotation's horizontal block; kept apart so a re-run uses the bias and yaw error
    // as corrected since
    Eigen::Vector2d c;
    Eigen::Matrix2d M;
    VecN x;
    MatN P;
    bool still = false;  // a zero-velocity update was applied here (again on a re-run)
    // a no-side-slip update was applied here with this variance ((m/s)^2) and mounting (again on a re-run)
    double lateral_var = 0;
    SideSlipModel lateral_model;
    double rate = 0;  // rad/s, the IMU's yaw rate (gyro bias removed)
    // integrals up to here of the IMU's forward axis in U (s) and of its yaw rate (rad): what
    // the no-side-slip check resolves a pair of fixes on
    Eigen::Vector2d forward_integral = Eigen::Vector2d::Zero();
    double yaw_integral = 0;
    bool widened = false;
    Eigen::Matrix2d widen;  // (m/s)^2 added to the velocity's covariance here (again on a re-run), if widened
  };
  void calibrate(const ImuSample& s, const Eigen::Vector3d& f_minus_g);
  // still: the window ran up to now, so the robot stands (its velocity is known to still_velocity_sigma)
  void finish_calibration(bool fallback, bool still = false);
  // Ends the window at the start of motion: drops the blocks after `motion_from` and, if enough
  // stationary samples are left (and, when the fixes showed the motion, still fixes before it),
  // calibrates from them (true); else false.
  bool finish_before_motion(Utime motion_from, bool seen_in_fixes);
  bool calibration_fixes_moving() const;
  Eigen::Matrix2d calibrated_r() const;  // R from the calibration fixes, weighed against r_sigma
  void set_process_noise();
  void start_at(const Eigen::Vector2d& p, const Eigen::Vector2d& v, const Eigen::Matrix2d& P_pos, bool agreed,
                double velocity_sigma);
  FixVerdict start_from_fixes(const Fix& f);  // feeds the track starter until fixes agree on a line
  void confirm(const Innovation& in);
  Eigen::Quaterniond orientation_of(const ImuSample& s, double dt);
  // returns the acceleration in U it applied, a = Rz(dpsi) (c - M b_xy)
  Eigen::Vector2d predict(VecN& x, MatN& P, double dt, const Eigen::Vector2d& c, const Eigen::Matrix2d& M) const;
  void correct(VecN& x, MatN& P, const Eigen::Vector2d& z) const;
  void correct_still(VecN& x, MatN& P) const;  // velocity measured zero
  // the IMU's lateral velocity, less what the mounting gives (m.slope * forward + m.lever * rate),
  // measured zero with variance var; axes from M (body -> U, horizontal) turned by the yaw error
  void correct_lateral(VecN& x, MatN& P, const Eigen::Matrix2d& M, double rate, const SideSlipModel& m,
                       double var) const;
  // the variance of that measurement now: the constraint's own and the mounting's uncertainty
  double lateral_variance(const VecN& x, const Eigen::Matrix2d& M, double rate, const SideSlipModel& m) const;
  bool standing(const Eigen::Vector2d& a, double yaw_rate);
  // appends a history entry (the state after the control c, M over (previous entry, t])
  void remember(Utime t, const Eigen::Vector2d& c, const Eigen::Matrix2d& M, const VecN& x, const MatN& P, bool still);
  // the IMU's yaw reference -> U, fixed by the configured offset; and the newest orientation with
  // its rotation into U, reused while the IMU reports the same orientation
  Eigen::Quaterniond yaw_offset_q_ = Eigen::Quaterniond::Identity();
  Eigen::Vector4d last_orientation_ = Eigen::Vector4d::Zero();
  Eigen::Matrix3d last_R_U_B_ = Eigen::Matrix3d::Identity();
  bool gate(const VecN& x, const MatN& P, const Fix& f);
  void adapt_noise(const Innovation& in);
  void note_gate(bool accepted);
  FixVerdict apply_now(const Fix& f);
  FixVerdict apply_late(const Fix& f);
  FixVerdict rejected(const Fix& f);
  // forward_integral, yaw_integral: the IMU's at the fix's time (Entry); none for a start from fixes
  void accept(const Fix& f, const std::optional<std::pair<Eigen::Vector2d, double>>& integrals);
  bool is_repeat(const Fix& f) const;

  EkfParams p_;
  Reacquirer reacq_;
  bool calibrated_ = false, have_position_ = false, have_time_ = false;
  int confirmed_ = 0;  // fixes in a row that agreed with a start not yet borne out
  Utime t_ = 0, calib_start_ = 0, calibrated_at_ = 0;
  VecN x_ = VecN::Zero();
  MatN P_ = MatN::Identity();
  double bias_z_ = 0;     // m/s^2, body z, from calibration (not observable from planar fixes)
  double bias_var0_ = 0;  // (m/s^2)^2, bias uncertainty when the position starts
  Eigen::Vector3d gyro_bias_ = Eigen::Vector3d::Zero();
  Eigen::Vector2d sigma_a_{0.05, 0.05};
  Eigen::Matrix2d Q_ = Eigen::Matrix2d::Identity(), R_ = Eigen::Matrix2d::Identity(), R0_ = Eigen::Matrix2d::Identity();
  double yaw_ = 0;  // integrated from the gyro when the IMU has no orientation
  // cos and sin of the yaw error state last asked for: it changes only when a fix corrects it,
  // so most samples reuse them (the same values, so the same results)
  mutable double rz_angle_ = 0, rz_cos_ = 1, rz_sin_ = 0;
  std::pair<double, double> yaw_error_rotation(double angle) const;
  // the IMU's forward and lateral axes in U: its orientation (M's columns) turned by the yaw error
  // state. The no-side-slip measurement never moves that state (its H has no yaw column): else a
  // base sliding sideways could be explained by turning the axes the check resolves pairs on.
  struct ImuAxes {
    Eigen::Vector2d fwd, lat;
  };
  ImuAxes imu_axes(const Eigen::Matrix2d& M, double yaw_error) const;
  Eigen::Vector2d imu_forward(const Eigen::Matrix2d& M, double yaw_error) const;  // imu_axes(…).fwd alone
  // calibration: the accepted stationary window and the block being checked
  int n_ = 0, block_n_ = 0;
  Eigen::Vector3d sum_f_ = Eigen::Vector3d::Zero(), sum_f2_ = Eigen::Vector3d::Zero(), sum_g_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d block_f_ = Eigen::Vector3d::Zero(), block_f2_ = Eigen::Vector3d::Zero(),
                  block_g_ = Eigen::Vector3d::Zero();
  Utime window_end_ = 0;
  // the window's accepted blocks, newest last: a start of motion is noticed late (a gentle ramp
  // looks like bias at first, fixes arrive with latency), so the blocks just before it go too
  struct CalibBlock {
    Utime end = 0;
    int n = 0;
    Eigen::Vector3d f, f2, g;
  };
  std::deque<CalibBlock> calib_blocks_;
  std::vector<Fix> calib_fixes_;
  std::optional<Utime> last_reacquired_;  // IMU time of the last re-acquisition
  // zero-velocity updates: the last one (IMU time), and none before this time (a stand the
  // fixes contradicted: the robot may have started without the IMU noticing)
  Utime last_still_ = 0, still_blocked_until_ = 0;
  void release_still();
  // adds W ((m/s)^2) to the velocity's covariance, now and on every re-run of the history
  void widen_velocity(const Eigen::Matrix2d& W);
  // the no-side-slip constraint is withdrawn or suspended: not re-applied by re-runs, and the
  // velocity gets `var` ((m/s)^2) of room along the lateral axis it held
  void release_side_slip(double var);
  void suspend_side_slip();  // until fresh pairs bear the constraint out again (release_side_slip's room)
  void adopt_shadow();
  void guard_against_shadow();
  FixVerdict on_fix_own(const Fix& f);
  // the same filter without the constraint, run beside it while the constraint is in use
  DeepCopy<EkfFilter> shadow_;
  bool adopt_pending_ = false;
  bool shadow_rejected_ = false;  // the fix being processed: the shadow turned it away too (or re-acquired on it)
  bool track_axes_ = false;       // integrates the IMU's axes without applying the constraint (the shadow)
  int guard_count_ = 0;
  // gated fixes the guard lets pass after a re-acquisition of either filter (see on_fix)
  static constexpr int kGuardSettleFixes = 3;
  int guard_settle_ = 0;
  Ring<Entry> history_;
  std::deque<Fix> applied_;                              // accepted fixes inside the history window
  Eigen::Vector2d r_running_ = Eigen::Vector2d::Zero();  // per axis, mean of y^2 - (H P H') (bounded terms)
  int64_t adapted_fixes_ = 0;
  std::deque<bool> gate_log_;        // recent gate decisions (true = accepted)
  int rejected_in_row_ = 0;          // gated fixes rejected since the last accepted one
  int lateral_rejected_in_row_ = 0;  // gated fixes rejected in a row while the constraint was applicable
  int lateral_count_ = 0;            // IMU samples since the last lateral update
  SideSlipCheck slip_;
  // the IMU's forward axis in U and yaw rate at the newest sample, and their integrals up to it
  Eigen::Vector2d last_forward_ = Eigen::Vector2d::Zero(), forward_integral_ = Eigen::Vector2d::Zero();
  double last_rate_ = 0, yaw_integral_ = 0;
  double dt_imu_ = 0.005;                                      // s, the IMU's sample period (smoothed)
  Eigen::Vector2d calibrated_bias_ = Eigen::Vector2d::Zero();  // m/s^2, body: the calibration's (or stored) bias
  TrackStarter starter_;
  // zero-velocity detection: sums over the last zupt_window samples of acceleration (U) and yaw rate
  Ring<Eigen::Vector3d> still_window_;
  Eigen::Vector3d still_sum_ = Eigen::Vector3d::Zero();
  std::optional<LastAccepted> last_accepted_;
  std::optional<Fix> last_received_;
  std::deque<Eigen::Vector2d> recent_z_;  // coordinates of the last fixes received
  std::optional<Innovation> innovation_;
  Counters c_;
};

}  // namespace tandem::ekf
