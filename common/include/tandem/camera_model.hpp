#pragma once
// Pinhole camera with OpenCV's plumb-bob distortion, and calibration files: OpenCV FileStorage
// YAML (camera_matrix, distortion_coefficients, image_width, image_height) and ROS ost.yaml
// (camera_matrix: {rows, cols, data}, distortion_coefficients: {…}, no !!opencv-matrix).
#include <opencv2/core.hpp>

#include <string>
#include <vector>

namespace tandem {

struct CameraIntrinsics {
  int width = 640, height = 480;  // px
  cv::Matx33d K = cv::Matx33d(600, 0, 320, 0, 600, 240, 0, 0, 1);
  std::vector<double> distortion{0, 0, 0, 0, 0};  // k1 k2 p1 p2 k3

  double fx() const { return K(0, 0); }
  double fy() const { return K(1, 1); }
  double cx() const { return K(0, 2); }
  double cy() const { return K(1, 2); }
};

class CalibrationError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Reads either format; throws CalibrationError naming the file and what is wrong.
CameraIntrinsics load_calibration(const std::string& path);
// Writes OpenCV FileStorage YAML with the RMS reprojection error (px).
void save_calibration(const std::string& path, const CameraIntrinsics& c, double rms_px, int views);

}  // namespace tandem
