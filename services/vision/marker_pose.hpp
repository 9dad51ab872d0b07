#pragma once
// Pose of a square marker from its four corners: both IPPE solutions (SOLVEPNP_IPPE_SQUARE) with
// their reprojection errors, best fit first; the chosen one is then refined with
// Levenberg-Marquardt (solvePnPRefineLM).
// (estimatePoseSingleMarkers is not used: in OpenCV 4.6.0 it ignores the chosen method.)
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <array>
#include <vector>

namespace tandem::vision {

struct PoseCandidate {
  Eigen::Isometry3d T_C_A;  // marker A in camera C
  double rms_px;            // RMS reprojection error over the four corners
};

// corners: TL, TR, BR, BL (px, distorted image); side: black square side (m).
std::vector<PoseCandidate> marker_pose_candidates(const std::array<cv::Point2f, 4>& corners, double side,
                                                  const cv::Mat& K, const cv::Mat& D);
// Levenberg-Marquardt refinement of one candidate; updates its pose and error.
void refine_pose(PoseCandidate& c, const std::array<cv::Point2f, 4>& corners, double side, const cv::Mat& K,
                 const cv::Mat& D);
std::vector<cv::Point3d> marker_object_points(double side);

}  // namespace tandem::vision
