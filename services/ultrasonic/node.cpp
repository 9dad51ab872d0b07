#include "node.hpp"

#include "beacon_model.hpp"
#include "marvelmind_node.hpp"

#include <tandem/channels.hpp>
#include <tandem/input_checks.hpp>

#include <Eigen/Dense>

#include <cstdio>

namespace tandem::ultrasonic {

std::string degenerate_geometry(const std::array<Eigen::Vector3d, 4>& beacons, double z) {
  // horizontal dilution of precision over the area the beacons span: a fix from ranges to beacons
  // that coincide or stand in a line is unusable (the EKF would only follow its noise)
  Eigen::Vector2d lo = beacons[0].head<2>(), hi = lo;
  for (const auto& b : beacons) {
    lo = lo.cwiseMin(b.head<2>());
    hi = hi.cwiseMax(b.head<2>());
  }
  if ((hi - lo).minCoeff() < 0.2) return "degenerate geometry: the beacons span less than 0.2 m in x or y";
  double worst = 0;
  Eigen::Vector2d at = lo;
  for (int i = 1; i < 5; ++i)
    for (int j = 1; j < 5; ++j) {
      const Eigen::Vector2d p = lo + Eigen::Vector2d((hi - lo).x() * i / 5.0, (hi - lo).y() * j / 5.0);
      Eigen::Matrix2d JtJ = Eigen::Matrix2d::Zero();
      for (const auto& b : beacons) {
        const Eigen::Vector3d d(p.x() - b.x(), p.y() - b.y(), z - b.z());
        const Eigen::Vector2d u = d.head<2>() / std::max(d.norm(), 1e-6);
        JtJ += u * u.transpose();
      }
      const double det = JtJ.determinant();
      const double hdop = det > 1e-9 ? std::sqrt(JtJ.inverse().trace()) : 1e9;
      if (hdop > worst) {
        worst = hdop;
        at = p;
      }
    }
  if (worst > 5) {
    char b[200];
    std::snprintf(b, sizeof b, "degenerate geometry: HDOP %.3g at (%.2f, %.2f): the beacons must surround the table",
                  worst, at.x(), at.y());
    return b;
  }
  return "";
}

namespace {

// the simulated sensor's keys (source: sim)
BeaconModelParams parse_sim(const Config& c) {
  BeaconModelParams p;
  auto b = c.numbers("beacons", 12, -100, 100, {"m", "the four stationary beacons, x y z each, in U"});
  for (int i = 0; i < 4; ++i)
    p.beacons[i] = Eigen::Vector3d(b[3 * size_t(i)], b[3 * size_t(i) + 1], b[3 * size_t(i) + 2]);
  auto off = c.numbers("mobile_offset", 3, -2, 2, {"m", "the mobile beacon on the robot, in M"});
  p.mobile_offset = Eigen::Vector3d(off[0], off[1], off[2]);
  if (const std::string why = degenerate_geometry(p.beacons, p.mobile_offset.z()); !why.empty())
    c.check(false, "beacons", why);
  p.rate_hz = c.number("rate_hz", 0.1, 100, {"Hz", "fix rate"}, 3.65);
  p.period_jitter_s = c.number("period_jitter_s", 0, 0.1, {"s", "random jitter of the fix period"}, 0.01);
  p.range_noise_sigma = c.number("range_noise_sigma", 0, 1, {"m", "noise sigma of each beacon range"}, 0.006);
  auto rb = c.numbers("range_bias", 4, -1, 1, {"m", "bias of each beacon's range"}, std::vector<double>{0, 0, 0, 0});
  for (int i = 0; i < 4; ++i) p.range_bias[i] = rb[i];
  p.sound_speed_error =
      c.number("sound_speed_error", -0.1, 0.1, {"1", "relative error of the assumed speed of sound"}, 0.0005);
  p.outlier_probability =
      c.number("outlier_probability", 0, 1, {"1", "probability of a multipath outlier (one range too long)"}, 0.006);
  p.outlier_min_m = c.number("outlier_min_m", 0, 10, {"m", "shortest extra length of an outlier range"}, 0.1);
  p.outlier_max_m =
      c.number("outlier_max_m", 0, 10, {"m", "longest extra length of an outlier range (at least outlier_min_m)"}, 0.2);
  c.check(p.outlier_max_m >= p.outlier_min_m, "outlier_max_m", "must not be below outlier_min_m");
  p.stale_probability =
      c.number("stale_probability", 0, 1, {"1", "probability that the previous fix is delivered again"}, 0.03);
  p.latency_min_s = c.number("latency_min_s", 0, 5, {"s", "least delay from measurement to delivery"}, 0.10);
  p.latency_max_s = c.number("latency_max_s", 0, 5,
                             {"s", "largest delay from measurement to delivery (at least latency_min_s)"}, 0.20);
  c.check(p.latency_max_s >= p.latency_min_s, "latency_max_s", "must not be below latency_min_s");
  for (const Config& k : c.sections("blackouts", "windows without any fix, s after start"))
    p.blackouts.push_back({k.number("start_s", 0, 1e6, {"s", "start of the blackout, after start"}),
                           k.number("duration_s", 0, 1e6, {"s", "length of the blackout"})});
  p.address = static_cast<int32_t>(c.integer("address", 0, 255, {"1", "address of the mobile beacon"}, 9));
  p.seed = static_cast<uint64_t>(c.integer("seed", 0, INT64_MAX, {"1", "random seed of the simulated sensor"}, 22));
  return p;
}

class UltrasonicNode : public Node {
 public:
  explicit UltrasonicNode(const Config& c) : model_(parse_sim(c)) {}
  void start(NodeContext& ctx) override {
    ctx.advertise(channel::kUltrasonic);
    ctx.subscribe<pose_t>(channel::kGroundTruth, [this, &ctx](const pose_t& gt) {
      if (!check_.accept(gt, ctx.now(), ctx.status())) return;
      auto s = model_.on_ground_truth(gt);
      if (!s) return;
      position_fix_t fix = s->fix;
      ctx.at(s->deliver_at, [&ctx, fix](Utime now) mutable {
        fix.receive_utime = now;  // the instant it actually went out
        ctx.publish(channel::kUltrasonic, fix);
      });
      ctx.status().set("outliers_injected", model_.outliers_injected());
    });
  }

