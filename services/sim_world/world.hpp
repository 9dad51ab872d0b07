#pragma once
// Differential-drive (TurtleBot3 Burger) kinematics following a scripted path, with the true
// wheel geometry producing encoder ticks. Pure: time comes in as an argument.
#include "path.hpp"

#include <tandem/pose_t.hpp>
#include <tandem/time.hpp>
#include <tandem/wheel_ticks_t.hpp>

#include <cstdint>
#include <vector>

namespace tandem::sim {

struct WheelGeometry {
  double radius_left_m = 0.033;
  double radius_right_m = 0.033;
  double track_m = 0.160;
  int ticks_per_rev = 4096;
};

struct Kidnap {
  double time_s;  // s after start
  double dx, dy;  // m, displacement in U
};

struct WorldParams {
  Path path{0, 0, 0};
  bool loop = false;         // restart the path at its end (closed paths)
  double start_delay_s = 4;  // stationary before moving off
  double speed_mps = 0.1;
  double accel_mps2 = 0.2;
  double table_height_m = 0.0;
  WheelGeometry wheels;
  std::vector<Kidnap> kidnaps;
};

class DiffDriveWorld {
 public:
  DiffDriveWorld(WorldParams p, Utime start);
  // Integrates up to t (no-op if t is not after the current time).
  void advance_to(Utime t);
  void set_stop(bool stop) { stop_ = stop; }
  bool stopped() const { return stop_; }

  // The pose now; its acceleration is the mean since the previous call (what an IMU sampling the
  // ground truth reports for its period), not the last integration step's.
  pose_t ground_truth();
  wheel_ticks_t ticks();
  double progress_m() const { return s_; }
  bool finished() const { return !p_.loop && s_ >= p_.path.length() && speed_ == 0; }

 private:
  void step(double dt);
  double target_speed() const;

  WorldParams p_;
  Utime start_, t_;
  double s_ = 0, speed_ = 0, accel_ = 0;
  // ground_truth()'s last call: its time, the speed then, and the mean acceleration it reported
  Utime truth_t_ = 0;
  double truth_speed_ = 0, truth_accel_ = 0;
  bool have_truth_ = false;
  double offset_x_ = 0, offset_y_ = 0;
  size_t next_kidnap_ = 0;
  double wheel_angle_left_ = 0, wheel_angle_right_ = 0;  // rad
  bool stop_ = false;
  int32_t tick_seq_ = 0;
};

}  // namespace tandem::sim
