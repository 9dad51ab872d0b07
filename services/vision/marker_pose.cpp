#include "marker_pose.hpp"

#include <opencv2/calib3d.hpp>

#include <algorithm>

namespace tandem::vision {

std::vector<cv::Point3d> marker_object_points(double side) {
  const double h = side / 2;
  return {{-h, h, 0}, {h, h, 0}, {h, -h, 0}, {-h, -h, 0}};
}

std::vector<PoseCandidate> marker_pose_candidates(const std::array<cv::Point2f, 4>& corners, double side,
                                                  const cv::Mat& K, const cv::Mat& D) {
  const std::vector<cv::Point3d> obj = marker_object_points(side);
  const std::vector<cv::Point2d> img(corners.begin(), corners.end());
  std::vector<cv::Mat> rvecs, tvecs;
  cv::solvePnPGeneric(obj, img, K, D, rvecs, tvecs, false, cv::SOLVEPNP_IPPE_SQUARE);
  std::vector<PoseCandidate> out;
  for (size_t i = 0; i < rvecs.size(); ++i) {
    cv::Mat r = rvecs[i].clone(), t = tvecs[i].clone();
    cv::solvePnPRefineLM(obj, img, K, D, r, t);
    std::vector<cv::Point2d> proj;
    cv::projectPoints(obj, r, t, K, D, proj);
    double s = 0;
    for (size_t k = 0; k < 4; ++k) s += (proj[k].x - img[k].x) * (proj[k].x - img[k].x) + (proj[k].y - img[k].y) * (proj[k].y - img[k].y);
    cv::Matx33d R;
    cv::Rodrigues(r, R);
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) T.linear()(a, b) = R(a, b);
    T.translation() = Eigen::Vector3d(t.at<double>(0), t.at<double>(1), t.at<double>(2));
    out.push_back({T, std::sqrt(s / 4)});
  }
  std::sort(out.begin(), out.end(), [](const PoseCandidate& a, const PoseCandidate& b) { return a.rms_px < b.rms_px; });
  return out;
}

}  // namespace tandem::vision