 private:
  BeaconModel model_;
  PoseStreamCheck check_{channel::kGroundTruth};
};

// the top-level keys parse_sim reads, from its own schema
std::vector<std::string> sim_keys() {
  const Config root = Config::describe();
  parse_sim(root.section("ultrasonic"));
  std::vector<std::string> keys;
  for (const KeyInfo& k : root.schema()) {
    const std::string prefix = "ultrasonic.";
    if (k.path.rfind(prefix, 0) != 0) continue;
    const std::string key = k.path.substr(prefix.size(), k.path.find_first_of(".[", prefix.size()) - prefix.size());
    if (keys.empty() || keys.back() != key) keys.push_back(key);
  }
  return keys;
}

}  // namespace

NodeSpec ultrasonic_spec() {
  return {"ultrasonic", [](const Config& c, const Config&) -> std::unique_ptr<Node> {
            const std::string source =
                c.choice("source", {"sim", "marvelmind"},
                         "where fixes come from (sim: beacons modelled from GROUND_TRUTH; marvelmind: a hedgehog on a "
                         "serial port, ultrasonic.marvelmind)",
                         std::nullopt);
            if (c.describing()) {  // both sources' keys in the reference
              auto sim = std::make_unique<UltrasonicNode>(c);
              make_marvelmind_node(c);
              return sim;
            }
            if (source == "sim") {
              if (c.has("marvelmind")) c.fail("marvelmind", "is for source: marvelmind (this profile says sim)");
              return std::make_unique<UltrasonicNode>(c);
            }
            for (const std::string& key : sim_keys())
              if (c.has(key))
                c.fail(key, "is for source: sim (the simulated beacons); marvelmind reads ultrasonic.marvelmind");
            return make_marvelmind_node(c);
          }};
}

}  // namespace tandem::ultrasonic
