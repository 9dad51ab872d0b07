#include "node.hpp"

#include "world.hpp"

#include <tandem/channels.hpp>
#include <tandem/input_checks.hpp>
#include <tandem/mobile_command_t.hpp>

#include <memory>
#include <optional>

namespace tandem::sim {
namespace {

WorldParams parse(const Config& c) {
  WorldParams p;
  std::string script = c.choice(
      "script", {"dynamic", "static", "figure_eight"},
      "the path: the paper's lines and U-turns (Sect. 5.3), standing still, or a figure eight", std::string("dynamic"));
  auto start = c.numbers("start_pose", 3, -100, 100,
                         {"m, m, rad", "path start (dynamic), the point (static) or the centre (figure_eight)"},
                         std::vector<double>{0.3, -0.35, 0.0});
  double r8 = c.number("figure_eight_radius_m", 0.05, 5, {"m", "radius of each loop of the figure eight"}, 0.35);
  if (script == "dynamic") {
    p.path = Path::paper_dynamic(start[0], start[1]);
  } else if (script == "static") {
    p.path = Path(start[0], start[1], start[2]);
  } else {
    p.path = Path::figure_eight(start[0], start[1], r8);
  }
  p.loop = c.boolean("loop", "drive the path again and again (figure_eight only)", false);
  c.check(!(p.loop && script == "dynamic"), "loop", "the dynamic path is open; loop needs figure_eight");
  p.start_delay_s = c.number("start_delay_s", 0, 3600, {"s", "stationary at first, so that the EKF calibrates"}, 4.0);
  p.speed_mps = c.number("speed_mps", 0, 1.0, {"m/s", "cruising speed"}, 0.1);
  p.accel_mps2 = c.number("accel_mps2", 0.01, 5.0, {"m/s^2", "acceleration and braking"}, 0.2);
  p.wheels.radius_left_m = c.number("wheel_radius_left_m", 0.01, 0.2, {"m", "true radius of the left wheel"}, 0.03318);
  p.wheels.radius_right_m =
      c.number("wheel_radius_right_m", 0.01, 0.2, {"m", "true radius of the right wheel"}, 0.03296);
  p.wheels.track_m = c.number("track_m", 0.05, 1.0, {"m", "true distance between the wheels"}, 0.1612);
  p.wheels.ticks_per_rev =
      static_cast<int>(c.integer("ticks_per_rev", 1, 1 << 20, {"ticks", "encoder ticks per wheel turn"}, 4096));
  for (const Config& k : c.sections("kidnaps", "the robot picked up and displaced")) {
    p.kidnaps.push_back({k.number("time_s", 0, 1e6, {"s", "when, after start"}),
                         k.number("dx", -10, 10, {"m", "displacement along U's x"}),
                         k.number("dy", -10, 10, {"m", "displacement along U's y"})});
  }
  return p;
}

class SimWorldNode : public Node {
 public:
  explicit SimWorldNode(const Config& c)
      : params_(parse(c)),
        gt_period_(from_seconds(1.0 / c.number("rate_hz", 1, 2000, {"Hz", "GROUND_TRUTH rate"}, 200))),
        ticks_period_(from_seconds(1.0 / c.number("ticks_rate_hz", 1, 1000, {"Hz", "WHEEL_TICKS rate"}, 50))) {}

  void start(NodeContext& ctx) override {
    world_.emplace(params_, ctx.now());
    ctx.advertise(channel::kGroundTruth);
    ctx.advertise(channel::kWheelTicks);
    ctx.subscribe<mobile_command_t>(channel::kMobileCommand, [this, &ctx](const mobile_command_t& m) {
      if (!command_gate_.admit(m.utime, ctx.now(), ctx.status())) return;  // a stray stamp stops nothing
      world_->set_stop(m.stop);
    });
    ctx.every(gt_period_, [this, &ctx](Utime t) {
      world_->advance_to(t);
      ctx.publish(channel::kGroundTruth, world_->ground_truth());
    });
    ctx.every(ticks_period_, [this, &ctx](Utime t) {
      world_->advance_to(t);
      ctx.publish(channel::kWheelTicks, world_->ticks());
    });
  }

 private:
  WorldParams params_;
  Utime gt_period_, ticks_period_;
  std::optional<DiffDriveWorld> world_;
  UtimeGate command_gate_{channel::kMobileCommand};
};

}  // namespace

NodeSpec sim_world_spec() {
  return {"sim_world", [](const Config& c, const Config&) { return std::make_unique<SimWorldNode>(c); }};
}

}  // namespace tandem::sim
