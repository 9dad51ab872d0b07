// Vision detection and camera rendering speed on the same rendered frames, in one run, wall clock.
// Detection, on 60 frames of the marker moving across the view:
//  - BM_Baseline_DetectMarkers: plain full-frame detectMarkers (OpenCV defaults);
//  - BM_Peer_AprilTag3: AprilTag 3 (Debian's libapriltag, quad_decimate 2, tag36h11 rendered at
//    the same poses), when the library was found at configure time;
//  - BM_Service_Cold_FullResolution: the vision service's full-frame search as it was before the
//    decimated search (cold_decimation 1), sub-pixel + edge refinement, IPPE + LM;
//  - BM_Service_Cold_Decimated: the service's cold path (the search on a half-size image, corners
//    refined at full resolution);
//  - BM_Service_RoiTracked: the service tracking from frame to frame.
// Each row shows corner_err_mpx (median corner error against the rendered truth, 1/1000 px) and,
// once the baselines have run, pct_of_plain and pct_of_apriltag (its time in % of theirs).
// Rendering, on a moving robot with motion blur: BM_Baseline_RenderFullFrame (every pixel of
// every sub-exposure traced, cv::RNG noise) beside BM_Render with the camera fixed and moving.
// A benchmark whose path was not taken (e.g. the cold search fell back, the ROI was never hit)
// reports an error; ctest (vision_benchmarks_run) fails on that, never on a time.
#include "camera/marker_renderer.hpp"
#include "vision/marker_tracker.hpp"

#include <tandem/frames.hpp>

#include <benchmark/benchmark.h>
#include <opencv2/aruco.hpp>

#ifdef TANDEM_HAVE_APRILTAG
#include <apriltag/apriltag.h>
#include <apriltag/tag36h11.h>
#endif

#include <algorithm>
#include <chrono>
#include <map>
#include <string>

using namespace tandem;

namespace {

struct Frames {
  CellGeometry cell;
  std::vector<cv::Mat> images;
  std::vector<std::vector<cv::Point2d>> truth;  // the marker's corners as rendered
};

CellGeometry bench_cell(int width, int height, int dictionary) {
  CellGeometry c;
  c.camera.width = width;
  c.camera.height = height;
  const double fpx = 600.0 * width / 640;
  c.camera.K = cv::Matx33d(fpx, 0, width / 2.0, 0, fpx, height / 2.0, 0, 0, 1);
  c.camera.distortion = {-0.12, 0.05, 0.0004, -0.0003, 0.0};
  c.marker.dictionary = dictionary;
  c.marker.id = 1;
  return c;
}

// 60 frames (2 s at 30 Hz) of the marker moving across the view at 0.1 m/s, 1.2 m below the camera.
const Frames& frames(int width, int height, int dictionary = cv::aruco::DICT_5X5_250) {
  static std::map<std::tuple<int, int, int>, Frames> cache;
  const auto key = std::make_tuple(width, height, dictionary);
  auto it = cache.find(key);
  if (it != cache.end()) return it->second;
  Frames f;
  f.cell = bench_cell(width, height, dictionary);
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
    f.truth.push_back(r.project(T_C_A, r.marker_corners()));
  }
  return cache.emplace(key, std::move(f)).first->second;
}

// Wall ms/frame of the benchmarks that ran, by name and size, for the percentages.
std::map<std::string, double>& ms_per_frame() {
  static std::map<std::string, double> m;
  return m;
}
std::string size_key(const std::string& name, const benchmark::State& s) {
  return name + "/" + std::to_string(s.range(0)) + "x" + std::to_string(s.range(1));
}

// Times the loop body by wall clock (OpenCV's worker threads included), records it and adds its
// percentage of each baseline (detection: plain, apriltag; rendering: render_full) measured
// before it in this run.
template <class Body>
void timed(benchmark::State& state, const std::string& name, Body body) {
  const bool rendering = name.rfind("render", 0) == 0;
  const auto t0 = std::chrono::steady_clock::now();
  int64_t n = 0;
  for (auto _ : state) {
    body(n);
    ++n;
  }
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() /
                    static_cast<double>(std::max<int64_t>(1, n));
  ms_per_frame()[size_key(name, state)] = ms;
  for (const auto& [base, label] : {std::pair<std::string, std::string>{"plain", "pct_of_plain"},
                                    {"apriltag", "pct_of_apriltag"},
                                    {"render_full", "pct_of_full_frame"}}) {
    if (rendering != (base.rfind("render", 0) == 0)) continue;
    const auto b = ms_per_frame().find(size_key(base, state));
    if (b != ms_per_frame().end() && base != name) state.counters[label] = 100 * ms / b->second;
  }
}

