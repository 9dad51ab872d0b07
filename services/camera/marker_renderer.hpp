#pragma once
// Renders what a camera sees of an ArUco marker on the robot's top plate over a textured table:
// true perspective through the configured intrinsics and lens distortion (per-pixel rays from
// the distortion model), supersampled edges, motion blur by integrating over the exposure,
// uneven lighting (vignetting, gradient), shot and read noise, and occluders. Pure and seeded;
// the accuracy tests render through this same class.
#include <tandem/camera_model.hpp>
#include <tandem/rng.hpp>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <optional>
#include <vector>

namespace tandem::camera {

struct SceneParams {
  CameraIntrinsics camera;
  int dictionary = 0;  // cv::aruco::PREDEFINED_DICTIONARY_NAME
  int marker_id = 1;
  double marker_side_m = 0.10;  // black square side
  double plate_side_m = 0.14;   // white top plate around it (quiet zone), square
  double table_z_m = 0.0;       // table plane in U
  int supersample = 2;          // per axis
  double exposure_s = 0.008;
  double read_noise_dn = 1.5;  // grey levels, white noise
  double shot_noise = 0.04;    // sigma = shot_noise * sqrt(intensity)
  double vignetting = 0.25;    // relative darkening at the image corner
  double gradient = 0.15;      // relative left-to-right illumination change
  double ambient = 1.0;        // overall gain
  uint64_t seed = 5;
  // Instead of the marker on its plate: a planar target image (e.g. a calibration board) of
  // board_width_m x board_height_m centred on A, facing +z.
  cv::Mat board;
  double board_width_m = 0, board_height_m = 0;
};

enum class Occluder { None, Full, Corner };

struct FrameRequest {
  Eigen::Isometry3d T_C_U;                                  // world (table) into camera
  std::optional<Eigen::Isometry3d> T_C_A;                   // marker at mid-exposure; nothing: no robot in view
  std::optional<Eigen::Isometry3d> T_C_A_start, T_C_A_end;  // over the exposure, for motion blur
  Occluder occluder = Occluder::None;
};

class MarkerRenderer {
 public:
  explicit MarkerRenderer(const SceneParams& p);
  // An 8-bit grey image of the camera's size.
  cv::Mat render(const FrameRequest& f);
  const SceneParams& params() const { return p_; }
  // The marker's corners in A (m): TL, TR, BR, BL as OpenCV's detector orders them.
  std::vector<cv::Point3d> marker_corners() const;
  // Projects points in C with the camera model (tests' ground truth).
  std::vector<cv::Point2d> project(const Eigen::Isometry3d& T_C_A, const std::vector<cv::Point3d>& pts_A) const;

 private:
  void accumulate(const Eigen::Isometry3d& T_C_U, const std::optional<Eigen::Isometry3d>& T_C_A, Occluder occ,
                  const cv::Rect& plate_box, cv::Mat& acc) const;
  double plate_value(const Eigen::Matrix3d& Hm, const Eigen::Vector3d& r, Occluder occ) const;
  cv::Rect plate_box(const Eigen::Isometry3d& T_C_A) const;
  double table_albedo(double x, double y) const;
  SceneParams p_;
  Rng rng_;
  cv::RNG noise_rng_;
  cv::Mat rays_;        // CV_64FC2, supersampled grid of undistorted normalised coordinates
  cv::Mat rays1_;       // CV_64FC2, one ray per pixel centre
  cv::Mat marker_img_;  // CV_8U marker with its black border, one pixel per cell sub-square
  cv::Mat table_tex_;   // CV_32F albedo of the table, 1 px = 1 mm
  cv::Mat gain_;        // CV_32F illumination per output pixel
};

}  // namespace tandem::camera
