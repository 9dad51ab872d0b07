// The camera renderer's fast path against its full-frame reference: the same image without noise,
// noise of the same statistics, the background traced once for a fixed camera; and its normal
// deviates.
#include "camera/fast_normal.hpp"
#include "camera/marker_renderer.hpp"
#include "render_support.hpp"

#include <catch2/catch.hpp>
#include <opencv2/aruco.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <cstdio>

using namespace tandem;

namespace {

camera::SceneParams scene(bool noise) {
  camera::SceneParams p;
  p.camera = test::sim_camera();
  p.dictionary = cv::aruco::DICT_5X5_250;
  if (!noise) p.read_noise_dn = p.shot_noise = 0;
  return p;
}

Eigen::Isometry3d marker_at(double x, double y, double z, double yaw, double tilt = 0) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(tilt, Eigen::Vector3d::UnitY()) * Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()) *
                Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()))
                   .toRotationMatrix();
  T.translation() = Eigen::Vector3d(x, y, z);
  return T;
}

// Frames that exercise every branch: still, blurred by fast motion (several sub-exposures),
// covered fully and at a corner, cut by the image border, tilted, no robot, marker facing away.
std::vector<camera::FrameRequest> requests(bool camera_moves) {
  std::vector<camera::FrameRequest> out;
  for (int k = 0; k < 9; ++k) {
    camera::FrameRequest f;
    const Eigen::Isometry3d T = marker_at(-0.1 + 0.03 * k, 0.02 * k - 0.05, 0.5 + 0.05 * k, 0.4 * k, 0.1 * k);
    // over the middle of the table (its edge to the floor out of view), 0.19 m under the marker
    f.T_C_U = (camera_moves ? marker_at(0.01 * k, 0, 0.5, 0) : marker_at(0, 0, 0.5, 0)) *
              Eigen::Translation3d(-0.8, 0.8, -0.19);
    f.T_C_A = T;
    Eigen::Isometry3d a = T, b = T;
    const Eigen::Vector3d v = k == 1 ? Eigen::Vector3d(0.6, 0.3, 0) : Eigen::Vector3d(0.05, 0, 0);  // m/s
    a.translation() -= v * 0.004;
    b.translation() += v * 0.004;
    f.T_C_A_start = a;
    f.T_C_A_end = b;
    if (k == 2) f.occluder = camera::Occluder::Full;
    if (k == 3) f.occluder = camera::Occluder::Corner;
    if (k == 4) f.T_C_A = f.T_C_A_start = f.T_C_A_end = marker_at(0.33, 0.2, 0.6, 0.2);  // cut by the border
    if (k == 5) f.T_C_A = f.T_C_A_start = f.T_C_A_end = std::nullopt;
    if (k == 6) f.T_C_A = f.T_C_A_start = f.T_C_A_end = marker_at(0, 0, 0.5, 0, M_PI);  // facing away
    out.push_back(f);
  }
  return out;
}

}  // namespace

TEST_CASE("fast normal deviates: mean 0, variance 1, the normal's tails, one sequence per seed") {
  camera::FastNormal g(5), same(5), other(6);
  const int n = 2000000;
  double sum = 0, sum2 = 0;
  int beyond2 = 0, beyond3 = 0, beyond4 = 0, equal = 0, equal_other = 0;
  for (int i = 0; i < n; ++i) {
    const double z = g();
    sum += z;
    sum2 += z * z;
    beyond2 += std::fabs(z) > 2;
    beyond3 += std::fabs(z) > 3;
    beyond4 += std::fabs(z) > 4;
    if (i < 1000) {
      equal += static_cast<float>(z) == same();
      equal_other += static_cast<float>(z) == other();
    }
  }
  const double mean = sum / n, var = sum2 / n - mean * mean;
  std::printf("fast normal: mean %.5f, variance %.5f, P(|z|>2) %.5f, P(|z|>3) %.6f, P(|z|>4) %.7f\n", mean, var,
              double(beyond2) / n, double(beyond3) / n, double(beyond4) / n);
  CHECK(std::fabs(mean) < 0.003);
  CHECK(var == Approx(1).margin(0.004));
  CHECK(double(beyond2) / n == Approx(0.0455).margin(0.0006));   // 2 * (1 - Phi(2)) = 0.04550
  CHECK(double(beyond3) / n == Approx(0.0027).margin(0.00015));  // 0.002700
  CHECK(beyond4 > 60);                                           // 6.3e-5: the tail beyond the ziggurat's base
  CHECK(beyond4 < 200);
  CHECK(equal == 1000);
  CHECK(equal_other < 5);
}

