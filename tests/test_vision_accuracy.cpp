// Vision accuracy on frames from the camera service's own renderer, with ground truth from the
// render: a grid of poses, moving sequences (no flips), and background-only frames.
#include "camera/marker_renderer.hpp"
#include "render_support.hpp"
#include "test_support.hpp"
#include "vision/edge_refinement.hpp"
#include "vision/marker_pose.hpp"
#include "vision/marker_tracker.hpp"

#include <tandem/frames.hpp>
#include <tandem/rng.hpp>

#include <catch2/catch.hpp>
#include <opencv2/aruco.hpp>

#include <algorithm>
#include <cstdio>

using namespace tandem;

namespace {

using test::sim_camera;

camera::SceneParams scene() {
  camera::SceneParams p;
  p.camera = sim_camera();
  p.dictionary = cv::aruco::DICT_5X5_250;
  p.marker_id = 1;
  p.marker_side_m = 0.10;
  p.plate_side_m = 0.14;
  return p;
}

CellGeometry cell_for_tests() {
  CellGeometry g;
  g.camera = sim_camera();
  g.marker.dictionary = cv::aruco::DICT_5X5_250;
  g.marker.id = 1;
  g.marker.side_m = 0.10;
  g.marker.plate_side_m = 0.14;
  return g;
}

// Marker at distance d along the camera's viewing direction offset (ox, oy) (fractions of d),
// tilted by `tilt` about an axis in the image plane at `azimuth`, rotated by `yaw` in its plane.
Eigen::Isometry3d marker_pose(double d, double ox, double oy, double tilt, double azimuth, double yaw) {
  const Eigen::Vector3d axis(std::cos(azimuth), std::sin(azimuth), 0);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  // facing the camera: A's z towards -z of C
  T.linear() = (Eigen::AngleAxisd(tilt, axis) * Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()) *
                Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()))
                   .toRotationMatrix();
  T.translation() = Eigen::Vector3d(ox * d, oy * d, d);
  return T;
}

camera::FrameRequest request(const Eigen::Isometry3d& T_C_A, const Eigen::Vector3d& velocity_C, double exposure) {
  camera::FrameRequest f;
  // the table lies 0.19 m under the marker, parallel to it
  f.T_C_U = T_C_A * Eigen::Translation3d(0, 0, -0.19);
  f.T_C_A = T_C_A;
  Eigen::Isometry3d a = T_C_A, b = T_C_A;
  a.translation() -= velocity_C * exposure / 2;
  b.translation() += velocity_C * exposure / 2;
  f.T_C_A_start = a;
  f.T_C_A_end = b;
  return f;
}

double quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[static_cast<size_t>(q * (v.size() - 1))];
}

// The accuracy grid's views: distances 0.3-1.2 m, tilts to 45 deg, three offsets, random yaw and
// motion blur; fn(image, T_C_A, true corners) for each marker >= 30 px wide wholly in view with
// its white quiet zone.
template <class Fn>
void for_each_grid_view(camera::MarkerRenderer& renderer, Fn fn) {
  Rng rng(17);
  for (double d : {0.3, 0.45, 0.6, 0.75, 0.9, 1.05, 1.2}) {
    for (double tilt_deg : {0.0, 15.0, 30.0, 45.0}) {
      for (int az = 0; az < (tilt_deg == 0 ? 1 : 4); ++az) {
        for (auto off : {std::pair<double, double>{0, 0}, {0.25, 0.05}, {-0.1, -0.2}}) {
          const Eigen::Isometry3d T = marker_pose(d, off.first, off.second, tilt_deg * M_PI / 180, az * M_PI / 2 + 0.3,
                                                  rng.uniform(-M_PI, M_PI));
          const Eigen::Vector3d v(rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), 0);  // m/s: motion blur
          const cv::Mat img = renderer.render(request(T, v, 0.008));
          const auto truth = renderer.project(T, renderer.marker_corners());
          const double width = std::max(cv::norm(truth[0] - truth[1]), cv::norm(truth[1] - truth[2]));
          if (width < 30) continue;
          bool inside = true;
          for (const auto& q :
               renderer.project(T, {{-0.07, 0.07, 0}, {0.07, 0.07, 0}, {0.07, -0.07, 0}, {-0.07, -0.07, 0}}))
            inside = inside && q.x >= 2 && q.y >= 2 && q.x <= 637 && q.y <= 477;
          if (inside) fn(img, T, truth);
        }
      }
    }
  }
}

}  // namespace

