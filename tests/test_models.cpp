// Simulated sensors, world and wheel odometry cores.
#include "imu/imu_model.hpp"
#include "sim_world/world.hpp"
#include "ultrasonic/beacon_model.hpp"
#include "wheel_odometry/odometry.hpp"

#include <tandem/frames.hpp>

#include <catch2/catch.hpp>

using namespace tandem;

TEST_CASE("path: the paper's dynamic path ends where its geometry says") {
  sim::Path p = sim::Path::paper_dynamic(0.3, -0.35);
  CHECK(p.length() == Approx(2.6 + 2 * M_PI * 0.25));
  const auto u1 = p.at(1.0 + M_PI * 0.25);  // end of the first U-turn
  CHECK(u1.x == Approx(1.3));
  CHECK(u1.y == Approx(-0.85));
  CHECK(std::fabs(wrap_angle(u1.yaw - M_PI)) < 1e-9);
  const auto end = p.at(p.length());
  CHECK(end.x == Approx(0.9));
  CHECK(end.y == Approx(-1.35));
}

namespace {
constexpr Utime kWorldStart = 1000000;
// a robot driving a straight line of `length_m` from the origin, from kWorldStart on
sim::DiffDriveWorld line_world(double length_m) {
  sim::WorldParams wp;
  wp.path = sim::Path(0, 0, 0).line(length_m);
  wp.start_delay_s = 0;
  return sim::DiffDriveWorld(wp, kWorldStart);
}
}  // namespace

TEST_CASE("world: drives the path at the set speed, stops on command, counts ticks with the true wheels") {
  const Utime t0 = kWorldStart;
  sim::DiffDriveWorld w = line_world(2.0);
  w.advance_to(t0 + from_seconds(5));
  pose_t gt = w.ground_truth();
  CHECK(gt.velocity[0] == Approx(0.1));
  CHECK(gt.position[0] == Approx(0.1 * 5 - 0.1 * 0.1 / (2 * 0.2)).margin(1e-3));  // ramp-up at 0.2 m/s^2
  const wheel_ticks_t ticks = w.ticks();
  CHECK(ticks.left == Approx(gt.position[0] / (2 * M_PI * 0.033) * 4096).margin(1));
  w.set_stop(true);
  w.advance_to(t0 + from_seconds(6));
  CHECK(w.ground_truth().velocity[0] == 0);
  const double stopped_at = w.ground_truth().position[0];
  w.advance_to(t0 + from_seconds(8));
  CHECK(w.ground_truth().position[0] == stopped_at);
}

TEST_CASE("world: the ground truth's acceleration is the mean since the last one, so it integrates to the speed") {
  // A live timer samples off the 1 ms integration grid, so a sample may end in a sliver of a
  // step; the one in which the path's end stops the robot read -40 m/s^2 (7 mm/s in 0.18 ms),
  // which the IMU then held for its whole 5 ms period: -0.2 m/s to the EKF, 25 cm off (demo)
  const Utime t0 = kWorldStart;
  sim::DiffDriveWorld w = line_world(0.3);
  w.ground_truth();
  double v_integrated = 0, worst = 0;
  Utime last = t0;
  for (Utime t = t0 + 5177; t < t0 + from_seconds(6); t += 5000) {
    w.advance_to(t - 4823);  // the wheel ticks' timer, between two ground truths
    w.advance_to(t);
    const pose_t gt = w.ground_truth();
    v_integrated += gt.acceleration[0] * to_seconds(t - last);
    worst = std::max(worst, std::abs(gt.acceleration[0]));
    last = t;
    REQUIRE(v_integrated == Approx(gt.velocity[0]).margin(1e-9));
  }
  CHECK(w.finished());
  CHECK(worst < 2.0);  // the braking's 0.2 m/s^2, and the end's last few mm/s within one sample
}

TEST_CASE("imu model: gravity on z at rest, bias in, acceleration rotated into the body") {
  imu::ImuModelParams p;
  p.accel_noise_sigma = p.gyro_noise_sigma = p.yaw_noise_sigma = 0;
  p.yaw_drift_rate = 0;
  imu::ImuModel m(p);
  pose_t gt{};
  gt.utime = 1000;
  quat_to_wxyz(quat_from_yaw(M_PI / 2), gt.orientation);  // facing +y in U
  gt.acceleration[1] = 0.2;                               // accelerating forward
  auto s = m.on_ground_truth(gt);
  REQUIRE(s);
  CHECK(s->linear_accel[0] == Approx(0.2 + p.accel_bias[0]));
  CHECK(s->linear_accel[1] == Approx(p.accel_bias[1]).margin(1e-12));
  CHECK(s->linear_accel[2] == Approx(p.gravity + p.accel_bias[2]));
  gt.utime += 5000;
  CHECK(m.on_ground_truth(gt)->seq == 1);
}

