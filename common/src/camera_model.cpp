#include "tandem/camera_model.hpp"

#include <yaml-cpp/yaml.h>

#include <fstream>
#include <sstream>

namespace tandem {
namespace {

[[noreturn]] void bad(const std::string& path, const std::string& why) { throw CalibrationError(path + ": " + why); }

void check(const std::string& path, const CameraIntrinsics& c) {
  if (c.width <= 0 || c.height <= 0) bad(path, "image_width/image_height must be positive");
  for (int i = 0; i < 9; ++i)
    if (!std::isfinite(c.K.val[i])) bad(path, "camera_matrix has a non-finite entry");
  if (c.fx() <= 0 || c.fy() <= 0) bad(path, "camera_matrix: fx and fy must be positive");
  if (c.distortion.size() != 4 && c.distortion.size() != 5 && c.distortion.size() != 8)
    bad(path, "distortion_coefficients must have 4, 5 or 8 values");
  for (double d : c.distortion)
    if (!std::isfinite(d)) bad(path, "distortion_coefficients has a non-finite entry");
}

CameraIntrinsics load_opencv(const std::string& path) {
  cv::FileStorage fs;
  try {
    if (!fs.open(path, cv::FileStorage::READ)) bad(path, "cannot open");
  } catch (const cv::Exception& e) {
    bad(path, std::string("not a valid OpenCV FileStorage file: ") + e.what());
  }
  CameraIntrinsics c;
  cv::Mat K, D;
  try {
    fs["camera_matrix"] >> K;
    fs["distortion_coefficients"] >> D;
  } catch (const cv::Exception& e) {
    bad(path, std::string("malformed matrix: ") + e.what());
  }
  if (K.empty()) bad(path, "missing camera_matrix");
  if (K.rows != 3 || K.cols != 3) bad(path, "camera_matrix must be 3x3");
  if (D.empty()) bad(path, "missing distortion_coefficients");
  K.convertTo(K, CV_64F);
  D.convertTo(D, CV_64F);
  c.K = cv::Matx33d(K);
  c.distortion.assign(D.begin<double>(), D.end<double>());
  if (fs["image_width"].empty() || fs["image_height"].empty()) bad(path, "missing image_width or image_height");
  c.width = static_cast<int>(fs["image_width"]);
  c.height = static_cast<int>(fs["image_height"]);
  return c;
}

std::vector<double> ros_matrix(const std::string& path, const YAML::Node& n, const char* key, size_t rows,
                               size_t cols) {
  if (!n[key]) bad(path, std::string("missing ") + key);
  const YAML::Node m = n[key];
  if (!m.IsMap() || !m["data"] || !m["data"].IsSequence()) bad(path, std::string(key) + " must be {rows, cols, data}");
  std::vector<double> data;
  try {
    data = m["data"].as<std::vector<double>>();
  } catch (const YAML::Exception&) {
    bad(path, std::string(key) + ".data must be numbers");
  }
  if (rows && m["rows"] && m["rows"].as<size_t>() != rows)
    bad(path, std::string(key) + ".rows must be " + std::to_string(rows));
  if (cols && m["cols"] && m["cols"].as<size_t>() != cols)
    bad(path, std::string(key) + ".cols must be " + std::to_string(cols));
  if (rows && cols && data.size() != rows * cols)
    bad(path, std::string(key) + ".data must have " + std::to_string(rows * cols) + " values");
  return data;
}

CameraIntrinsics load_ros(const std::string& path) {
  YAML::Node n;
  try {
    n = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    bad(path, "cannot open");
  } catch (const YAML::Exception& e) {
    bad(path, std::string("YAML syntax error: ") + e.what());
  }
  if (!n.IsMap()) bad(path, "not a calibration file (top level is not a map)");
  CameraIntrinsics c;
  try {
    if (!n["image_width"] || !n["image_height"]) bad(path, "missing image_width or image_height");
    c.width = n["image_width"].as<int>();
    c.height = n["image_height"].as<int>();
  } catch (const YAML::Exception&) {
    bad(path, "image_width/image_height must be integers");
  }
  const auto k = ros_matrix(path, n, "camera_matrix", 3, 3);
  c.K = cv::Matx33d(k.data());
  c.distortion = ros_matrix(path, n, "distortion_coefficients", 0, 0);
  if (n["distortion_model"] && n["distortion_model"].as<std::string>() != "plumb_bob" &&
      n["distortion_model"].as<std::string>() != "rational_polynomial")
    bad(path, "distortion_model must be plumb_bob or rational_polynomial");
  return c;
}

}  // namespace

CameraIntrinsics load_calibration(const std::string& path) {
  std::ifstream f(path);
  if (!f) bad(path, "cannot open");
  std::stringstream ss;
  ss << f.rdbuf();
  const std::string text = ss.str();
  CameraIntrinsics c = (text.rfind("%YAML:1.0", 0) == 0 || text.find("!!opencv-matrix") != std::string::npos)
                           ? load_opencv(path)
                           : load_ros(path);
  check(path, c);
  return c;
}

void save_calibration(const std::string& path, const CameraIntrinsics& c, double rms_px, int views) {
  cv::FileStorage fs(path, cv::FileStorage::WRITE);
  if (!fs.isOpened()) throw CalibrationError(path + ": cannot write");
  fs << "image_width" << c.width << "image_height" << c.height;
  fs << "camera_matrix" << cv::Mat(c.K);
  fs << "distortion_coefficients" << cv::Mat(c.distortion).t();
  fs << "reprojection_error_px" << rms_px << "views" << views;
}

}  // namespace tandem
