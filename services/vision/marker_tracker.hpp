#pragma once
// The vision core (Sect. 4.2): ArUco detection with sub-pixel corners, pose by IPPE (both
// solutions) refined with Levenberg-Marquardt, flip rejection, ROI tracking, and the robot's
// position in U through the camera pose. Pure: images and camera poses come in with their time.
#include <tandem/cell_geometry.hpp>
#include <tandem/time.hpp>

#include <Eigen/Geometry>
#include <opencv2/aruco.hpp>
#include <opencv2/core.hpp>

#include <array>
#include <optional>
#include <string>

namespace tandem::vision {

struct TrackerParams {
  bool roi_tracking = true;
  bool edge_refinement = true;  // after CORNER_REFINE_SUBPIX: corners from fitted edge lines
  // The full-frame search (first frame, re-acquisition) looks for the marker in an image this
  // many times smaller, then refines its corners in the full image (1: search at full size).
  int cold_decimation = 2;
  double roi_margin = 0.5;           // ROI = predicted marker box grown by this many marker widths
  double track_timeout_s = 0.5;      // older tracks are not used for ROI or flip checks
  double max_reprojection_px = 2.0;  // worse fits are rejected
  // Flip handling: drop IPPE solutions whose marker normal is further than this from U's +z
  // (the marker lies flat on the robot; 180 turns the prior off) ...
  double max_normal_deviation_deg = 35;
  // ... prefer the solution consistent with the previous pose and reject a change above this ...
  double max_rotation_change_deg = 25;
  // ... and, with no previous pose, when both solutions fit about equally well (error ratio
  // below `ambiguity_ratio`) yet differ by more than `ambiguity_deg`: take the more upright one
  // if the normal prior is on (below 90 deg), else reject.
  double ambiguity_ratio = 1.5;
  double ambiguity_deg = 4;
  // The robot stands on the flat table: intersect the marker centre's ray with the marker's
  // known height instead of trusting PnP depth, and keep the robot upright (yaw only).
  bool plane_constraint = true;
  double table_z_m = 0.0;
};

struct Detection {
  bool detected = false;
  std::string reason;  // why not detected / rejected ("absent", "flip", …)
  int id = -1;
  std::array<cv::Point2f, 4> corners{};  // px, TL TR BR BL
  Eigen::Isometry3d T_C_A = Eigen::Isometry3d::Identity();
  Eigen::Vector3d robot_U = Eigen::Vector3d::Zero();  // robot origin M in U
  double reprojection_px = 0;
  bool used_roi = false;
  bool used_decimated = false;  // found by the decimated full-frame search
};

struct TrackerCounters {
  int64_t frames = 0, detected = 0, roi_hits = 0, roi_misses = 0, rejected_flip = 0, rejected_ambiguous = 0,
          rejected_reprojection = 0, rejected_normal = 0, edge_refined = 0;
  int64_t full_frame_searches = 0, decimated_hits = 0;  // the cold path, and its finds
};

cv::Ptr<cv::aruco::DetectorParameters> detector_parameters();

class MarkerTracker {
 public:
  MarkerTracker(const TrackerParams& p, const CellGeometry& cell);
  Detection process(const cv::Mat& gray, Utime t, const Eigen::Isometry3d& T_U_C);
  const TrackerCounters& counters() const { return c_; }
  // Tells the tracker where the robot is expected (e.g. ROBOT_POSITION), for the ROI.
  void hint(Utime t, const Eigen::Vector3d& robot_U);

 private:
  bool detect(const cv::Mat& gray, const cv::Rect& roi, const cv::Ptr<cv::aruco::DetectorParameters>& params,
              std::array<cv::Point2f, 4>& corners) const;
  bool detect_decimated(const cv::Mat& gray, std::array<cv::Point2f, 4>& corners);
  struct Roi {
    cv::Rect box;
    double marker_px;  // expected marker width
  };
  std::optional<Roi> predicted_roi(Utime t, const Eigen::Isometry3d& T_U_C, const cv::Size& size) const;

  TrackerParams p_;
  CellGeometry cell_;
  cv::Ptr<cv::aruco::Dictionary> dict_;
  cv::Ptr<cv::aruco::DetectorParameters> params_, roi_params_, decimated_params_;
  cv::Mat decimated_;  // the last decimated frame (kept: no allocation per search)
  cv::Mat K_, D_;
  struct Track {
    Utime t;
    std::array<cv::Point2f, 4> corners;
    Eigen::Isometry3d T_U_A;
  };
  std::optional<Track> last_, before_last_;
  std::optional<std::pair<Utime, Eigen::Vector3d>> hint_;
  TrackerCounters c_;
};

}  // namespace tandem::vision
