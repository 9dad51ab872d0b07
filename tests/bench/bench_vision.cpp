// Vision detection speed on the same rendered frames, in one run: plain full-frame
// detectMarkers (OpenCV defaults) as the baseline, then the vision service's path cold (full
// frame, sub-pixel + edge refinement, IPPE + LM) and ROI-tracked.
#include "camera/marker_renderer.hpp"
#include "vision/marker_tracker.hpp"

#include <tandem/frames.hpp>

#include <benchmark/benchmark.h>
#include <opencv2/aruco.hpp>

using namespace tandem;

namespace {

struct Frames {
  CellGeometry cell;
  std::vector<cv::Mat> images;
};

// 60 frames (2 s at 30 Hz) of the marker moving across the view at 0.1 m/s, 1.2 m below the camera.
const Frames& frames(int width, int height) {
  static std::map<int, Frames> cache;
  auto it = cache.find(width);
  if (it != cache.end()) return it->second;
  Frames f;
  f.cell.camera.width = width;
  f.cell.camera.height = height;
  const double fpx = 600.0 * width / 640;
  f.cell.camera.K = cv::Matx33d(fpx, 0, width / 2.0, 0, fpx, height / 2.0, 0, 0, 1);
  f.cell.camera.distortion = {-0.12, 0.05, 0.0004, -0.0003, 0.0};
  f.cell.marker.dictionary = cv::aruco::DICT_5X5_250;
  f.cell.marker.id = 1;
  camera::SceneParams sp;
  sp.camera = f.cell.camera;
  sp.dictionary = f.cell.marker.dictionary;
  camera::MarkerRenderer r(sp);
  for (int k = 0; k < 60; ++k) {
    Eigen::Isometry3d T_C_A = Eigen::Isometry3d::Identity();
    T_C_A.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
    T_C_A.translation() = Eigen::Vector3d(-0.2 + 0.1 * k / 30.0, 0.05, 1.2);
    camera::FrameRequest req;
    req.T_C_U = T_C_A * Eigen::Translation3d(0, 0, -0.19);
    req.T_C_A = T_C_A;
    f.images.push_back(r.render(req));
  }
  return cache.emplace(width, std::move(f)).first->second;
}

void BM_Baseline_DetectMarkersFullFrame(benchmark::State& state) {
  const Frames& f = frames(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
  auto dict = cv::aruco::getPredefinedDictionary(f.cell.marker.dictionary);
  auto params = cv::aruco::DetectorParameters::create();
  size_t i = 0;
  for (auto _ : state) {
    std::vector<std::vector<cv::Point2f>> c;
    std::vector<int> ids;
    cv::aruco::detectMarkers(f.images[i++ % f.images.size()], dict, c, ids, params);
    benchmark::DoNotOptimize(ids);
  }
}

void run_tracker(benchmark::State& state, bool roi) {
  const Frames& f = frames(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
  vision::TrackerParams p;
  p.roi_tracking = roi;
  p.max_normal_deviation_deg = 180;
  p.plane_constraint = false;
  vision::MarkerTracker tracker(p, f.cell);
  size_t i = 0;
  Utime t = 1000000;
  int64_t detected = 0;
  for (auto _ : state) {
    // back and forth along the path: a continuous motion, no jump at the end of the sequence
    const size_t n = f.images.size(), k = i++ % (2 * n);
    const auto d = tracker.process(f.images[k < n ? k : 2 * n - 1 - k], t += 33333, Eigen::Isometry3d::Identity());
    detected += d.detected;
  }
  state.counters["detected_fraction"] = static_cast<double>(detected) / static_cast<double>(state.iterations());
  state.counters["roi_hit_fraction"] =
      static_cast<double>(tracker.counters().roi_hits) / static_cast<double>(tracker.counters().frames);
}
void BM_Service_Cold_FullFrame(benchmark::State& s) { run_tracker(s, false); }
void BM_Service_RoiTracked(benchmark::State& s) { run_tracker(s, true); }

}  // namespace

BENCHMARK(BM_Baseline_DetectMarkersFullFrame)->Args({640, 480})->Args({1280, 720})->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Service_Cold_FullFrame)->Args({640, 480})->Args({1280, 720})->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Service_RoiTracked)->Args({640, 480})->Args({1280, 720})->Unit(benchmark::kMillisecond);
