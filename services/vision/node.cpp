#include "node.hpp"

#include "camera/image_codec.hpp"

#include <tandem/arm_state_t.hpp>
#include <tandem/channels.hpp>
#include <tandem/frames.hpp>
#include <tandem/marker_detection_t.hpp>
#include <tandem/robot_position_t.hpp>
#include <tandem/validate.hpp>

#include <tandem/pose_history.hpp>

namespace tandem::vision {

TrackerParams parse_tracker_params(const Config& c) {
  TrackerParams p;
  p.roi_tracking = c.boolean("roi_tracking", "search the predicted region of the image first", true);
  p.edge_refinement = c.boolean("edge_refinement", "corners from fitted edges after CORNER_REFINE_SUBPIX", true);
  p.roi_margin = c.number("roi_margin", 0, 10, {"marker widths", "margin around the predicted box"}, 0.5);
  p.track_timeout_s =
      c.number("track_timeout_s", 0, 60, {"s", "older tracks are not used for the region or flip checks"}, 0.5);
  p.max_reprojection_px =
      c.number("max_reprojection_px", 0.01, 100, {"px", "a pose with a larger reprojection error is refused"}, 2.0);
  p.max_normal_deviation_deg = c.number("max_normal_deviation_deg", 0, 180,
                                        {"deg", "largest angle of the marker's normal from U's +z (180: off)"}, 35);
  p.max_rotation_change_deg = c.number("max_rotation_change_deg", 0, 180,
                                       {"deg", "largest rotation against the previous pose (larger: a flip)"}, 25);
  p.ambiguity_ratio =
      c.number("ambiguity_ratio", 1, 100,
               {"1", "with no previous pose, the two IPPE solutions fit about equally below this error ratio"}, 1.5);
  p.ambiguity_deg =
      c.number("ambiguity_deg", 0, 180,
               {"deg", "... and are ambiguous if they differ by more than this (the upright one or none)"}, 4.0);
  p.plane_constraint = c.boolean("plane_constraint", "robot on the flat table: use the marker's known height", true);
  p.table_z_m = c.number("table_z_m", -10, 10, {"m", "the table plane's z in U"}, 0.0);
  return p;
}

namespace {

class VisionNode : public Node {
 public:
  VisionNode(const Config& c, const Config& profile)
      : cell_(parse_cell(profile.section("cell"))), tracker_(parse_tracker_params(c), cell_) {
    arm_ = PoseHistory(c.number("arm_history_s", 0.1, 60, {"s", "ARM_STATE kept for image-time look-ups"}, 2.0));
  }

  void start(NodeContext& ctx) override {
    ctx.advertise(channel::kMarkerDetection);
    ctx.subscribe<arm_state_t>(channel::kArmState, [this, &ctx](const arm_state_t& m) {
      if (!all_finite(m.ee_position) || !all_finite(m.ee_orientation))
        return ctx.status().drop_bad_input("ARM_STATE: non-finite value");
      push_checked(arm_, arm_gate_, m.utime, make_isometry(vec3(m.ee_position), quat_from_wxyz(m.ee_orientation)),
                   ctx.now(), ctx.status());
    });
    ctx.subscribe<robot_position_t>(channel::kRobotPosition, [this, &ctx](const robot_position_t& m) {
      if (!all_finite(m.position) || !all_within(m.position, 1000.0))
        return ctx.status().drop_bad_input("ROBOT_POSITION: non-finite or absurd value");
      if (!hint_gate_.admit(m.utime, ctx.now(), ctx.status())) return;
      if (m.source != robot_position_t::NONE) tracker_.hint(m.utime, vec3(m.position));  // only a hint: see README
    });
    ctx.subscribe<image_t>(channel::kCameraImage, [this, &ctx](const image_t& m) {
      std::string why;
      const cv::Mat gray = camera::decode_image(m, &why);
      if (gray.empty()) return ctx.status().drop_bad_input(why);
      if (!image_gate_.admit(m.utime, ctx.now(), ctx.status())) return;
      if (gray.cols != cell_.camera.width || gray.rows != cell_.camera.height)
        return ctx.status().drop_bad_input("CAMERA_IMAGE: size differs from the calibration");
      marker_detection_t out{};
      out.utime = m.utime;
      out.marker_id = cell_.marker.id;
      std::optional<Eigen::Isometry3d> T_U_C = camera_pose(m.utime);
      if (!T_U_C) {
        ctx.status().count("no_camera_pose");
        ctx.publish(channel::kMarkerDetection, out);
        return;
      }
      const Detection d = tracker_.process(gray, m.utime, *T_U_C);
      out.detected = d.detected;
      if (d.detected) {
        for (int i = 0; i < 4; ++i) {
          out.corners[i][0] = d.corners[i].x;
          out.corners[i][1] = d.corners[i].y;
        }
        to_array(d.T_C_A.translation(), out.position_camera);
        quat_to_wxyz(Eigen::Quaterniond(d.T_C_A.linear()), out.orientation_camera);
        to_array(d.robot_U, out.position);
        out.reprojection_error_px = d.reprojection_px;
      } else {
        ctx.status().count("not_detected:" + d.reason);
      }
      ctx.publish(channel::kMarkerDetection, out);
      const TrackerCounters& c = tracker_.counters();
      ctx.status().set("frames", c.frames);
      ctx.status().set("detected", c.detected);
      ctx.status().set("roi_hits", c.roi_hits);
      ctx.status().set("rejected_flip", c.rejected_flip);
    });
  }

 private:
  // T_U_C at the image's time: fixed, or the arm's end-effector (interpolated) times T_E_C.
  std::optional<Eigen::Isometry3d> camera_pose(Utime t) const {
    if (!cell_.camera_on_arm) return cell_.T_U_C;
    const auto T_U_E = arm_.at(t);
    if (!T_U_E) return std::nullopt;
    return *T_U_E * cell_.T_E_C;
  }

  CellGeometry cell_;
  MarkerTracker tracker_;
  PoseHistory arm_;
  UtimeGate arm_gate_{channel::kArmState}, image_gate_{channel::kCameraImage}, hint_gate_{channel::kRobotPosition};
};

}  // namespace

NodeSpec vision_spec() {
  return {"vision", [](const Config& c, const Config& profile) { return std::make_unique<VisionNode>(c, profile); }};
}

}  // namespace tandem::vision