TEST_CASE("accuracy grid: >= 99 % detected, translation median <= 2 mm, p95 <= 5 mm") {
  camera::MarkerRenderer renderer(scene());
  const CellGeometry cell = cell_for_tests();
  auto dict = cv::aruco::getPredefinedDictionary(cell.marker.dictionary);
  auto params = vision::detector_parameters();
  int eligible = 0, detected = 0;
  std::vector<double> errors;
  for_each_grid_view(renderer, [&](const cv::Mat& img, const Eigen::Isometry3d& T, const std::vector<cv::Point2d>&) {
    ++eligible;
    std::vector<std::vector<cv::Point2f>> corners;
    std::vector<int> ids;
    cv::aruco::detectMarkers(img, dict, corners, ids, params);
    auto it = std::find(ids.begin(), ids.end(), 1);
    if (it == ids.end()) return;
    ++detected;
    auto& c = corners[static_cast<size_t>(it - ids.begin())];
    {  // the vision service's corner path: CORNER_REFINE_SUBPIX, then fitted edge lines
      std::array<cv::Point2f, 4> a{c[0], c[1], c[2], c[3]};
      vision::refine_corners_by_edges(img, a, cv::Mat(cell.camera.K), cv::Mat(cell.camera.distortion));
      c.assign(a.begin(), a.end());
    }
    const std::array<cv::Point2f, 4> a{c[0], c[1], c[2], c[3]};
    auto poses =
        vision::marker_pose_candidates(a, cell.marker.side_m, cv::Mat(cell.camera.K), cv::Mat(cell.camera.distortion));
    REQUIRE(!poses.empty());
    vision::refine_pose(poses[0], a, cell.marker.side_m, cv::Mat(cell.camera.K), cv::Mat(cell.camera.distortion));
    errors.push_back((poses[0].T_C_A.translation() - T.translation()).norm());
  });
  const double rate = static_cast<double>(detected) / eligible;
  const double median = quantile(errors, 0.5), p95 = quantile(errors, 0.95);
  std::printf(
      "accuracy grid: %d/%d markers >= 30 px detected (%.1f %%), translation error median %.2f mm, p95 %.2f mm, max "
      "%.2f mm\n",
      detected, eligible, 100 * rate, 1000 * median, 1000 * p95, 1000 * quantile(errors, 1.0));
  CHECK(eligible >= 250);
  CHECK(rate >= 0.99);
  CHECK(median <= 0.002);
  CHECK(p95 <= 0.005);
}

TEST_CASE("accuracy grid, cold path: the decimated search finds what the full-resolution one finds, corners as good") {
  camera::MarkerRenderer renderer(scene());
  vision::TrackerParams decimated, full;
  decimated.roi_tracking = full.roi_tracking = false;
  decimated.plane_constraint = full.plane_constraint = false;
  decimated.max_normal_deviation_deg = full.max_normal_deviation_deg = 180;
  full.cold_decimation = 1;
  REQUIRE(decimated.cold_decimation == 2);  // the service's default is what is tested
  // every view a first frame: a tracker without history
  auto corner_errors = [](const vision::Detection& d, const std::vector<cv::Point2d>& truth, std::vector<double>& e) {
    for (int i = 0; i < 4; ++i) e.push_back(std::hypot(d.corners[i].x - truth[i].x, d.corners[i].y - truth[i].y));
  };
  int eligible = 0, found_decimated = 0, found_full = 0, by_decimation = 0;
  std::vector<double> err_decimated, err_full;
  for_each_grid_view(renderer,
                     [&](const cv::Mat& img, const Eigen::Isometry3d&, const std::vector<cv::Point2d>& truth) {
                       ++eligible;
                       vision::MarkerTracker a(decimated, cell_for_tests()), b(full, cell_for_tests());
                       const vision::Detection da = a.process(img, 1000000, Eigen::Isometry3d::Identity());
                       const vision::Detection db = b.process(img, 1000000, Eigen::Isometry3d::Identity());
                       CHECK(!db.used_decimated);
                       if (da.detected) {
                         ++found_decimated;
                         by_decimation += da.used_decimated;
                         corner_errors(da, truth, err_decimated);
                       }
                       if (db.detected) {
                         ++found_full;
                         corner_errors(db, truth, err_full);
                       }
                     });
  const double med_decimated = quantile(err_decimated, 0.5), med_full = quantile(err_full, 0.5);
  std::printf(
      "accuracy grid, cold path: decimated %d/%d detected (corner error median %.4f px, p95 %.4f px), full resolution "
      "%d/%d (median %.4f px, p95 %.4f px)\n",
      found_decimated, eligible, med_decimated, quantile(err_decimated, 0.95), found_full, eligible, med_full,
      quantile(err_full, 0.95));
  CHECK(found_decimated >= found_full);
  CHECK(by_decimation == found_decimated);
  CHECK(med_decimated <= med_full * 1.02);
}

