#pragma once
// The two-stage switch (Sect. 4.3): one position of the robot for the arm — vision while the
// marker is seen, the EKF when it is not — without a jump at either handover. Pure: every input
// carries its utime; no clock, no bus.
//
// How it works. S(t) is the EKF's smooth displacement, the integral of its velocity (no
// correction jumps); E(t) its position. A detection at image time t_i anchors vision in S:
// A = p_vision(t_i) - S(t_i). While vision is fresh the output is S(t) + A: the last image
// carried forward to the EKF sample's time (the image is older: latency). The vision-minus-EKF
// offset is then O(t) = A_lp - (E(t) - S(t)) with A_lp a low-passed anchor. When vision goes
// (detected=false, no result for a few frame periods, or detections that disagree with the
// EKF), the output becomes E(t) + O, O frozen at the handover: no step. O fades with a time
// constant only while the EKF keeps receiving fixes (its own corrections make O stale; in a
// blackout nothing does). Back to vision after N consecutive detections that agree with the
// current estimate, blended over a short window from the EKF-side estimate at the switch
// (carried on by S) to vision. An EKF that is not RUNNING is never used.
#include <tandem/time.hpp>

#include <Eigen/Core>

#include <cstdint>
#include <deque>
#include <optional>
#include <string>

namespace tandem::switcher {

enum class Source : int8_t { None = 0, Vision = 1, Ekf = 2 };
const char* to_string(Source s);

// Why the source changed (counted on STATUS).
enum class SwitchReason { Lost, Stale, Rejected, Reacquired, EkfUnusable, EkfUsable };
const char* to_string(SwitchReason r);

struct SwitchParams {
  double vision_timeout_s = 4.0 / 30;  // no image result for this long: vision is stale
  int reacquire_frames = 3;            // consecutive agreeing detections before VISION again
  double agree_gate_m = 0.03;          // a detection agrees with the estimate within ...
  double agree_sigmas = 3.0;           // ... max(gate, this many sigma of the EKF's position)
  int override_frames = 15;            // consistent detections that disagree: vision wins anyway
  double consistency_m = 0.01;         // detections consistent with each other (after S's motion)
  double anchor_smoothing_s = 0.1;     // time constant of A_lp (vision noise in the offset)
  double offset_fade_s = 3.0;          // time constant of O's fade while the EKF gets fixes
  double fix_gap_s = 1.0;              // fixes older than this: the EKF is coasting, O holds
  double blend_s = 0.2;                // back to vision over this window
  double ekf_timeout_s = 0.1;          // no EKF_STATE for this long: EKF silent
  double history_s = 1.0;              // EKF samples kept for image-time look-ups
  double table_z_m = 0.0;              // z of the robot origin when no detection gave one
};

struct EkfInput {
  Utime utime = 0;
  bool running = false;            // status RUNNING; anything else is never used
  Eigen::Vector2d position{0, 0};  // m, U
  Eigen::Vector2d velocity{0, 0};  // m/s, U
  double position_var = 0;         // m^2, var_x + var_y
  Utime last_fix_utime = 0;        // measurement time of the last accepted fix (0: none)
  int32_t reacquisitions = 0;      // the EKF reset itself to fixes (its position jumped)
};

struct VisionInput {
  Utime utime = 0;  // image time
  bool detected = false;
  Eigen::Vector3d position{0, 0, 0};  // m, robot origin M in U (meaningless unless detected)
};

struct SwitchOutput {
  Utime utime = 0;
  Source source = Source::None;
  Eigen::Vector3d position{0, 0, 0};  // m, U
  Eigen::Vector3d velocity{0, 0, 0};  // m/s, U
  double age_s = 0;                   // s, age of the newest measurement behind position
  double vision_weight = 0;           // 0..1
  Eigen::Vector2d offset{0, 0};       // m, added to the EKF (EKF source)
  int32_t switches = 0;
};

struct SwitchCounters {
  int64_t ekf_samples = 0, ekf_unusable = 0, detections = 0, not_detected = 0;
  int64_t vision_rejected = 0;   // detections that disagreed with the estimate
  int64_t vision_overrides = 0;  // vision taken although the EKF disagreed (EKF wrong)
  int64_t offset_resets = 0;     // EKF reacquisitions: the offset no longer applies
  int64_t switches = 0;
  int64_t to_ekf_lost = 0, to_ekf_stale = 0, to_ekf_rejected = 0, to_vision_reacquired = 0, to_none = 0, from_none = 0;
  int64_t outputs_without_ekf = 0;  // published on a detection or a tick while the EKF was silent
};

class PositionSwitch {
 public:
  explicit PositionSwitch(const SwitchParams& p = {});

