#include "node.hpp"

#include <tandem/channels.hpp>
#include <tandem/frames.hpp>
#include <tandem/input_checks.hpp>
#include <tandem/robot_position_t.hpp>
#include <tandem/validate.hpp>

namespace tandem::switcher {

SwitchParams parse_switch_params(const Config& c) {
  SwitchParams p;
  const double frame_rate =
      c.number("frame_rate_hz", 0.1, 1000, {"Hz", "camera rate: staleness is counted in its frame periods"}, 30);
  p.vision_timeout_s =
      c.number("stale_after_frames", 1, 1000, {"frames", "no MARKER_DETECTION for this many frames: vision stale"}, 4) /
      frame_rate;
  p.reacquire_frames = static_cast<int>(
      c.integer("reacquire_frames", 1, 1000, {"frames", "consecutive agreeing detections before VISION again"}, 3));
  p.agree_gate_m =
      c.number("agree_gate_m", 0.001, 10, {"m", "a detection agrees with the estimate within max(this, ...)"}, 0.03);
  p.agree_sigmas = c.number("agree_sigmas", 0, 100, {"1", "... this many sigma of the EKF's position)"}, 3.0);
  p.override_frames = static_cast<int>(c.integer(
      "override_frames", 2, 10000, {"frames", "consistent detections that disagree: vision wins anyway"}, 15));
  p.consistency_m =
      c.number("consistency_m", 0.0001, 10, {"m", "detections within this of each other are consistent"}, 0.01);
  p.anchor_smoothing_s =
      c.number("anchor_smoothing_s", 0, 10, {"s", "low-pass of the vision anchor that the offset keeps"}, 0.1);
  p.offset_fade_s =
      c.number("offset_fade_s", 0, 3600, {"s", "time constant of the vision-EKF offset's fade while fixes come"}, 3.0);
  p.fix_gap_s = c.number("fix_gap_s", 0.01, 3600, {"s", "an older last fix: the EKF coasts and the offset holds"}, 1.0);
  p.blend_s = c.number("blend_s", 0, 10, {"s", "back to vision over this window"}, 0.2);
  p.ekf_timeout_s =
      c.number("ekf_timeout_s", 0.001, 10, {"s", "no EKF_STATE for this long: vision alone, else NONE"}, 0.1);
  p.history_s = c.number("history_s", 0.1, 60, {"s", "EKF samples kept for image-time look-ups"}, 1.0);
  p.table_z_m = c.number("table_z_m", -10, 10, {"m", "robot origin's z before any detection"}, 0.0);
  return p;
}

std::string check_ekf_state(const ekf_state_t& m) {
  if (!all_finite(m.state) || !all_finite(m.covariance)) return "EKF_STATE: non-finite value";
  if (std::fabs(m.state[0]) > 1000 || std::fabs(m.state[1]) > 1000 || std::fabs(m.state[2]) > 100 ||
      std::fabs(m.state[3]) > 100)
    return "EKF_STATE: value out of range";
  if (m.covariance[0] < 0 || m.covariance[5] < 0) return "EKF_STATE: negative variance";
  if (m.status != ekf_state_t::CALIBRATING && m.status != ekf_state_t::RUNNING &&
      m.status != ekf_state_t::DEAD_RECKONING)
    return "EKF_STATE: unknown status";
  return "";
}

std::string check_detection(const marker_detection_t& m) {
  // detected=false: every other field is meaningless, so only the time is checked
  if (m.detected && !all_finite(m.position)) return "MARKER_DETECTION: non-finite value";
  if (m.detected && !all_within(m.position, 1000.0)) return "MARKER_DETECTION: position out of range";
  return "";
}

namespace {

class SwitcherNode : public Node {
 public:
  explicit SwitcherNode(const Config& c) : core_(parse_switch_params(c)) {
    tick_ = from_seconds(1.0 / c.number("heartbeat_hz", 0.1, 1000,
                                        {"Hz", "checks for silence (NONE while both sources are silent)"}, 10));
  }

  void start(NodeContext& ctx) override {
    ctx.advertise(channel::kRobotPosition);
    ctx.subscribe<ekf_state_t>(channel::kEkfState, [this, &ctx](const ekf_state_t& m) {
      if (auto why = check_ekf_state(m); !why.empty()) return ctx.status().drop_bad_input(why);
      if (!ekf_gate_.admit(m.utime, ctx.now(), ctx.status())) return;
      EkfInput e;
      e.utime = m.utime;
      e.running = m.status == ekf_state_t::RUNNING;
      e.position = Eigen::Vector2d(m.state[0], m.state[1]);
      e.velocity = Eigen::Vector2d(m.state[2], m.state[3]);
      e.position_var = m.covariance[0] + m.covariance[5];
      e.last_fix_utime = m.last_fix_utime;
      e.reacquisitions = m.reacquisitions;
      publish(ctx, core_.on_ekf(e));
    });
    ctx.subscribe<marker_detection_t>(channel::kMarkerDetection, [this, &ctx](const marker_detection_t& m) {
      if (auto why = check_detection(m); !why.empty()) return ctx.status().drop_bad_input(why);
      if (!detection_gate_.admit(m.utime, ctx.now(), ctx.status())) return;
      if (auto out = core_.on_vision(VisionInput{m.utime, m.detected != 0, vec3(m.position)})) publish(ctx, *out);
    });
    ctx.every(tick_, [this, &ctx](Utime now) {
      if (auto out = core_.on_tick(now)) publish(ctx, *out);
      report(ctx);
    });
  }

 private:
  void publish(NodeContext& ctx, const SwitchOutput& o) {
    robot_position_t m{};
    m.utime = o.utime;
    m.source = static_cast<int8_t>(o.source);
    to_array(o.position, m.position);
    to_array(o.velocity, m.velocity);
    m.age_s = o.age_s;
    m.vision_weight = o.vision_weight;
    m.offset[0] = o.offset.x();
    m.offset[1] = o.offset.y();
    m.switches = o.switches;
    ctx.publish(channel::kRobotPosition, m);
  }

  void report(NodeContext& ctx) {
    const SwitchCounters& c = core_.counters();
    StatusCounters& st = ctx.status();
    st.set("switches", c.switches);
    st.set("to_ekf_lost", c.to_ekf_lost);
    st.set("to_ekf_stale", c.to_ekf_stale);
    st.set("to_ekf_rejected", c.to_ekf_rejected);
    st.set("to_vision_reacquired", c.to_vision_reacquired);
    st.set("to_none", c.to_none);
    st.set("vision_rejected", c.vision_rejected);
    st.set("vision_overrides", c.vision_overrides);
    st.set("offset_resets", c.offset_resets);
    st.set("ekf_not_running", c.ekf_unusable);
    st.set("outputs_without_ekf", c.outputs_without_ekf);
    const std::string src = to_string(core_.source());
    const std::string why = core_.last_reason().empty() ? "" : "; last switch " + core_.last_reason();
    if (core_.source() == Source::None)
      st.set_state(status_t::DEGRADED, "source NONE: no usable position" + why);
    else
      st.set_state(status_t::OK, "source " + src + why);
  }

  PositionSwitch core_;
  Utime tick_;
  UtimeGate ekf_gate_{channel::kEkfState, {2.0, 2.0, 10, false}};
  UtimeGate detection_gate_{channel::kMarkerDetection};
};

}  // namespace

NodeSpec switcher_spec() {
  return {"switcher", [](const Config& c, const Config&) { return std::make_unique<SwitcherNode>(c); }};
}

}  // namespace tandem::switcher
