#pragma once
// Dead reckoning from cumulative wheel ticks with the nominal geometry (midpoint integration).
#include <tandem/pose_t.hpp>
#include <tandem/time.hpp>
#include <tandem/wheel_ticks_t.hpp>

#include <optional>

namespace tandem::odometry {

struct OdometryParams {
  double wheel_radius_m = 0.033;
  double track_m = 0.160;
  int ticks_per_rev = 4096;
  double max_wheel_speed_mps = 2.0;  // a larger tick jump is an encoder fault, dropped
};

class WheelOdometry {
 public:
  explicit WheelOdometry(const OdometryParams& p) : p_(p) {}
  void set_initial_pose(double x, double y, double yaw);
  bool has_initial_pose() const { return initialised_; }
  // Returns the new pose, or nothing for the first sample, a time step <= 0 or an implausible jump.
  std::optional<pose_t> on_ticks(const wheel_ticks_t& t);
  int64_t rejected_jumps() const { return rejected_; }

 private:
  OdometryParams p_;
  bool initialised_ = false;
  double x_ = 0, y_ = 0, yaw_ = 0;
  std::optional<wheel_ticks_t> last_;
  int64_t rejected_ = 0;
};

}  // namespace tandem::odometry