TEST_CASE("imu model: the acceleration is the true velocity's change over the sample's period, decimated or not") {
  // ground truth at 400 Hz, the IMU at 200 Hz; the ground truth's own acceleration field reads a
  // spike the velocity does not have (as a world stepped in slivers did): the samples must
  // integrate to the velocity, whatever that field says
  imu::ImuModelParams p;
  p.accel_noise_sigma = p.gyro_noise_sigma = p.yaw_noise_sigma = 0;
  p.yaw_drift_rate = 0;
  p.accel_bias = {0, 0, 0};
  p.rate_hz = 200;
  imu::ImuModel m(p);
  pose_t gt{};
  quat_to_wxyz(quat_from_yaw(0), gt.orientation);
  double v_integrated = 0, v_first = 0;
  Utime last = 0;
  int samples = 0;
  for (int k = 0; k < 400; ++k) {
    gt.utime = 1000000 + 2500 * k;
    gt.velocity[0] = k < 300 ? 0.0005 * k : 0.0;  // a ramp, then a stop within one step
    gt.acceleration[0] = k == 300 ? -40.0 : 0.2;
    if (auto s = m.on_ground_truth(gt)) {
      if (samples++ == 0)
        v_first = gt.velocity[0];
      else
        v_integrated += s->linear_accel[0] * to_seconds(s->utime - last);
      last = s->utime;
    }
  }
  CHECK(std::abs(samples - 200) <= 1);                                    // decimated to 200 Hz
  CHECK(v_first + v_integrated == Approx(gt.velocity[0]).margin(1e-12));  // the stop's 0.15 m/s included
}

TEST_CASE("trilateration recovers the position from exact ranges (eq. 11)") {
  std::array<Eigen::Vector3d, 4> b = {Eigen::Vector3d(0, 0, 0.35), Eigen::Vector3d(1.6, 0, 0.35),
                                      Eigen::Vector3d(1.6, -1.6, 0.35), Eigen::Vector3d(0, -1.6, 0.35)};
  const Eigen::Vector3d p(0.42, -1.13, 0.19);
  std::array<double, 4> r;
  for (int i = 0; i < 4; ++i) r[i] = (p - b[i]).norm();
  Eigen::Vector2d xy(0.8, -0.8);
  REQUIRE(ultrasonic::trilaterate(b, r, p.z(), xy));
  CHECK((xy - p.head<2>()).norm() < 1e-9);
}

TEST_CASE("beacon model: fixes arrive at ~3.65 Hz, late by 100-200 ms, near the truth") {
  ultrasonic::BeaconModelParams p;
  p.beacons = {Eigen::Vector3d(0, 0, 0.35), Eigen::Vector3d(1.6, 0, 0.35), Eigen::Vector3d(1.6, -1.6, 0.35),
               Eigen::Vector3d(0, -1.6, 0.35)};
  p.outlier_probability = 0;
  p.stale_probability = 0;
  ultrasonic::BeaconModel m(p);
  pose_t gt{};
  gt.position[0] = 0.8;
  gt.position[1] = -0.8;
  gt.orientation[0] = 1;
  int n = 0;
  for (Utime t = 5000; t <= from_seconds(10); t += 5000) {
    gt.utime = t;
    if (auto f = m.on_ground_truth(gt)) {
      ++n;
      const double latency = to_seconds(f->deliver_at - f->fix.utime);
      CHECK(latency >= 0.1);
      CHECK(latency <= 0.2);
      CHECK(std::hypot(f->fix.position[0] - 0.8, f->fix.position[1] + 0.8) < 0.05);
    }
  }
  CHECK(n == Approx(36.5).margin(1.5));
}

TEST_CASE("wheel odometry: straight line, turn in place, int32 wrap-around") {
  odometry::OdometryParams p;
  odometry::WheelOdometry o(p);
  o.set_initial_pose(0, 0, 0);
  const double ticks_per_m = 4096 / (2 * M_PI * 0.033);
  wheel_ticks_t t{};
  t.left = t.right = INT32_MAX - 100;  // about to wrap
  t.utime = 0;
  o.on_ticks(t);
  t.utime = 1000000;
  t.left = static_cast<int32_t>(static_cast<uint32_t>(t.left) + static_cast<uint32_t>(0.1 * ticks_per_m));
  t.right = t.left;
  auto pose = o.on_ticks(t);
  REQUIRE(pose);
  CHECK(pose->position[0] == Approx(0.1).margin(1e-4));
  CHECK(pose->position[1] == Approx(0).margin(1e-9));
  // a jump no wheel can make is an encoder fault
  t.utime += 20000;
  t.left += 1000000;
  CHECK_FALSE(o.on_ticks(t));
  CHECK(o.rejected_jumps() == 1);
}
