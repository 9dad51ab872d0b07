#pragma once
// Simulated ultrasonic positioning (Marvelmind-class): ranges from the mobile beacon to four
// stationary beacons with noise, per-beacon bias and a speed-of-sound scale error, occasional
// multipath (one range too long), trilaterated (eq. 11) with the mobile beacon's known height;
// repeated stale readings and a delivery latency. Pure and seeded.
#include <tandem/pose_t.hpp>
#include <tandem/position_fix_t.hpp>
#include <tandem/rng.hpp>
#include <tandem/time.hpp>

#include <Eigen/Core>

#include <array>
#include <optional>
#include <vector>

namespace tandem::ultrasonic {

struct Blackout {
  double start_s, duration_s;  // s after the first ground truth
};

struct BeaconModelParams {
  std::array<Eigen::Vector3d, 4> beacons;    // m, stationary beacons in U
  Eigen::Vector3d mobile_offset{0, 0, 0.2};  // m, mobile beacon in M
  double rate_hz = 3.65;
  double period_jitter_s = 0.01;                                    // uniform ± on each period
  double range_noise_sigma = 0.005;                                 // m
  std::array<double, 4> range_bias{0.002, -0.001, 0.0015, -0.002};  // m, per beacon
  double sound_speed_error = 0.0005;                                // relative range scale error
  double outlier_probability = 0.01;                                // per fix
  double outlier_min_m = 0.2, outlier_max_m = 0.6;                  // extra path length of a multipath range
  double stale_probability = 0.03;                                  // per fix: the previous fix is delivered again
  double latency_min_s = 0.1, latency_max_s = 0.2;
  std::vector<Blackout> blackouts;
  int32_t address = 9;
  uint64_t seed = 2;
};

// Least-squares position of a point at height z from ranges to known beacons (eq. 11),
// Gauss-Newton from `guess`. Returns false if it does not converge.
bool trilaterate(const std::array<Eigen::Vector3d, 4>& beacons, const std::array<double, 4>& ranges, double z,
                 Eigen::Vector2d& xy);

struct ScheduledFix {
  position_fix_t fix;  // receive_utime = delivery time
  Utime deliver_at;
};

class BeaconModel {
 public:
  explicit BeaconModel(const BeaconModelParams& p) : p_(p), rng_(p.seed) {}
  // Feeds the truth; returns a fix when a measurement falls due at this instant.
  std::optional<ScheduledFix> on_ground_truth(const pose_t& gt);
  int64_t outliers_injected() const { return outliers_; }

 private:
  BeaconModelParams p_;
  Rng rng_;
  bool started_ = false;
  Utime start_ = 0, next_ = 0;
  int32_t seq_ = 0;
  std::optional<position_fix_t> last_;
  Eigen::Vector2d guess_{0.8, -0.8};
  int64_t outliers_ = 0;
};

}  // namespace tandem::ultrasonic
