// tandem_detect: offline ArUco detection on image files, one JSON object per image.
#include "vision/edge_refinement.hpp"
#include "vision/marker_pose.hpp"
#include "vision/marker_tracker.hpp"

#include <tandem/camera_model.hpp>
#include <tandem/cell_geometry.hpp>
#include <tandem/frames.hpp>

#include <tandem/cli.hpp>

#include <CLI/CLI.hpp>
#include <opencv2/aruco.hpp>
#include <opencv2/imgcodecs.hpp>

#include <cstdio>
#include <iostream>
#include <optional>
#include <sstream>

namespace {
std::string json_escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '"' || c == '\\') o += '\\';
    o += c;
  }
  return o;
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Detect ArUco markers in images; prints one JSON object per image"};
  std::string dict_name = "DICT_5X5_250", calib;  // the profile's and calibrate's dictionary
  int id = -1;
  double size = 0;
  std::vector<std::string> images;
  std::string refine = "subpix";
  app.add_option("--refine", refine,
                 "corner refinement: subpix (OpenCV) | edges (subpix, then fitted edge lines; needs --calib)")
      ->capture_default_str()
      ->check(CLI::IsMember({"subpix", "edges"}));
  app.add_option("--dict", dict_name, "ArUco dictionary")->capture_default_str();
  app.add_option("--id", id, "only this marker id");
  app.add_option("--size", size, "marker side (m), for the pose")->check(tandem::cli::positive_number());
  app.add_option("--calib", calib, "camera calibration (OpenCV YAML or ROS ost.yaml), for the pose");
  app.add_option("IMAGE", images, "image files")->required();
  tandem::cli::parse(app, argc, argv);

  const int dict_id = tandem::dictionary_by_name(dict_name);
  if (dict_id < 0) {
    std::cerr << "tandem detect: unknown dictionary '" << dict_name << "'\n";
    return 2;
  }
  std::optional<tandem::CameraIntrinsics> cam;
  if (!calib.empty()) {
    try {
      cam = tandem::load_calibration(calib);
    } catch (const tandem::CalibrationError& e) {
      std::cerr << "tandem detect: " << e.what() << "\n";
      return 2;
    }
  }
  if (refine == "edges" && !cam) {
    std::cerr << "tandem detect: --refine edges needs --calib (the edge lines are fitted in undistorted pixels)\n";
    return 2;
  }
  if ((size > 0) != cam.has_value()) {
    std::cerr << "tandem detect: the pose needs both --size and --calib\n";
    return 2;
  }
  auto dict = cv::aruco::getPredefinedDictionary(dict_id);
  auto params = tandem::vision::detector_parameters();
  int failures = 0;
  for (const auto& path : images) {
    cv::Mat img = cv::imread(path, cv::IMREAD_GRAYSCALE);
    if (img.empty()) {
      std::cerr << "tandem detect: cannot read image '" << path << "'\n";
      ++failures;
      continue;
    }
    if (cam && (img.cols != cam->width || img.rows != cam->height)) {
      // intrinsics of another resolution would give a wrong pose without a word
      std::cerr << "tandem detect: '" << path << "' is " << img.cols << "x" << img.rows << " but the calibration '"
                << calib << "' is for " << cam->width << "x" << cam->height << "\n";
      ++failures;
      continue;
    }
    std::vector<std::vector<cv::Point2f>> corners;
    std::vector<int> ids;
    cv::aruco::detectMarkers(img, dict, corners, ids, params);
    std::ostringstream o;
    o.precision(10);
    o << "{\"image\": \"" << json_escape(path) << "\", \"width\": " << img.cols << ", \"height\": " << img.rows
      << ", \"dictionary\": \"" << dict_name << "\", \"markers\": [";
    bool first = true;
    for (size_t i = 0; i < ids.size(); ++i) {
      if (id >= 0 && ids[i] != id) continue;
      if (refine == "edges" && cam) {
        std::array<cv::Point2f, 4> a{corners[i][0], corners[i][1], corners[i][2], corners[i][3]};
        tandem::vision::refine_corners_by_edges(img, a, cv::Mat(cam->K), cv::Mat(cam->distortion));
        corners[i].assign(a.begin(), a.end());
      }
      o << (first ? "" : ", ") << "{\"id\": " << ids[i] << ", \"corners\": [";
      first = false;
      for (int k = 0; k < 4; ++k) o << (k ? ", " : "") << "[" << corners[i][k].x << ", " << corners[i][k].y << "]";
      o << "]";
      if (cam && size > 0) {
        std::array<cv::Point2f, 4> c{corners[i][0], corners[i][1], corners[i][2], corners[i][3]};
        auto cands = tandem::vision::marker_pose_candidates(c, size, cv::Mat(cam->K), cv::Mat(cam->distortion));
        for (auto& cand : cands) tandem::vision::refine_pose(cand, c, size, cv::Mat(cam->K), cv::Mat(cam->distortion));
        if (!cands.empty()) {
          const auto& T = cands[0].T_C_A;
          const Eigen::Quaterniond q(T.linear());
          // the marker frame A in the camera frame C (OpenCV: x right, y down, z along the optical axis);
          // the quaternion in both orders, named, since ROS users read x,y,z,w
          o << ", \"pose\": {\"frame\": \"marker in camera (OpenCV optical: x right, y down, z forward)\", "
            << "\"position\": [" << T.translation().x() << ", " << T.translation().y() << ", " << T.translation().z()
            << "], \"orientation_wxyz\": [" << q.w() << ", " << q.x() << ", " << q.y() << ", " << q.z()
            << "], \"orientation_xyzw\": [" << q.x() << ", " << q.y() << ", " << q.z() << ", " << q.w()
            << "], \"distance\": " << T.translation().norm() << ", \"reprojection_error_px\": " << cands[0].rms_px;
          if (cands.size() > 1) o << ", \"alternative_reprojection_error_px\": " << cands[1].rms_px;
          o << "}";
        }
      }
      o << "}";
    }
    o << "]}";
    std::cout << o.str() << "\n";
  }
  return failures ? 1 : 0;
}