TEST_CASE("moving sequences: no published pose is flipped (orientation error always < 5 deg)") {
  camera::MarkerRenderer renderer(scene());
  vision::TrackerParams tp;
  tp.max_normal_deviation_deg = 180;  // no prior about the marker's normal: the flip logic alone
  tp.plane_constraint = false;
  int published = 0, frames = 0;
  double worst = 0;
  for (int seq = 0; seq < 4; ++seq) {
    vision::MarkerTracker tracker(tp, cell_for_tests());
    Rng rng(100 + seq);
    const double d0 = rng.uniform(0.4, 1.0), yaw0 = rng.uniform(-M_PI, M_PI), az = rng.uniform(0, 2 * M_PI);
    for (int k = 0; k < 90; ++k) {
      const double t = k / 30.0;
      // drifting across the image, tilting between 0 and 40 degrees and turning
      const double tilt = (20 + 20 * std::sin(2 * M_PI * t / 3.0 + seq)) * M_PI / 180;
      const Eigen::Isometry3d T = marker_pose(d0 + 0.1 * std::sin(t), 0.25 * std::sin(0.7 * t + seq),
                                              0.15 * std::cos(0.5 * t), tilt, az + 0.3 * t, yaw0 + 0.4 * t);
      const cv::Mat img = renderer.render(request(T, Eigen::Vector3d(0.1, 0.05, 0), 0.008));
      const Utime ut = 1000000 + static_cast<Utime>(k) * 33333;
      const vision::Detection det = tracker.process(img, ut, Eigen::Isometry3d::Identity());
      ++frames;
      if (!det.detected) continue;
      ++published;
      const double err = Eigen::AngleAxisd(det.T_C_A.linear().transpose() * T.linear()).angle() * 180 / M_PI;
      worst = std::max(worst, err);
      INFO("sequence " << seq << " frame " << k << " orientation error " << err << " deg");
      CHECK(err < 5.0);
    }
  }
  std::printf("moving sequences: %d/%d frames published, worst orientation error %.2f deg\n", published, frames, worst);
  CHECK(published >= 0.9 * frames);
}

TEST_CASE("background only: no false detection over 1000 frames") {
  camera::MarkerRenderer renderer(scene());
  auto dict = cv::aruco::getPredefinedDictionary(cv::aruco::DICT_5X5_250);
  auto params = vision::detector_parameters();
  Rng rng(23);
  int false_detections = 0, false_cold = 0;
  for (int k = 0; k < 1000; ++k) {
    // looking down at the table from 0.3-2 m, tilted up to 30 degrees, anywhere over it
    const double h = rng.uniform(0.3, 2.0), tilt = rng.uniform(0, 30) * M_PI / 180, az = rng.uniform(0, 2 * M_PI);
    Eigen::Isometry3d T_U_C = Eigen::Isometry3d::Identity();
    T_U_C.linear() =
        (Eigen::AngleAxisd(az, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(tilt, Eigen::Vector3d::UnitX()) *
         Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()))
            .toRotationMatrix();
    T_U_C.translation() = Eigen::Vector3d(rng.uniform(0.2, 1.4), rng.uniform(-1.4, -0.2), h);
    camera::FrameRequest f;
    f.T_C_U = T_U_C.inverse();
    const cv::Mat img = renderer.render(f);
    std::vector<std::vector<cv::Point2f>> corners;
    std::vector<int> ids;
    cv::aruco::detectMarkers(img, dict, corners, ids, params);
    false_detections += static_cast<int>(ids.size());
    // the service's cold path (the decimated search) on the same frame
    vision::TrackerParams cold;
    cold.roi_tracking = false;
    vision::MarkerTracker tracker(cold, cell_for_tests());
    false_cold += tracker.process(img, 1000000, T_U_C).reason != "absent";
  }
  std::printf("background only: %d false detections in 1000 frames, %d from the cold path\n", false_detections,
              false_cold);
  CHECK(false_detections == 0);
  CHECK(false_cold == 0);
}

