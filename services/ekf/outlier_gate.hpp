#pragma once
// Outlier gates for ultrasonic fixes, and the re-acquisition rule that keeps either gate from
// locking the filter out.
#include <tandem/time.hpp>

#include <Eigen/Core>

#include <deque>
#include <optional>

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
  // Re-acquisition: after this many consecutive rejected fixes that agree with each other
  // (each within `consistency_m` plus max_speed * dt of the one before), reset to them.
  int reacquire_after = 3;
  double consistency_m = 0.05;
  double reacquire_max_speed_mps = 0.5;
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
  // Adds a rejected fix; true when the run is long and consistent enough to reset to it.
  bool add_rejected(Utime t, const Eigen::Vector2d& z);
  void clear() { run_.clear(); }
  // Velocity over the run (m/s), for the reset.
  Eigen::Vector2d run_velocity() const;

 private:
  GateParams p_;
  std::deque<LastAccepted> run_;
};

}  // namespace tandem::ekf
