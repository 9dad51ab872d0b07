#pragma once
// The cell's fixed geometry, shared by the vision-stage services (profile section `cell`):
// camera intrinsics, the camera's mounting (fixed in U, or on the arm through T_E_C), the marker
// and where it sits on the robot (T_M_A).
#include <tandem/camera_model.hpp>
#include <tandem/config.hpp>

#include <Eigen/Geometry>

#include <string>

namespace tandem {

struct MarkerSpec {
  std::string dictionary_name = "DICT_4X4_50";
  int dictionary = 0;  // cv::aruco::PREDEFINED_DICTIONARY_NAME
  int id = 1;
  double side_m = 0.10;  // black square
  double plate_side_m = 0.14;
};

struct CellGeometry {
  CameraIntrinsics camera;
  bool camera_on_arm = false;                               // true: T_U_C = T_U_E(ARM_STATE) * T_E_C
  Eigen::Isometry3d T_U_C = Eigen::Isometry3d::Identity();  // fixed camera
  Eigen::Isometry3d T_E_C = Eigen::Isometry3d::Identity();  // hand-eye
  Eigen::Isometry3d T_M_A = Eigen::Isometry3d::Identity();  // marker on the robot
  MarkerSpec marker;
};

// Reads `cell` strictly (and finishes it). The intrinsics come from `camera.calibration_file`
// (OpenCV or ROS format) when it is not empty, else from the inline values.
CellGeometry parse_cell(const Config& cell);
// A {position: [x,y,z], orientation: [w,x,y,z]} map.
Eigen::Isometry3d parse_transform(const Config& c);
// "DICT_4X4_50" -> cv::aruco id; throws ConfigError through c.fail on an unknown name.
int parse_dictionary(const Config& c, const std::string& key, std::string* name = nullptr);
int dictionary_by_name(const std::string& name);  // -1 if unknown

}  // namespace tandem
