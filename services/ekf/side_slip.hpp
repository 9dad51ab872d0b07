#pragma once
// Whether the robot obeys the no-side-slip constraint, and how the IMU sits on it, learned from
// the fixes alone before the filter relies on it. A differential-drive robot (the paper's,
// Sect. 3) moves along its forward axis; the IMU (in the hedgehog) may be mounted turned by an
// angle on it, and sit ahead of the wheels' axis by a lever, where it slides sideways in turns.
// In the IMU's frame the velocity then obeys  v_lat = a v_fwd + l w  (a = tan of the angle the
// travel makes with the IMU's forward axis, l the lever, w the yaw rate; the IMU's axes as its
// orientation turned by the filter's yaw error estimate give them). Each accepted fix is paired
// with one ~1 s older: the chord between them over the time is the mean velocity, resolved on
// the IMU's mean axes over the pair (from the integral of its forward axis, exact however the
// path curves while the speed holds). A weighted least-squares fit of (a, l), with priors and
// forgetting at fit_memory_s, gives the mounting;
// each new pair is first tested against the fit it did not take part in, and the squares of
// those normalised residuals (chi^2, 1 dof) are averaged over the last `windows` pairs. The
// constraint is verified when that mean is at most `on_nis` and the fit is tight and plausible,
// and withdrawn above `off_nis` (a holonomic base, a robot pushed sideways); after
// `max_withdrawals` it stays withdrawn: a base that moved along its axis for a while and then did
// not is not one that cannot slide. Pure: every input carries its time.
#include <tandem/time.hpp>

#include <Eigen/Core>

#include <deque>

namespace tandem::ekf {

struct SideSlipParams {
  double sigma = 0.005;           // m/s, what the constraint leaves (wheel slip, a bumpy floor)
  int windows = 30;               // pairs the residual test averages
  double on_nis = 2.0;            // mean chi^2 (1 dof) at or below this: verified
  double off_nis = 4.0;           // above this: withdrawn
  int recent_pairs = 5;           // or the mean of the newest this many above 2 off_nis (a sudden change)
  double pair_min_s = 0.8;        // s between the fixes of a pair
  double pair_max_s = 1.6;        // s
  double min_chord_sigmas = 4;    // a pair counts only when it moved this many fix sigmas (a stand says nothing)
  double max_slope = 0.5;         // |a| beyond this (a mounting turned more than ~27 deg) is not learned
  double max_lever = 0.3;         // m
  double fit_slope_sigma = 0.03;  // the fit's sigma of a must be below this to be verified
  double fit_memory_s = 60;       // s: the fit forgets older pairs at this time constant (a yaw reference that drifts)
  int max_withdrawals = 1;        // a robot caught sliding this often is not verified again (until a restart)
  // the fit's priors (zero mean): a robot that never turns leaves the lever at its prior, and the
  // constraint then weighs little in turns
  double prior_slope_sigma = 0.2;
  double prior_lever_sigma = 0.1;  // m
};

// The mounting as learned: lateral = slope * forward + lever * yaw rate (IMU frame, m/s).
struct SideSlipModel {
  double slope = 0, lever = 0;
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();  // of (slope, lever)
};

class SideSlipCheck {
 public:
  explicit SideSlipCheck(const SideSlipParams& p);
  // An accepted fix: z (m, U) with its noise R (m^2), and the integrals up to the fix's time of
  // the IMU's forward unit axis in U (s) and of its yaw rate (rad), from any fixed start.
  void add(Utime t, const Eigen::Vector2d& z, const Eigen::Matrix2d& R, const Eigen::Vector2d& forward_integral,
           double yaw_integral);
  // The fixes no longer lie on one trajectory (a kidnap, a re-acquisition): pairs start anew.
  void break_track() { fixes_.clear(); }
  bool verified() const { return verified_; }
  // The filter turned fixes away in a row while relying on the constraint: it is not applied
  // again until `windows` fresh pairs (from fixes accepted without it) agree with the fit.
  void suspend() {
    suspended_ = true;
    fresh_ = 0;
  }
  bool applicable() const { return verified_ && !suspended_; }
  // withdrawn from outside (the filter's guard): as a withdrawal of its own
  void withdraw() {
    if (verified_) ++withdrawals_;
    verified_ = false;
  }
  const SideSlipModel& model() const { return model_; }
  double mean_nis() const { return nis_.empty() ? 0 : nis_sum_ / static_cast<double>(nis_.size()); }
  // (m/s)^2: the mean squared lateral residual of the same pairs (how far off the constraint is)
  double residual_var() const { return nis_.empty() ? 0 : residual2_sum_ / static_cast<double>(nis_.size()); }
  int64_t pairs() const { return pairs_; }
  int64_t withdrawals() const { return withdrawals_; }

 private:
  struct Seen {
    Utime t;
    Eigen::Vector2d z, forward_integral;
    double yaw_integral;
  };
  bool fit_ok() const;
  SideSlipParams p_;
  std::deque<Seen> fixes_;
  std::deque<std::pair<double, double>> nis_;  // the last `windows` pairs' residual chi^2 and squared residual
  double nis_sum_ = 0, residual2_sum_ = 0;
  Eigen::Matrix2d prior_, A_;  // the priors' information; normal equations of the fit, from the priors on
  Eigen::Vector2d b_ = Eigen::Vector2d::Zero();
  SideSlipModel model_;
  int64_t pairs_ = 0, withdrawals_ = 0;
  Utime last_pair_ = 0;
  bool verified_ = false, suspended_ = false;
  int fresh_ = 0;  // pairs since the suspension
};

}  // namespace tandem::ekf
