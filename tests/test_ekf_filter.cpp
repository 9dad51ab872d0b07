// EkfFilter core: calibration, convergence, gating, stale/late fixes, latency compensation.
#include "ekf/filter.hpp"

#include <tandem/frames.hpp>
#include <tandem/rng.hpp>

#include <catch2/catch.hpp>

using namespace tandem;
using namespace tandem::ekf;

namespace {

constexpr Utime kT0 = 1700000000000000;
constexpr Utime kImuPeriod = 5000;  // 200 Hz

ImuSample still_sample(Utime t, Rng& rng, const Eigen::Vector3d& bias = {0.05, -0.03, 0.08}, double sigma = 0.02) {
  ImuSample s;
  s.utime = t;
  s.accel_body = Eigen::Vector3d(0, 0, 9.80665) + bias +
                 Eigen::Vector3d(rng.normal(sigma), rng.normal(sigma), rng.normal(sigma));
  s.orientation = Eigen::Quaterniond::Identity();
  return s;
}

// Runs a stationary robot at `p` with fixes of noise sigma every 274 ms (no latency).
struct StaticRun {
  EkfFilter f;
  Rng rng{7};
  Eigen::Vector2d p;
  double sigma;
  Utime t = kT0;
  Utime next_fix = kT0 + 274000;
  StaticRun(const EkfParams& params, Eigen::Vector2d truth, double fix_sigma) : f(params), p(truth), sigma(fix_sigma) {}
  void run_for(double seconds, std::vector<double>* errors = nullptr) {
    const Utime end = t + from_seconds(seconds);
    while (t < end) {
      t += kImuPeriod;
      f.on_imu(still_sample(t, rng));
      if (t >= next_fix) {
        f.on_fix(Fix{t, p + Eigen::Vector2d(rng.normal(sigma), rng.normal(sigma))});
        next_fix += 274000;
      }
      if (errors && f.phase() != Phase::Calibrating) errors->push_back((f.state().head<2>() - p).norm());
    }
  }
};

}  // namespace

TEST_CASE("calibration estimates the accelerometer bias from stationary samples") {
  EkfParams params;
  StaticRun run(params, {0.8, -0.8}, 0.006);
  REQUIRE(run.f.phase() == Phase::Calibrating);
  run.run_for(1.0);
  CHECK(run.f.phase() == Phase::Calibrating);
  run.run_for(1.5);
  REQUIRE(run.f.phase() == Phase::Running);
  CHECK(run.f.bias().x() == Approx(0.05).margin(0.005));
  CHECK(run.f.bias().y() == Approx(-0.03).margin(0.005));
  CHECK(run.f.bias().z() == Approx(0.08).margin(0.005));
  CHECK(run.f.accel_sigma().x() == Approx(0.02).margin(0.004));
}

TEST_CASE("a stationary filter averages fixes: its spread is well below the fixes'") {
  EkfParams params;
  StaticRun run(params, {0.8, -0.8}, 0.006);
  run.run_for(3.0);
  std::vector<double> errors;
  run.run_for(20.0, &errors);
  double s2 = 0;
  for (double e : errors) s2 += e * e;
  const double rmse = std::sqrt(s2 / errors.size());
  INFO("rmse " << rmse);
  CHECK(rmse < 0.6 * 0.006 * std::sqrt(2.0));  // 2-D RMS of a single fix is sigma * sqrt(2)
  CHECK(run.f.counters().rejected_outlier == 0);
}

