#pragma once
// Outlier gates for ultrasonic fixes, and the re-acquisition rule that keeps either gate from
// locking the filter out.
#include <tandem/time.hpp>

#include <Eigen/Core>

#include <algorithm>
#include <deque>
#include <optional>
#include <vector>

namespace tandem::ekf {

enum class GateKind { Paper, Mahalanobis };

struct GateParams {
  GateKind kind = GateKind::Mahalanobis;
  // Paper rule (eq. 16-17), mended: the fix is compared with the last *accepted* fix advanced
  // by the estimated velocity over the time since it; the speed is floored so a stationary
  // robot keeps accepting fixes; the threshold never drops below a noise floor.
  double rho = 1.5;
  double speed_floor_mps = 0.05;
  double min_threshold_m = 0.045;
  // Mahalanobis innovation gate: reject when y' S^-1 y exceeds this chi^2 (2 dof) value.
  // p = 0.9999: a trilaterating system's good fixes have heavier tails than a Gaussian (0.999 turned
  // away 0.7 % of them in the family's worst decile); outliers of 5 cm at S ~ 5 mm score over 100
  double chi2_threshold = 18.42;
  // Re-acquisition: when this many of the last 2 * reacquire_after rejected fixes (within
  // `reacquire_window_s`) have innovations on one line in time through the newest one, the
  // filter is off, not the fixes: it moves to them. Either a constant offset (within
  // `consistency_m` plus `reacquire_max_drift_mps` * dt: a kidnap, a drift during a long
  // blackout) or an offset that grows at a steady rate of at most `reacquire_max_rate_mps`
  // (within `consistency_m`, and one fix more: a velocity that is wrong, e.g. a start that took
  // a moving robot for a still one). Outliers have innovations of random size and direction: they neither
  // form such a run nor break one.
  int reacquire_after = 3;
  double consistency_m = 0.03;
  double reacquire_max_drift_mps = 0.1;
  double reacquire_max_rate_mps = 0.5;  // m/s: a larger velocity error is no velocity of the robot (0: offsets only)
  double reacquire_window_s = 2.0;      // s: rejections older than this are not part of a run
};

struct LastAccepted {
  Utime utime;
  Eigen::Vector2d z;
};

// The paper rule: true = accept. `v` is the filter's velocity estimate at the fix time.
bool paper_gate_accepts(const GateParams& p, const std::optional<LastAccepted>& last, Utime t, const Eigen::Vector2d& z,
                        const Eigen::Vector2d& v);
// Mahalanobis distance squared of innovation y with covariance S.
double mahalanobis2(const Eigen::Vector2d& y, const Eigen::Matrix2d& S);

// Keeps the current run of rejected fixes and says when it is consistent enough to trust.
class Reacquirer {
 public:
  explicit Reacquirer(const GateParams& p) : p_(p) {}
  // Adds a rejected fix (stamp, innovation y = fix - predicted position, m); true when the run
  // is long and consistent enough to move to it.
  bool add_rejected(Utime t, const Eigen::Vector2d& y);
  void clear() {
    run_.clear();
    consistent_.clear();
    rate_.setZero();
    spread_s2_ = 0;
  }
  // The run's offset (m) at its newest fix: the per-axis median of the agreeing innovations
  // carried to that time along the run's rate.
  Eigen::Vector2d offset() const;
  // m/s: how fast the offset grows (the filter's velocity error); zero for a constant offset.
  // A least-squares slope through the agreeing innovations.
  const Eigen::Vector2d& rate() const { return rate_; }
  // m/s, 1 sigma of rate() for fixes of noise fix_sigma (m) per axis; 0 for a constant offset.
  double rate_sigma(double fix_sigma) const;
  // stamp of the newest fix of the run that moved the filter (the offset refers to it)
  Utime newest() const {
    Utime n = 0;
    for (const Rejected& r : consistent_) n = std::max(n, r.t);
    return n;
  }

 private:
  struct Rejected {
    Utime t;
    Eigen::Vector2d y;
  };
  GateParams p_;
  std::deque<Rejected> run_;
  std::vector<Rejected> consistent_;  // of run_, those on the line through the newest (by stamp once moved)
  Eigen::Vector2d rate_ = Eigen::Vector2d::Zero();
  double spread_s2_ = 0;  // s^2, sum of squared time deviations of the line's members
};

}  // namespace tandem::ekf
