#include "tandem/cell_geometry.hpp"

#include <tandem/arm_kinematics.hpp>
#include <tandem/frames.hpp>

#include <opencv2/aruco.hpp>

#include <utility>
#include <vector>

namespace tandem {

namespace {
// in the order the documentation lists them
const std::vector<std::pair<std::string, int>>& dictionary_names() {
  static const std::vector<std::pair<std::string, int>> names = {
      {"DICT_4X4_50", cv::aruco::DICT_4X4_50},
      {"DICT_4X4_100", cv::aruco::DICT_4X4_100},
      {"DICT_4X4_250", cv::aruco::DICT_4X4_250},
      {"DICT_4X4_1000", cv::aruco::DICT_4X4_1000},
      {"DICT_5X5_50", cv::aruco::DICT_5X5_50},
      {"DICT_5X5_100", cv::aruco::DICT_5X5_100},
      {"DICT_5X5_250", cv::aruco::DICT_5X5_250},
      {"DICT_5X5_1000", cv::aruco::DICT_5X5_1000},
      {"DICT_6X6_50", cv::aruco::DICT_6X6_50},
      {"DICT_6X6_100", cv::aruco::DICT_6X6_100},
      {"DICT_6X6_250", cv::aruco::DICT_6X6_250},
      {"DICT_6X6_1000", cv::aruco::DICT_6X6_1000},
      {"DICT_7X7_50", cv::aruco::DICT_7X7_50},
      {"DICT_7X7_100", cv::aruco::DICT_7X7_100},
      {"DICT_7X7_250", cv::aruco::DICT_7X7_250},
      {"DICT_7X7_1000", cv::aruco::DICT_7X7_1000},
      {"DICT_ARUCO_ORIGINAL", cv::aruco::DICT_ARUCO_ORIGINAL},
      {"DICT_APRILTAG_36h11", cv::aruco::DICT_APRILTAG_36h11}};
  return names;
}
}  // namespace

int dictionary_by_name(const std::string& name) {
  for (const auto& [n, id] : dictionary_names())
    if (n == name) return id;
  return -1;
}

int parse_dictionary(const Config& c, const std::string& key, std::string* name) {
  std::vector<std::string> names;
  for (const auto& [n, id] : dictionary_names()) names.push_back(n);
  const std::string n = c.choice(key, names, "ArUco dictionary of the marker");
  if (name) *name = n;
  return dictionary_by_name(n);
}

// the same shape as the arm base's T_U_B: one parser for both
Eigen::Isometry3d parse_transform(const Config& c) { return parse_isometry(c); }

CellGeometry parse_cell(const Config& cell) {
  CellGeometry g;
  Config cam = cell.section("camera", "The camera's intrinsics.");
  const std::string file =
      cam.string("calibration_file", "OpenCV or ROS ost.yaml calibration; empty: the values below", std::string());
  g.camera.width = static_cast<int>(cam.integer("width", 16, 16384, {"px", "image width"}));
  g.camera.height = static_cast<int>(cam.integer("height", 16, 16384, {"px", "image height"}));
  const double fx = cam.number("fx", 1, 1e6, {"px", "focal length along x"}),
               fy = cam.number("fy", 1, 1e6, {"px", "focal length along y"});
  const double cx = cam.number("cx", -1e5, 1e5, {"px", "principal point x"}),
               cy = cam.number("cy", -1e5, 1e5, {"px", "principal point y"});
  g.camera.K = cv::Matx33d(fx, 0, cx, 0, fy, cy, 0, 0, 1);
  g.camera.distortion = cam.numbers("distortion", 5, -100, 100, {"1", "distortion k1 k2 p1 p2 k3 (OpenCV)"},
                                    std::vector<double>{0, 0, 0, 0, 0});
  if (!file.empty()) {
    try {
      g.camera = load_calibration(file);
    } catch (const CalibrationError& e) {
      cam.fail("calibration_file", e.what());
    }
  }
  cam.finish();
  g.camera_on_arm =
      cell.choice("camera_mount", {"fixed", "arm"},
                  "arm: on the end-effector (ARM_STATE * T_E_C, the paper's eye-in-hand); fixed: at T_U_C") == "arm";
  g.T_U_C = parse_transform(cell.section("T_U_C", "Camera pose in U (camera_mount: fixed)."));
  g.T_E_C = parse_transform(cell.section("T_E_C", "Hand-eye: camera pose on the end-effector (camera_mount: arm)."));
  g.T_M_A = parse_transform(cell.section("T_M_A", "Marker pose on the robot."));
  Config m = cell.section("marker", "The ArUco marker on the robot.");
  g.marker.dictionary = parse_dictionary(m, "dictionary", &g.marker.dictionary_name);
  g.marker.id = static_cast<int>(m.integer("id", 0, 100000, {"1", "marker id in the dictionary"}));
  g.marker.side_m = m.number("side_m", 0.001, 10, {"m", "side of the marker's black square"});
  g.marker.plate_side_m =
      m.number("plate_side_m", 0.001, 10, {"m", "side of the white plate around it (at least side_m)"});
  m.check(g.marker.plate_side_m >= g.marker.side_m, "plate_side_m", "must not be below side_m");
  m.finish();
  cell.finish();
  return g;
}

}  // namespace tandem