  // Every EKF_STATE gives exactly one output.
  SwitchOutput on_ekf(const EkfInput& e);
  // A detection result. Returns an output only while the EKF is silent (vision alone).
  std::optional<SwitchOutput> on_vision(const VisionInput& v);
  // Periodic check at host time `t`: while both sources are silent, an output saying NONE.
  std::optional<SwitchOutput> on_tick(Utime t);

  Source source() const { return source_; }
  const SwitchCounters& counters() const { return c_; }
  // Why the last switch happened ("" before the first).
  const std::string& last_reason() const { return last_reason_; }

 private:
  struct Sample {
    Utime t;
    Eigen::Vector2d E, S;  // EKF position and smooth displacement
  };
  // S and E at time t from the history (linear between samples, S extrapolated with the newest
  // velocity a little past the ends). Nothing if t is outside what the history covers.
  bool ekf_at(Utime t, Eigen::Vector2d* E, Eigen::Vector2d* S) const;
  bool ekf_fresh(Utime t) const;
  bool vision_fresh(Utime t) const;
  // The position the switch would publish at the time of a detection (for the agreement gate).
  std::optional<Eigen::Vector2d> predicted_at(Utime t) const;
  void accept_detection(const VisionInput& v, const Eigen::Vector2d* S_at);
  void decide(Utime t);
  void switch_to(Source s, SwitchReason why, Utime t);
  SwitchOutput output(Utime t);
  SwitchOutput vision_only(Utime t);

  SwitchParams p_;
  SwitchCounters c_;
  Source source_ = Source::None;
  std::string last_reason_;

  // EKF side
  std::deque<Sample> history_;
  std::optional<EkfInput> ekf_;  // newest usable sample
  Utime last_ekf_utime_ = 0;     // newest EKF_STATE of any status
  Eigen::Vector2d S_{0, 0};      // smooth displacement at ekf_->utime
  int32_t reacquisitions_ = -1;

  // vision side
  Utime last_result_utime_ = 0;  // newest MARKER_DETECTION of any kind
  bool last_result_detected_ = false;
  bool rejecting_ = false;  // the newest detections disagree with the estimate
  struct Anchor {
    Utime t;
    Eigen::Vector3d p;                 // the detection
    std::optional<Eigen::Vector2d> A;  // p - S(t), when the EKF covered t
  };
  std::optional<Anchor> anchor_;  // newest accepted detection
  std::optional<Eigen::Vector2d> A_lp_;
  Eigen::Vector2d vision_velocity_{0, 0};
  int good_run_ = 0;      // consecutive agreeing detections while not on vision
  int disagree_run_ = 0;  // consecutive consistent detections that disagree
  std::optional<Eigen::Vector2d> last_disagree_A_;
  std::optional<Eigen::Vector3d> last_disagree_p_;
  Utime last_disagree_t_ = 0;
  bool reacquired_ = false;  // N agreeing detections: back to vision at the next output

  // handover state
  Eigen::Vector2d offset_{0, 0};  // O, frozen at the handover to EKF, fading
  bool have_offset_ = false;
  Utime blend_start_ = 0;             // > 0: blending from `blend_from_` towards vision
  Eigen::Vector2d blend_from_{0, 0};  // the EKF-side estimate at the switch, minus S there
  Eigen::Vector3d last_position_{0, 0, 0};
  std::optional<Eigen::Vector2d> last_S_;  // S at the previous output (if the EKF covered it)
  double z_ = 0;
};

}  // namespace tandem::switcher
