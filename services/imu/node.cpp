#include "node.hpp"

#include "imu_model.hpp"

#include <tandem/channels.hpp>
#include <tandem/input_checks.hpp>

namespace tandem::imu {
namespace {

std::array<double, 3> arr3(const std::vector<double>& v) { return {v[0], v[1], v[2]}; }

ImuModelParams parse(const Config& c) {
  c.choice("source", {"sim"},
           "where samples come from (sim: modelled from GROUND_TRUTH; on hardware the hedgehog's IMU is published by "
           "ultrasonic with ultrasonic.marvelmind.publish_imu, as one tty has one reader, and imu is not run)");
  ImuModelParams p;
  p.rate_hz = c.number("rate_hz", 1, 2000, {"Hz", "sample rate"}, 200);
  p.accel_bias = arr3(
      c.numbers("accel_bias", 3, -5, 5, {"m/s^2", "accelerometer bias, body x y z"}, std::vector<double>{0, 0, 0}));
  p.accel_noise_sigma = c.number("accel_noise_sigma", 0, 5, {"m/s^2", "accelerometer noise sigma"}, 0.02);
  p.gyro_bias =
      arr3(c.numbers("gyro_bias", 3, -1, 1, {"rad/s", "gyroscope bias, body x y z"}, std::vector<double>{0, 0, 0}));
  p.gyro_noise_sigma = c.number("gyro_noise_sigma", 0, 1, {"rad/s", "gyroscope noise sigma"}, 0.002);
  p.yaw_drift_rate = c.number("yaw_drift_rate", -1, 1, {"rad/s", "drift of the orientation's yaw"}, 0.0005);
  p.yaw_noise_sigma = c.number("yaw_noise_sigma", 0, 1, {"rad", "noise sigma of the orientation's yaw"}, 0.002);
  p.yaw_offset = c.number("yaw_offset", -M_PI, M_PI, {"rad", "yaw of the IMU's reference against U"}, 0.0);
  p.gravity = c.number("gravity", 9.7, 9.9, {"m/s^2", "gravity added to the accelerometer's z"}, 9.80665);
  p.seed = static_cast<uint64_t>(c.integer("seed", 0, INT64_MAX, {"1", "random seed of the simulated sensor"}, 11));
  return p;
}

class ImuNode : public Node {
 public:
  explicit ImuNode(const Config& c) : model_(parse(c)) {}
  void start(NodeContext& ctx) override {
    ctx.advertise(channel::kImu);
    ctx.subscribe<pose_t>(channel::kGroundTruth, [this, &ctx](const pose_t& gt) {
      if (!check_.accept(gt, ctx.now(), ctx.status())) return;
      if (auto m = model_.on_ground_truth(gt)) ctx.publish(channel::kImu, *m);
    });
  }

 private:
  ImuModel model_;
  PoseStreamCheck check_{channel::kGroundTruth};
};

}  // namespace

NodeSpec imu_spec() {
  return {"imu", [](const Config& c, const Config&) { return std::make_unique<ImuNode>(c); }};
}

}  // namespace tandem::imu
