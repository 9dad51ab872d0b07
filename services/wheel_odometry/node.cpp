#include "node.hpp"

#include "odometry.hpp"

#include <tandem/channels.hpp>
#include <tandem/frames.hpp>
#include <tandem/input_checks.hpp>

namespace tandem::odometry {
namespace {

class WheelOdometryNode : public Node {
 public:
  explicit WheelOdometryNode(const Config& c) : odo_(parse(c)) {
    initial_source_ = c.choice("initial_pose_source", {"config", "ground_truth"},
                               "start pose: initial_pose, or the first GROUND_TRUTH (as with OptiTrack)");
    auto p = c.numbers("initial_pose", 3, -100, 100, {"m, m, rad", "x, y, yaw in U (initial_pose_source: config)"},
                       std::vector<double>{0, 0, 0});
    if (initial_source_ == "config") odo_.set_initial_pose(p[0], p[1], p[2]);
  }

  void start(NodeContext& ctx) override {
    ctx.advertise(channel::kWheelOdometry);
    // set at the 1 Hz report, not per tick (only on_ticks changes it), once a tick reached the core
    ctx.status().on_report([this](StatusCounters& st) {
      if (ticked_) st.set("rejected_tick_jumps", odo_.rejected_jumps());
    });
    if (initial_source_ == "ground_truth") {
      // aligns the dead-reckoning start with the reference, as the paper does with OptiTrack; the
      // messages after that are counted, not decoded
      ctx.subscribe_while<pose_t>(
          channel::kGroundTruth, [this] { return !odo_.has_initial_pose(); },
          [this, &ctx](const pose_t& gt) {
            if (!gt_check_.accept(gt, ctx.now(), ctx.status())) return;
            odo_.set_initial_pose(gt.position[0], gt.position[1], yaw_of(quat_from_wxyz(gt.orientation)));
          });
    }
    ctx.subscribe<wheel_ticks_t>(channel::kWheelTicks, [this, &ctx](const wheel_ticks_t& t) {
      if (!ticks_gate_.admit(t.utime, ctx.now(), ctx.status())) return;
      ticks_lost_.see(t.seq, ctx.status());
      if (!odo_.has_initial_pose()) {
        ctx.status().count("waiting_for_initial_pose");
        return;
      }
      ticked_ = true;
      if (auto pose = odo_.on_ticks(t)) ctx.publish(channel::kWheelOdometry, *pose);
    });
  }

 private:
  static OdometryParams parse(const Config& c) {
    OdometryParams p;
    p.wheel_radius_m = c.number("wheel_radius_m", 0.01, 0.2, {"m", "nominal wheel radius"});
    p.track_m = c.number("track_m", 0.05, 1.0, {"m", "nominal distance between the wheels"});
    p.ticks_per_rev =
        static_cast<int>(c.integer("ticks_per_rev", 1, 1 << 20, {"ticks", "encoder ticks per wheel turn"}));
    p.max_wheel_speed_mps =
        c.number("max_wheel_speed_mps", 0.01, 20, {"m/s", "a larger tick jump is an encoder fault, dropped"}, 2.0);
    return p;
  }
  WheelOdometry odo_;
  std::string initial_source_;
  bool ticked_ = false;  // a tick reached odo_ (rejected_tick_jumps is on STATUS from then on)
  PoseStreamCheck gt_check_{channel::kGroundTruth};
  UtimeGate ticks_gate_{channel::kWheelTicks};
  SeqGapCounter ticks_lost_{channel::kWheelTicks};
};

}  // namespace

NodeSpec wheel_odometry_spec() {
  return {"wheel_odometry", [](const Config& c, const Config&) { return std::make_unique<WheelOdometryNode>(c); }};
}

}  // namespace tandem::odometry
