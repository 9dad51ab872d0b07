#include "calibration.hpp"

#include <opencv2/aruco/charuco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <stdexcept>

namespace tandem {
namespace {
cv::Ptr<cv::aruco::CharucoBoard> board_of(const CalibrationTarget& t) {
  return cv::aruco::CharucoBoard::create(t.squares_x, t.squares_y, static_cast<float>(t.square_m),
                                         static_cast<float>(t.marker_m),
                                         cv::aruco::getPredefinedDictionary(t.dictionary));
}
}  // namespace

cv::Mat draw_target(const CalibrationTarget& t, int px) {
  cv::Mat img;
  if (t.charuco) {
    board_of(t)->draw(cv::Size(t.squares_x * px, t.squares_y * px), img, 0, 1);
    return img;
  }
  img = cv::Mat(t.squares_y * px, t.squares_x * px, CV_8U, cv::Scalar(255));
  for (int y = 0; y < t.squares_y; ++y)
    for (int x = 0; x < t.squares_x; ++x)
      if ((x + y) % 2 == 0) img(cv::Rect(x * px, y * px, px, px)).setTo(0);
  return img;
}

CalibrationResult calibrate_from_images(const std::vector<cv::Mat>& images, const CalibrationTarget& t) {
  if (images.empty()) throw std::runtime_error("no images");
  const cv::Size size = images.front().size();
  CalibrationResult r;
  r.camera.width = size.width;
  r.camera.height = size.height;
  cv::Mat K, D;
  if (t.charuco) {
    auto board = board_of(t);
    auto params = cv::aruco::DetectorParameters::create();
    std::vector<cv::Mat> all_corners, all_ids;
    for (const auto& img : images) {
      std::vector<std::vector<cv::Point2f>> mc;
      std::vector<int> mid;
      cv::aruco::detectMarkers(img, board->dictionary, mc, mid, params);
      if (mid.size() < 4) continue;
      cv::Mat cc, ci;
      cv::aruco::interpolateCornersCharuco(mc, mid, img, board, cc, ci);
      if (ci.total() < 6) continue;
      all_corners.push_back(cc);
      all_ids.push_back(ci);
    }
    r.views = static_cast<int>(all_corners.size());
    if (r.views < 4)
      throw std::runtime_error("the ChArUco board was found in only " + std::to_string(r.views) + " views (need 4)");
    r.rms_px = cv::aruco::calibrateCameraCharuco(all_corners, all_ids, board, size, K, D);
  } else {
    const cv::Size inner(t.squares_x - 1, t.squares_y - 1);
    std::vector<cv::Point3f> obj;
    for (int y = 0; y < inner.height; ++y)
      for (int x = 0; x < inner.width; ++x)
        obj.emplace_back(static_cast<float>(x * t.square_m), static_cast<float>(y * t.square_m), 0.f);
    std::vector<std::vector<cv::Point3f>> objs;
    std::vector<std::vector<cv::Point2f>> imgs;
    for (const auto& img : images) {
      std::vector<cv::Point2f> c;
      if (!cv::findChessboardCorners(img, inner, c, cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE))
        continue;
      cv::cornerSubPix(img, c, cv::Size(5, 5), cv::Size(-1, -1),
                       cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 40, 0.001));
      objs.push_back(obj);
      imgs.push_back(c);
    }
    r.views = static_cast<int>(imgs.size());
    if (r.views < 4)
      throw std::runtime_error("the chessboard was found in only " + std::to_string(r.views) + " views (need 4)");
    r.rms_px = cv::calibrateCamera(objs, imgs, size, K, D, cv::noArray(), cv::noArray());
  }
  r.camera.K = cv::Matx33d(K);
  r.camera.distortion.assign(D.begin<double>(), D.end<double>());
  return r;
}

CalibrationResult calibrate_from_folder(const std::string& folder, const CalibrationTarget& t) {
  std::vector<std::string> files;
  if (!std::filesystem::is_directory(folder)) throw std::runtime_error("'" + folder + "' is not a folder");
  for (const auto& e : std::filesystem::directory_iterator(folder)) {
    std::string ext = e.path().extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
    if (ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".bmp" || ext == ".tif" || ext == ".tiff")
      files.push_back(e.path().string());
  }
  std::sort(files.begin(), files.end());
  std::vector<cv::Mat> images;
  for (const auto& f : files) {
    cv::Mat img = cv::imread(f, cv::IMREAD_GRAYSCALE);
    if (img.empty()) throw std::runtime_error("cannot read image '" + f + "'");
    if (!images.empty() && img.size() != images.front().size())
      throw std::runtime_error("'" + f + "' differs in size from the other images");
    images.push_back(img);
  }
  return calibrate_from_images(images, t);
}

CalibrationResult calibrate_from_camera(const std::string& device, int frames, const CalibrationTarget& t) {
  cv::VideoCapture cap(device);
  if (!cap.isOpened()) throw std::runtime_error("cannot open camera '" + device + "'");
  std::vector<cv::Mat> images;
  cv::Mat frame, gray;
  for (int i = 0; static_cast<int>(images.size()) < frames && i < frames * 30; ++i) {
    if (!cap.read(frame) || frame.empty()) break;
    if (i % 10) continue;  // spread the views over time: move the board between them
    if (frame.channels() == 3)
      cv::cvtColor(frame, gray, cv::COLOR_BGR2GRAY);
    else
      gray = frame;
    images.push_back(gray.clone());
  }
  return calibrate_from_images(images, t);
}

std::vector<std::string> implausible(const CalibrationResult& r) {
  std::vector<std::string> why;
  const auto& c = r.camera;
  char b[160];
  if (r.rms_px > 1.0) {
    std::snprintf(b, sizeof b, "RMS reprojection error %.2f px (over 1 px)", r.rms_px);
    why.emplace_back(b);
  }
  const double w = c.width, h = c.height;
  if (c.fx() < 0.2 * w || c.fx() > 5 * w || c.fy() < 0.2 * w || c.fy() > 5 * w) {
    std::snprintf(b, sizeof b, "focal length fx %.1f fy %.1f px for a %dx%d image", c.fx(), c.fy(), c.width, c.height);
    why.emplace_back(b);
  } else if (std::fabs(c.fx() - c.fy()) > 0.1 * std::max(c.fx(), c.fy())) {
    std::snprintf(b, sizeof b, "fx %.1f and fy %.1f differ by over 10 %%", c.fx(), c.fy());
    why.emplace_back(b);
  }
  if (std::fabs(c.cx() - w / 2) > w / 4 || std::fabs(c.cy() - h / 2) > h / 4) {
    std::snprintf(b, sizeof b, "principal point (%.1f, %.1f) far from the image centre", c.cx(), c.cy());
    why.emplace_back(b);
  }
  for (size_t k = 0; k < c.distortion.size(); ++k)
    if (!std::isfinite(c.distortion[k]) || std::fabs(c.distortion[k]) > 10) {
      std::snprintf(b, sizeof b, "distortion coefficient %zu is %.3g", k, c.distortion[k]);
      why.emplace_back(b);
    }
  return why;
}

}  // namespace tandem
