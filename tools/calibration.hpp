#pragma once
// Intrinsic calibration from views of a ChArUco board (cv::aruco::calibrateCameraCharuco) or a
// chessboard (cv::calibrateCamera).
#include <tandem/camera_model.hpp>

#include <opencv2/core.hpp>

#include <string>
#include <vector>

namespace tandem {

struct CalibrationTarget {
  bool charuco = true;
  int squares_x = 7, squares_y = 5;  // squares (chessboard: inner corners are one fewer)
  double square_m = 0.04, marker_m = 0.03;
  int dictionary = 0;
};

struct CalibrationResult {
  CameraIntrinsics camera;
  double rms_px = 0;
  int views = 0;
};

// Throws std::runtime_error if fewer than 4 views show the target.
CalibrationResult calibrate_from_images(const std::vector<cv::Mat>& gray, const CalibrationTarget& t);
CalibrationResult calibrate_from_folder(const std::string& folder, const CalibrationTarget& t);
// What makes a result implausible, one reason each (empty: plausible): RMS over 1 px, a focal
// length outside 0.2-5x the image width or fx/fy apart by over 10 %, the principal point outside
// the middle half of the image, a distortion coefficient over 10 in magnitude.
std::vector<std::string> implausible(const CalibrationResult& r);
CalibrationResult calibrate_from_camera(const std::string& device, int frames, const CalibrationTarget& t);
// An image of the board (for printing, and for the renderer in tests).
cv::Mat draw_target(const CalibrationTarget& t, int px_per_square);

}  // namespace tandem