TEST_CASE("renderer: without noise the plate-region render is the full-frame trace, camera fixed or moving") {
  for (bool moving : {false, true}) {
    camera::MarkerRenderer fast(scene(false)), reference(scene(false));
    const auto reqs = requests(moving);
    for (size_t k = 0; k < reqs.size(); ++k) {
      const cv::Mat a = fast.render(reqs[k]), b = reference.render_full_frame(reqs[k]);
      cv::Mat diff;
      cv::absdiff(a, b, diff);
      INFO("frame " << k << (moving ? ", moving camera" : ", fixed camera"));
      // Where the plate can be, the same trace (rounding may move a grey level by one). Around
      // it, the reference supersamples the table out to the plate's bounding box, render() only
      // over the plate's outline: there the table's grain may differ by a grey level or two.
      cv::Mat plate = cv::Mat::zeros(a.size(), CV_8U);
      if (reqs[k].T_C_A && fast.stats().last_region.area() > 0) {
        std::vector<cv::Point> poly;
        for (const auto& q :
             fast.project(*reqs[k].T_C_A, {{-0.07, 0.07, 0}, {0.07, 0.07, 0}, {0.07, -0.07, 0}, {-0.07, -0.07, 0}}))
          poly.emplace_back(cvRound(q.x), cvRound(q.y));
        cv::fillConvexPoly(plate, poly, cv::Scalar(255));
      }
      cv::Mat on_plate = diff & plate, around = diff & ~plate;
      CHECK(cv::norm(on_plate, cv::NORM_INF) <= 1);
      CHECK(cv::countNonZero(on_plate) <= 20);
      CHECK(cv::norm(around, cv::NORM_INF) <= 2);
      CHECK(cv::mean(around)[0] < 0.01);
    }
    const auto& s = fast.stats();
    CHECK(s.frames == static_cast<int64_t>(reqs.size()));
    CHECK(s.background_renders == (moving ? s.frames : 1));
    // the plate's region is what is re-traced, a fraction of the frame
    CHECK(s.region_pixels > 0);
    CHECK(s.region_pixels < s.frames * 640 * 480 / 2);
  }
}

TEST_CASE("renderer: its noise has the reference's statistics, dark and bright") {
  // Two renders of one frame differ by noise only; their difference's variance, per brightness,
  // is twice the noise variance (read^2 + shot^2 * intensity), for the fast generator as for cv::RNG.
  camera::MarkerRenderer clean(scene(false)), fast(scene(true)), reference(scene(true));
  const auto f = requests(false)[0];
  const cv::Mat level = clean.render(f);
  const cv::Mat a1 = fast.render(f), a2 = fast.render(f), b1 = reference.render_full_frame(f),
                b2 = reference.render_full_frame(f);
  struct Bin {
    double sum_fast = 0, sum_ref = 0;
    int n = 0;
  };
  Bin bins[3];  // grey level < 60, 60-160, > 160 (the marker's black, the table, the white plate)
  for (int v = 0; v < level.rows; ++v)
    for (int u = 0; u < level.cols; ++u) {
      const int l = level.at<uint8_t>(v, u);
      Bin& bin = bins[l < 60 ? 0 : l <= 160 ? 1 : 2];
      const double df = a1.at<uint8_t>(v, u) - a2.at<uint8_t>(v, u), dr = b1.at<uint8_t>(v, u) - b2.at<uint8_t>(v, u);
      bin.sum_fast += df * df;
      bin.sum_ref += dr * dr;
      ++bin.n;
    }
  for (const Bin& bin : bins) {
    REQUIRE(bin.n > 2000);
    const double var_fast = bin.sum_fast / bin.n / 2, var_ref = bin.sum_ref / bin.n / 2;
    std::printf("renderer noise: %d px, variance %.3f (fast) vs %.3f (cv::RNG reference)\n", bin.n, var_fast, var_ref);
    CHECK(var_fast == Approx(var_ref).epsilon(0.06));
  }
  CHECK(cv::norm(a1, a2, cv::NORM_L1) > 0);  // a new draw per frame
}

TEST_CASE("renderer: its rays are OpenCV's undistortion, pixel centres and sub-pixels") {
  for (int s : {1, 2}) {
    for (const auto& distortion :
         {std::vector<double>{-0.12, 0.05, 0.0004, -0.0003, 0.0}, std::vector<double>{0.2, -0.3, -0.001, 0.002, 0.1},
          std::vector<double>{0, 0, 0, 0}}) {
      CameraIntrinsics c = test::sim_camera();
      c.distortion = distortion;
      const cv::Mat rays = camera::undistorted_grid(c, s);
      REQUIRE(rays.rows == c.height * s);
      REQUIRE(rays.cols == c.width * s);
      std::vector<cv::Point2d> pix, und;
      for (int v = 0; v < rays.rows; v += 7)
        for (int u = 0; u < rays.cols; u += 5) pix.emplace_back((u + 0.5) / s - 0.5, (v + 0.5) / s - 0.5);
      pix.emplace_back(rays.cols / double(s) - 0.5 - 0.5 / s, rays.rows / double(s) - 0.5 - 0.5 / s);  // last corner
      cv::undistortPoints(pix, und, cv::Mat(c.K), c.distortion, cv::noArray(), cv::noArray(),
                          cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 50, 1e-12));
      double worst = 0;
      for (size_t i = 0; i < pix.size(); ++i) {
        const int u = static_cast<int>(std::lround((pix[i].x + 0.5) * s - 0.5));
        const int v = static_cast<int>(std::lround((pix[i].y + 0.5) * s - 0.5));
        const cv::Vec2d r = rays.at<cv::Vec2d>(v, u);
        worst = std::max({worst, std::fabs(r[0] - und[i].x), std::fabs(r[1] - und[i].y)});
      }
      INFO("s " << s << ", k1 " << distortion[0]);
      CHECK(worst < 1e-12);  // normalised: ~6e-10 px
    }
  }
}
