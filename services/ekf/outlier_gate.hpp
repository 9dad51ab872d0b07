#pragma once
// Outlier gates for ultrasonic fixes, and the re-acquisition rule that keeps either gate from
// locking the filter out.
#include <tandem/time.hpp>

#include <Eigen/Core>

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
  double chi2_threshold = 13.82;  // p = 0.999
  // Re-acquisition: when this many of the last 2 * reacquire_after rejected fixes (within
  // `reacquire_window_s`) have
  // innovations that agree with the newest one (within `consistency_m` plus
  // `reacquire_max_drift_mps` * dt), the filter is offset, not the fixes (a kidnap, a drift
  // during a long blackout): it moves to them. Outliers have innovations of random size and
  // direction: they neither form such a run nor break one.
  int reacquire_after = 3;
  double consistency_m = 0.03;
  double reacquire_max_drift_mps = 0.1;
  double reacquire_window_s = 2.0;  // s: rejections older than this are not part of a run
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
  }
  // The run's offset (m): the per-axis median of the agreeing innovations.
  Eigen::Vector2d offset() const;

 private:
  struct Rejected {
    Utime t;
    Eigen::Vector2d y;
  };
  GateParams p_;
  std::deque<Rejected> run_;
  std::vector<Rejected> consistent_;  // of run_, those that agree with the newest (oldest first)
};

}  // namespace tandem::ekf