// Median distance from each found corner to the nearest true corner (orders differ by method).
double median_corner_error_px(const std::vector<double>& errors) {
  if (errors.empty()) return INFINITY;
  std::vector<double> e = errors;
  std::nth_element(e.begin(), e.begin() + static_cast<std::ptrdiff_t>(e.size() / 2), e.end());
  return e[e.size() / 2];
}
template <class Points>
void add_corner_errors(const Points& found, const std::vector<cv::Point2d>& truth, std::vector<double>& errors) {
  for (const auto& c : found) {
    double best = INFINITY;
    for (const auto& t : truth) best = std::min(best, std::hypot(c.x - t.x, c.y - t.y));
    errors.push_back(best);
  }
}
void report_corners(benchmark::State& state, const std::vector<double>& errors, int64_t frames, int64_t found) {
  state.counters["corner_err_mpx"] = 1000 * median_corner_error_px(errors);
  state.counters["detected_pct"] =
      100.0 * static_cast<double>(found) / static_cast<double>(std::max<int64_t>(1, frames));
  if (found < frames) state.SkipWithError("the marker was not found in every frame");
}

void BM_Baseline_DetectMarkers(benchmark::State& state) {
  const Frames& f = frames(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
  auto dict = cv::aruco::getPredefinedDictionary(f.cell.marker.dictionary);
  auto params = cv::aruco::DetectorParameters::create();
  std::vector<double> errors;
  int64_t found = 0;
  timed(state, "plain", [&](int64_t i) {
    const size_t k = static_cast<size_t>(i) % f.images.size();
    std::vector<std::vector<cv::Point2f>> c;
    std::vector<int> ids;
    cv::aruco::detectMarkers(f.images[k], dict, c, ids, params);
    for (size_t j = 0; j < ids.size(); ++j)
      if (ids[j] == f.cell.marker.id) {
        ++found;
        add_corner_errors(c[j], f.truth[k], errors);
      }
  });
  report_corners(state, errors, state.iterations(), found);
}

#ifdef TANDEM_HAVE_APRILTAG
void BM_Peer_AprilTag3(benchmark::State& state) {
  const Frames& f =
      frames(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)), cv::aruco::DICT_APRILTAG_36h11);
  apriltag_family_t* family = tag36h11_create();
  apriltag_detector_t* det = apriltag_detector_create();
  apriltag_detector_add_family(det, family);
  det->quad_decimate = 2;
  det->nthreads = std::max(1, cv::getNumThreads());  // as many threads as OpenCV may use
  std::vector<double> errors;
  int64_t found = 0;
  timed(state, "apriltag", [&](int64_t i) {
    const size_t k = static_cast<size_t>(i) % f.images.size();
    const cv::Mat& img = f.images[k];
    image_u8_t im{img.cols, img.rows, static_cast<int32_t>(img.step[0]), img.data};
    zarray_t* found_tags = apriltag_detector_detect(det, &im);
    for (int j = 0; j < zarray_size(found_tags); ++j) {
      apriltag_detection_t* d;
      zarray_get(found_tags, j, &d);
      if (d->id != f.cell.marker.id) continue;
      ++found;
      // AprilTag puts pixel centres at +0.5 (a pixel spans [x, x + 1)); OpenCV at integers
      std::vector<cv::Point2d> c;
      for (const auto& p : d->p) c.emplace_back(p[0] - 0.5, p[1] - 0.5);
      add_corner_errors(c, f.truth[k], errors);
    }
    apriltag_detections_destroy(found_tags);
  });
  apriltag_detector_destroy(det);
  tag36h11_destroy(family);
  report_corners(state, errors, state.iterations(), found);
}
#endif

void run_tracker(benchmark::State& state, const std::string& name, bool roi, int decimation) {
  const Frames& f = frames(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
  vision::TrackerParams p;
  p.roi_tracking = roi;
  p.cold_decimation = decimation;
  p.plane_constraint = false;
  vision::MarkerTracker tracker(p, f.cell);
  // the camera looks straight down (the frames' marker faces it): the normal prior holds
  const Eigen::Isometry3d T_U_C(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()));
  Utime t = 1000000;
  int64_t found = 0, posed = 0;
  std::vector<double> errors;
  // tracking: two frames found before the timing, so that every timed frame can take the ROI
  const size_t first = roi ? 2 : 0;
  for (size_t k = 0; k < first; ++k) tracker.process(f.images[k], t += 33333, T_U_C);
  timed(state, name, [&](int64_t i) {
    // back and forth along the path: a continuous motion, no jump at the end of the sequence
    const size_t n = f.images.size(), k = (first + static_cast<size_t>(i)) % (2 * n), frame = k < n ? k : 2 * n - 1 - k;
    const auto d = tracker.process(f.images[frame], t += 33333, T_U_C);
    posed += d.detected;
    if (d.reason == "absent") return;
    ++found;
    add_corner_errors(d.corners, f.truth[frame], errors);
  });
  const auto& c = tracker.counters();
  report_corners(state, errors, state.iterations(), found);
  state.counters["posed_pct"] = 100.0 * static_cast<double>(posed) / static_cast<double>(state.iterations());
  state.counters["roi_hit_pct"] = 100.0 * static_cast<double>(c.roi_hits) / static_cast<double>(c.frames);
  state.counters["decimated_pct"] =
      100.0 * static_cast<double>(c.decimated_hits) / static_cast<double>(std::max<int64_t>(1, c.full_frame_searches));
  // the path each benchmark is named for
  if (roi && c.roi_hits == 0) state.SkipWithError("the ROI path was never taken");
  if (!roi && decimation > 1 && c.decimated_hits != c.full_frame_searches)
    state.SkipWithError("a cold search did not find the marker in the decimated image");
  if (!roi && decimation == 1 && c.decimated_hits != 0) state.SkipWithError("the decimated search ran");
}
void BM_Service_Cold_FullResolution(benchmark::State& s) { run_tracker(s, "cold_full", false, 1); }
void BM_Service_Cold_Decimated(benchmark::State& s) { run_tracker(s, "cold", false, 2); }
void BM_Service_RoiTracked(benchmark::State& s) { run_tracker(s, "roi", true, 2); }

