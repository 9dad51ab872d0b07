#pragma once
// A family of backup-stage scenarios for the EKF, drawn from wide ranges by seed: the robot's
// path (lines + U-turns, figure-eights, random smooth paths; speeds 0.05-0.2 m/s; stops), an IMU
// (white noise, constant bias, bias random walk, mounting tilt, yaw drift of the fused
// orientation), an ultrasonic system measured in ranges to four beacons (white range noise,
// per-beacon bias, a drifting speed-of-sound scale, a coloured position bias), outliers of
// 5-50 cm, repeated fixes with old and with fresh stamps, latency with jitter, blackouts and
// kidnaps. Independent of the services' simulators (its own path, IMU and beacon models), so a
// filter tuned to those meets data it was not tuned on. Pure and seeded.
#include "ekf/filter.hpp"

#include <Eigen/Core>

#include <cstdint>
#include <string>
#include <vector>

namespace tandem::ekf_family {

enum class PathKind { LinesUturns, FigureEight, RandomSmooth };
const char* path_name(PathKind k);

struct Interval {
  double start_s, duration_s;  // s from the scenario start
  bool contains(double t) const { return t >= start_s && t < start_s + duration_s; }
};

struct Kidnap {
  double time_s;
  Eigen::Vector2d jump;  // m, in U
};

// Everything drawn for one scenario (the generator's inputs).
struct ScenarioSpec {
  uint64_t seed = 0;
  double duration_s = 60;
  // path
  PathKind path = PathKind::LinesUturns;
  double speed_mps = 0.1;
  double accel_mps2 = 0.2;      // speed ramps
  double stationary_s = 4;      // at the start
  std::vector<Interval> stops;  // the robot stands still
  double size_m = 0.3;          // U-turn radius, lobe radius or wander radius
  double straight_m = 0.6;      // lines + U-turns: length of the straight
  double heading0 = 0;          // rad
  // IMU
  double imu_rate_hz = 200;
  Eigen::Vector3d accel_bias{0, 0, 0};           // m/s^2, body, at the start
  double accel_noise = 0.02;                     // m/s^2 per sample
  double accel_bias_walk = 0;                    // m/s^2 / sqrt(s), bias instability
  double tilt_rad = 0;                           // mounting tilt (about a random horizontal axis)
  double tilt_axis = 0;                          // rad
  double gyro_bias = 0.002, gyro_noise = 0.002;  // rad/s
  bool has_orientation = true;
  // where the IMU and the hedgehog sit on the robot (not drawn: 0 unless a test sets them):
  // this far ahead of the wheels' axis, where a differential-drive robot does not slide
  // sideways, and the IMU's x axis turned by mount_yaw from the robot's forward direction
  double lever_m = 0;    // m
  double mount_yaw = 0;  // rad
  // from this time on (s; < 0: never) the IMU sits turned by remount_yaw instead: knocked askew
  // while the robot drives, so it no longer moves along the IMU's axis as it did
  double remount_s = -1, remount_yaw = 0;
  double yaw_noise = 0.002, yaw_drift = 0.0005;  // rad per sample, rad/s
  // ultrasonic
  double fix_rate_hz = 3.65;
  double range_noise = 0.005;                // m
  Eigen::Vector4d range_bias{0, 0, 0, 0};    // m, per beacon
  double scale_sigma = 0, scale_tau_s = 60;  // relative, speed-of-sound drift
  double bias_sigma = 0, bias_tau_s = 20;    // m, coloured position bias per axis
  double outlier_rate = 0.0, outlier_min_m = 0.05, outlier_max_m = 0.5;
  double stale_rate = 0.0, stale_fresh_share = 0.5;  // repeats, and the share with a fresh stamp
  double latency_s = 0.15, latency_jitter_s = 0.01;
  std::vector<Interval> blackouts;
  std::vector<Kidnap> kidnaps;

  std::string describe() const;
  // The same scenario without the ultrasonic errors no filter can see in position fixes
  // (per-beacon bias, speed-of-sound drift, coloured bias): white range noise, outliers,
  // repeats, latency, blackouts and kidnaps stay.
  ScenarioSpec without_invisible_errors() const {
    ScenarioSpec s = *this;
    s.range_bias.setZero();
    s.scale_sigma = s.bias_sigma = 0;
    return s;
  }
};

// Draws a spec from the family's ranges; the same seed gives the same spec.
ScenarioSpec draw_spec(uint64_t seed);

enum class FixKind { Good, Outlier, StaleOldStamp, StaleFreshStamp };

struct DeliveredFix {
  ekf::Fix fix;       // utime = the stamp it carries (measurement time, or fresh for a repeat)
  Utime deliver = 0;  // when it reaches the filter
  FixKind kind = FixKind::Good;
  double error_m = 0;  // distance from the truth at its stamp
};

struct TruthSample {
  Utime utime;
  Eigen::Vector2d p, v;  // m, m/s in U
};

struct Scenario {
  ScenarioSpec spec;
  Utime start = 0;  // utime of t = 0
  std::vector<ekf::ImuSample> imu;
  std::vector<TruthSample> truth;   // at the IMU sample times, same index
  std::vector<DeliveredFix> fixes;  // in delivery order
  double motion_start_s = 0;        // first instant the robot moves
};

Scenario generate(const ScenarioSpec& spec);

}  // namespace tandem::ekf_family
