// tandem calibrate recovers the simulated camera's intrinsics from rendered ChArUco views.
#include "calibration.hpp"
#include "camera/marker_renderer.hpp"
#include "render_support.hpp"
#include "test_support.hpp"

#include <tandem/camera_model.hpp>
#include <tandem/rng.hpp>

#include <catch2/catch.hpp>
#include <opencv2/aruco.hpp>
#include <opencv2/imgcodecs.hpp>

#include <cstdio>
#include <filesystem>
#include <fstream>

using namespace tandem;

TEST_CASE("tandem calibrate: intrinsics of the simulated camera within 1 % from 24 rendered ChArUco views") {
  CalibrationTarget target;
  target.squares_x = 7;
  target.squares_y = 5;
  target.square_m = 0.04;
  target.marker_m = 0.03;
  target.dictionary = cv::aruco::DICT_5X5_250;

  camera::MarkerRenderer renderer(test::board_scene(target));

  const std::string folder = test::out_path("charuco_views");
  std::filesystem::remove_all(folder);
  std::filesystem::create_directories(folder);
  Rng rng(41);
  for (int k = 0; k < 24; ++k) {
    // the board held at 0.3-0.5 m, tilted up to 40 degrees, across the field of view
    const double d = rng.uniform(0.3, 0.5), tilt = rng.uniform(10, 40) * M_PI / 180, az = k * 2 * M_PI / 12;
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = (Eigen::AngleAxisd(tilt, Eigen::Vector3d(std::cos(az), std::sin(az), 0)) *
                  Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()) *
                  Eigen::AngleAxisd(rng.uniform(-0.3, 0.3), Eigen::Vector3d::UnitZ()))
                     .toRotationMatrix();
    T.translation() = Eigen::Vector3d(rng.uniform(-0.3, 0.3) * d, rng.uniform(-0.22, 0.22) * d, d);
    camera::FrameRequest f;
    f.T_C_U = T * Eigen::Translation3d(0, 0, -0.3);  // a wall well behind the board
    f.T_C_A = T;
    char name[64];
    std::snprintf(name, sizeof name, "/view_%02d.png", k);
    REQUIRE(cv::imwrite(folder + name, renderer.render(f)));
  }
  const std::string out = test::out_path("calibrated.yaml");
  const std::string cmd = std::string(TANDEM_BIN_DIR) +
                          "/tandem_calibrate --target charuco --squares-x 7 --squares-y 5 --square 0.04 --marker 0.03 "
                          "--dict DICT_5X5_250 --images " +
                          folder + " --out " + out;
  REQUIRE(std::system(cmd.c_str()) == 0);
  const CameraIntrinsics c = load_calibration(out);
  std::printf("calibration: fx %.2f fy %.2f cx %.2f cy %.2f (truth 600 600 320 240), k1 %.4f\n", c.fx(), c.fy(), c.cx(),
              c.cy(), c.distortion[0]);
  CHECK(c.fx() == Approx(600).epsilon(0.01));
  CHECK(c.fy() == Approx(600).epsilon(0.01));
  CHECK(c.cx() == Approx(320).epsilon(0.01));
  CHECK(c.cy() == Approx(240).epsilon(0.01));
  CHECK(c.width == 640);
}

TEST_CASE("tandem calibrate: a folder without the board is a clear error") {
  const std::string folder = test::out_path("no_board");
  std::filesystem::create_directories(folder);
  cv::imwrite(folder + "/blank.png", cv::Mat(480, 640, CV_8U, cv::Scalar(128)));
  const std::string cmd = std::string(TANDEM_BIN_DIR) + "/tandem_calibrate --images " + folder + " --out " +
                          test::out_path("never.yaml") + " 2> " + test::out_path("calib.err");
  CHECK(std::system(cmd.c_str()) != 0);
  std::ifstream e(test::out_path("calib.err"));
  std::string err((std::istreambuf_iterator<char>(e)), std::istreambuf_iterator<char>());
  CHECK(err.find("found in only 0 views") != std::string::npos);
}

TEST_CASE("tandem calibrate: an implausible result is named (the fx 12033, k2 84.8 of poor views), a good one passes") {
  CalibrationResult good;
  good.camera.width = 640;
  good.camera.height = 480;
  good.camera.K = cv::Matx33d(600.06, 0, 321.61, 0, 600.12, 241.82, 0, 0, 1);
  good.camera.distortion = {-0.12, 0.05, 0.0004, -0.0003, 0.0};
  good.rms_px = 0.21;
  good.views = 24;
  CHECK(implausible(good).empty());

  CalibrationResult poor = good;
  poor.camera.K = cv::Matx33d(12033, 0, 320, 0, 11890, 240, 0, 0, 1);
  poor.camera.distortion = {-3.1, 84.8, 0.0, 0.0, 0.0};
  const auto why = implausible(poor);
  REQUIRE(why.size() == 2);
  CHECK_THAT(why[0], Catch::Contains("focal length fx 12033.0"));
  CHECK_THAT(why[1], Catch::Contains("distortion coefficient 1 is 84.8"));

  CalibrationResult off = good;
  off.rms_px = 2.5;
  off.camera.K(0, 2) = 40;  // principal point at the image's edge
  CHECK(implausible(off).size() == 2);
}
