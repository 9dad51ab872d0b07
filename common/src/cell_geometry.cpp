#include "tandem/cell_geometry.hpp"

#include <tandem/frames.hpp>

#include <opencv2/aruco.hpp>

#include <map>

namespace tandem {

int dictionary_by_name(const std::string& name) {
  static const std::map<std::string, int> names = {{"DICT_4X4_50", cv::aruco::DICT_4X4_50},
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
  auto it = names.find(name);
  return it == names.end() ? -1 : it->second;
}

int parse_dictionary(const Config& c, const std::string& key, std::string* name) {
  const std::string n = c.string(key);
  const int d = dictionary_by_name(n);
  if (d < 0) c.fail(key, "unknown ArUco dictionary '" + n + "' (e.g. DICT_4X4_50, DICT_5X5_1000)");
  if (name) *name = n;
  return d;
}

Eigen::Isometry3d parse_transform(const Config& c) {
  auto p = c.numbers("position", 3, -100, 100);
  auto q = c.numbers("orientation", 4, -1, 1);
  const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  if (std::fabs(n - 1) > 1e-3) c.fail("orientation", "must be a unit quaternion w, x, y, z");
  const double wxyz[4] = {q[0], q[1], q[2], q[3]};
  return make_isometry(Eigen::Vector3d(p[0], p[1], p[2]), quat_from_wxyz(wxyz));
}

CellGeometry parse_cell(const Config& cell) {
  CellGeometry g;
  Config cam = cell.section("camera");
  const std::string file = cam.string("calibration_file");
  g.camera.width = static_cast<int>(cam.integer("width", 16, 16384));
  g.camera.height = static_cast<int>(cam.integer("height", 16, 16384));
  const double fx = cam.number("fx", 1, 1e6), fy = cam.number("fy", 1, 1e6);
  const double cx = cam.number("cx", -1e5, 1e5), cy = cam.number("cy", -1e5, 1e5);
  g.camera.K = cv::Matx33d(fx, 0, cx, 0, fy, cy, 0, 0, 1);
  g.camera.distortion = cam.numbers("distortion", 5, -100, 100);
  if (!file.empty()) {
    try {
      g.camera = load_calibration(file);
    } catch (const CalibrationError& e) {
      cam.fail("calibration_file", e.what());
    }
  }
  cam.finish();
  g.camera_on_arm = cell.choice("camera_mount", {"fixed", "arm"}) == "arm";
  g.T_U_C = parse_transform(cell.section("T_U_C"));
  g.T_E_C = parse_transform(cell.section("T_E_C"));
  g.T_M_A = parse_transform(cell.section("T_M_A"));
  Config m = cell.section("marker");
  g.marker.dictionary = parse_dictionary(m, "dictionary", &g.marker.dictionary_name);
  g.marker.id = static_cast<int>(m.integer("id", 0, 100000));
  g.marker.side_m = m.number("side_m", 0.001, 10);
  g.marker.plate_side_m = m.number("plate_side_m", g.marker.side_m, 10);
  m.finish();
  cell.finish();
  return g;
}

}  // namespace tandem
