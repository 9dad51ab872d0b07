#pragma once
// The start of a track from fixes alone: a restart that took up the stored calibration while the
// robot drives, or a start whose calibration fixes disagreed. The filter starts once a few recent
// fixes agree on one constant-velocity line, from the line's position and velocity with their
// least-squares covariance. Outliers among the fixes are left out: the line is the one with the
// most members through any two of them. (A start from one fix took an outlier for the robot, and a
// velocity from two fixes of which one may be an outlier, with a confidence it did not have.)
#include <tandem/time.hpp>

#include <Eigen/Core>

#include <deque>
#include <optional>

namespace tandem::ekf {

struct TrackStartParams {
  int min_fixes = 3;           // members of the line
  double window_s = 2.0;       // s: fixes older than this before the newest take no part
  double tolerance_m = 0.02;   // m: a member's distance from the line, on top of 3 sigma of the fix noise
  double max_speed_mps = 0.5;  // m/s: a faster line is no robot's
  double min_span_s = 0.2;     // s: the members' stamps span at least this (a velocity needs time)
  // the newest this many of the window's fixes take part: the search is cubic in them (a 16 Hz
  // hedgehog over a long configured window must not stall the filter's thread)
  static constexpr size_t kMaxFixes = 32;
};

struct TrackStart {
  Utime utime = 0;                                  // the newest member's stamp: p refers to it
  Eigen::Vector2d p = Eigen::Vector2d::Zero();      // m, U
  Eigen::Vector2d v = Eigen::Vector2d::Zero();      // m/s, U
  Eigen::Matrix4d P = Eigen::Matrix4d::Identity();  // covariance of (p, v)
  int members = 0;
};

class TrackStarter {
 public:
  explicit TrackStarter(const TrackStartParams& p) : p_(p) {}
  // Adds a fix (stamp, position in U, m); sigma: the fixes' noise per axis (m). A start once
  // min_fixes of the window's fixes, the newest among them, lie on one line.
  std::optional<TrackStart> add(Utime t, const Eigen::Vector2d& z, double sigma);
  void clear() { fixes_.clear(); }
  size_t size() const { return fixes_.size(); }

 private:
  struct Fix {
    Utime t;
    Eigen::Vector2d z;
  };
  TrackStartParams p_;
  std::deque<Fix> fixes_;  // by stamp
};

}  // namespace tandem::ekf