// The sim cell's view: the camera 0.5 m above the moving marker (0.1 m/s, turning), 8 ms
// exposure (motion blur), the arm's camera moving with it unless `fixed_camera`.
std::vector<camera::FrameRequest> render_requests(bool fixed_camera) {
  std::vector<camera::FrameRequest> out;
  for (int k = 0; k < 30; ++k) {
    auto marker_at = [&](double t) {
      Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
      T.linear() =
          (Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()) * Eigen::AngleAxisd(0.3 * t, Eigen::Vector3d::UnitZ()))
              .toRotationMatrix();
      T.translation() = Eigen::Vector3d(-0.05 + 0.1 * t, 0.02, 0.5);
      return T;
    };
    const double t = k / 30.0;
    camera::FrameRequest r;
    r.T_C_A = marker_at(t);
    r.T_C_A_start = marker_at(t - 0.004);
    r.T_C_A_end = marker_at(t + 0.004);
    // the table 0.19 m under the marker; a moving camera sees it shifted by the arm's motion
    Eigen::Isometry3d T_C_U = marker_at(0) * Eigen::Translation3d(0, 0, -0.19);
    if (!fixed_camera) T_C_U = Eigen::Translation3d(-0.08 * t, 0.01 * t, 0) * T_C_U;
    r.T_C_U = T_C_U;
    out.push_back(r);
  }
  return out;
}

camera::SceneParams render_scene(int width, int height) {
  camera::SceneParams sp;
  sp.camera = bench_cell(width, height, cv::aruco::DICT_5X5_250).camera;
  sp.dictionary = cv::aruco::DICT_5X5_250;
  return sp;
}

void BM_Baseline_RenderFullFrame(benchmark::State& state) {
  camera::MarkerRenderer r(render_scene(static_cast<int>(state.range(0)), static_cast<int>(state.range(1))));
  const auto req = render_requests(false);
  timed(state, "render_full", [&](int64_t i) {
    benchmark::DoNotOptimize(r.render_full_frame(req[static_cast<size_t>(i) % req.size()]).data);
  });
}

void run_render(benchmark::State& state, bool fixed_camera) {
  camera::MarkerRenderer r(render_scene(static_cast<int>(state.range(0)), static_cast<int>(state.range(1))));
  const auto req = render_requests(fixed_camera);
  timed(state, fixed_camera ? "render_fixed" : "render_moving",
        [&](int64_t i) { benchmark::DoNotOptimize(r.render(req[static_cast<size_t>(i) % req.size()]).data); });
  const auto& s = r.stats();
  const double frame_px = static_cast<double>(state.range(0) * state.range(1));
  state.counters["region_pct"] =
      100.0 * static_cast<double>(s.region_pixels) / (static_cast<double>(s.frames) * frame_px);
  state.counters["background_traced_pct"] =
      100.0 * static_cast<double>(s.background_renders) / static_cast<double>(s.frames);
  if (s.last_region.empty()) state.SkipWithError("no plate region was rendered");
  if (fixed_camera && s.background_renders != 1) state.SkipWithError("the fixed camera's background was re-traced");
  if (!fixed_camera && s.background_renders != s.frames)
    state.SkipWithError("the moving camera's background was not traced per frame");
}
void BM_Render_MovingCamera(benchmark::State& s) { run_render(s, false); }
void BM_Render_FixedCamera(benchmark::State& s) { run_render(s, true); }

}  // namespace

BENCHMARK(BM_Baseline_DetectMarkers)->Args({640, 480})->Args({1280, 720})->Unit(benchmark::kMillisecond)->UseRealTime();
#ifdef TANDEM_HAVE_APRILTAG
BENCHMARK(BM_Peer_AprilTag3)->Args({640, 480})->Args({1280, 720})->Unit(benchmark::kMillisecond)->UseRealTime();
#endif
BENCHMARK(BM_Service_Cold_FullResolution)
    ->Args({640, 480})
    ->Args({1280, 720})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_Service_Cold_Decimated)->Args({640, 480})->Args({1280, 720})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Service_RoiTracked)->Args({640, 480})->Args({1280, 720})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Baseline_RenderFullFrame)->Args({640, 480})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Render_MovingCamera)->Args({640, 480})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Render_FixedCamera)->Args({640, 480})->Unit(benchmark::kMillisecond)->UseRealTime();