TEST_CASE("ROI from a ROBOT_POSITION hint: a wrong hint costs a full-frame search, never a different detection") {
  camera::MarkerRenderer renderer(scene());
  CellGeometry cell = cell_for_tests();
  cell.T_M_A = Eigen::Isometry3d(Eigen::Translation3d(0, 0, 0.19));
  vision::TrackerParams full_frame;
  full_frame.roi_tracking = false;
  vision::TrackerParams tracked;  // the service's defaults: ROI from the hint
  // the eye-in-hand camera 0.45 m above the marker, looking down
  Eigen::Isometry3d T_U_C = Eigen::Isometry3d::Identity();
  T_U_C.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  T_U_C.translation() = Eigen::Vector3d(0.8, -0.8, 0.64);
  Rng rng(31);
  int frames = 0, same = 0, roi_hits = 0, fallbacks = 0;
  double worst_px = 0, worst_m = 0;
  // hint errors from none to far off, including ones whose ROI cuts through the marker
  const std::vector<double> errors = {0, 0.01, 0.03, 0.05, 0.07, 0.09, 0.12, 0.2, 0.5, 1.5};
  for (int k = 0; k < 12; ++k) {
    const Eigen::Vector3d robot(0.8 + rng.uniform(-0.12, 0.12), -0.8 + rng.uniform(-0.08, 0.08), 0);
    const double yaw = rng.uniform(-M_PI, M_PI);
    camera::FrameRequest f;
    f.T_C_U = T_U_C.inverse();
    f.T_C_A = f.T_C_A_start = f.T_C_A_end = f.T_C_U * make_isometry(robot, quat_from_yaw(yaw)) * cell.T_M_A;
    const cv::Mat img = renderer.render(f);
    const Utime t = 1000000 + k * 33333;
    vision::MarkerTracker reference(full_frame, cell);
    const vision::Detection ref = reference.process(img, t, T_U_C);
    REQUIRE(ref.detected);
    for (double e : errors) {
      const double dir = rng.uniform(0, 2 * M_PI);
      vision::MarkerTracker tracker(tracked, cell);
      tracker.hint(t, robot + e * Eigen::Vector3d(std::cos(dir), std::sin(dir), 0));
      const vision::Detection d = tracker.process(img, t, T_U_C);
      ++frames;
      roi_hits += d.used_roi;
      fallbacks += tracker.counters().roi_misses;
      if (!d.detected) continue;
      double px = 0;
      for (int i = 0; i < 4; ++i) px = std::max(px, static_cast<double>(cv::norm(d.corners[i] - ref.corners[i])));
      worst_px = std::max(worst_px, px);
      worst_m = std::max(worst_m, (d.robot_U - ref.robot_U).norm());
      same += px < 0.05 && (d.robot_U - ref.robot_U).norm() < 1e-4;
    }
  }
  std::printf(
      "wrong hints: %d/%d detections equal to the full frame's (worst %.4f px, %.5f mm), %d from the ROI, %d ROI "
      "misses "
      "answered by the full frame\n",
      same, frames, worst_px, 1000 * worst_m, roi_hits, fallbacks);
  CHECK(same == frames);
  CHECK(roi_hits > 0);
  CHECK(fallbacks > 0);
}
