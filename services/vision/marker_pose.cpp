#include "marker_pose.hpp"

#include <opencv2/calib3d.hpp>

#include <algorithm>

namespace tandem::vision {

std::vector<cv::Point3d> marker_object_points(double side) {
  const double h = side / 2;
  return {{-h, h, 0}, {h, h, 0}, {h, -h, 0}, {-h, -h, 0}};
}

namespace {

double rms_of(const std::vector<cv::Point3d>& obj, const std::vector<cv::Point2d>& img, const cv::Mat& r,
              const cv::Mat& t, const cv::Mat& K, const cv::Mat& D) {
  std::vector<cv::Point2d> proj;
  cv::projectPoints(obj, r, t, K, D, proj);
  double s = 0;
  for (size_t k = 0; k < proj.size(); ++k)
    s += (proj[k].x - img[k].x) * (proj[k].x - img[k].x) + (proj[k].y - img[k].y) * (proj[k].y - img[k].y);
  return std::sqrt(s / static_cast<double>(proj.size()));
}

Eigen::Isometry3d to_isometry(const cv::Mat& r, const cv::Mat& t) {
  cv::Matx33d R;
  cv::Rodrigues(r, R);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) T.linear()(a, b) = R(a, b);
  T.translation() = Eigen::Vector3d(t.at<double>(0), t.at<double>(1), t.at<double>(2));
  return T;
}

void to_vectors(const Eigen::Isometry3d& T, cv::Mat& r, cv::Mat& t) {
  cv::Matx33d R;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) R(a, b) = T.linear()(a, b);
  cv::Rodrigues(R, r);
  t = (cv::Mat_<double>(3, 1) << T.translation().x(), T.translation().y(), T.translation().z());
}

}  // namespace

std::vector<PoseCandidate> marker_pose_candidates(const std::array<cv::Point2f, 4>& corners, double side,
                                                  const cv::Mat& K, const cv::Mat& D) {
  const std::vector<cv::Point3d> obj = marker_object_points(side);
  const std::vector<cv::Point2d> img(corners.begin(), corners.end());
  std::vector<cv::Mat> rvecs, tvecs;
  cv::solvePnPGeneric(obj, img, K, D, rvecs, tvecs, false, cv::SOLVEPNP_IPPE_SQUARE);
  std::vector<PoseCandidate> out;
  for (size_t i = 0; i < rvecs.size(); ++i)
    out.push_back({to_isometry(rvecs[i], tvecs[i]), rms_of(obj, img, rvecs[i], tvecs[i], K, D)});
  std::sort(out.begin(), out.end(), [](const PoseCandidate& a, const PoseCandidate& b) { return a.rms_px < b.rms_px; });
  return out;
}

void refine_pose(PoseCandidate& c, const std::array<cv::Point2f, 4>& corners, double side, const cv::Mat& K,
                 const cv::Mat& D) {
  const std::vector<cv::Point3d> obj = marker_object_points(side);
  const std::vector<cv::Point2d> img(corners.begin(), corners.end());
  cv::Mat r, t;
  to_vectors(c.T_C_A, r, t);
  cv::solvePnPRefineLM(obj, img, K, D, r, t);
  c.T_C_A = to_isometry(r, t);
  c.rms_px = rms_of(obj, img, r, t, K, D);
}

}  // namespace tandem::vision
