// Vision-stage cores without rendering: image codec, calibration files, the real photograph.
#include "camera/image_codec.hpp"
#include "camera/media.hpp"
#include "test_support.hpp"
#include "vision/marker_pose.hpp"
#include "vision/marker_tracker.hpp"

#include <tandem/camera_model.hpp>
#include <tandem/cell_geometry.hpp>

#include <catch2/catch.hpp>
#include <opencv2/aruco.hpp>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <fstream>

using namespace tandem;
using Catch::Matchers::Contains;

namespace {
const std::string kData = TANDEM_SOURCE_DIR "/tests/data/aruco/";
const std::array<cv::Point2f, 4> kReference = {cv::Point2f(569.90f, 201.56f), cv::Point2f(777.43f, 206.85f),
                                               cv::Point2f(767.96f, 415.38f), cv::Point2f(565.75f, 409.24f)};
std::string write(const std::string& name, const std::string& text) {
  std::string p = test::out_path(name);
  std::ofstream(p) << text;
  return p;
}
}  // namespace

TEST_CASE("image codec: GRAY8 and MJPEG round trip") {
  cv::Mat img(48, 64, CV_8U);
  cv::randu(img, 0, 255);
  std::string err;
  const image_t gray8 = camera::encode_image(img, 1, image_t::GRAY8, 90);
  const cv::Mat raw = camera::decode_image(gray8, &err);
  REQUIRE(err.empty());
  CHECK(cv::norm(raw, img, cv::NORM_INF) == 0);
  CHECK(raw.data == gray8.data.data());  // GRAY8 is read in place, not copied
  const cv::Mat jpg = camera::decode_image(camera::encode_image(img, 1, image_t::MJPEG, 95), &err);
  REQUIRE(err.empty());
  CHECK(jpg.size() == img.size());
}

TEST_CASE("media module: found beside the executable and used for JPEG, a missing one an error naming it") {
  // the programs do not load OpenCV's videoio and imgcodecs at start (ctest startup_libraries
  // checks that); this module brings them when a video or a JPEG is first needed
  const std::string path = camera::media_module_path();
  if (!std::getenv("TANDEM_MEDIA_MODULE")) {
    CHECK_THAT(path, Catch::Matchers::EndsWith("/tandem_media.so"));
    CHECK(std::ifstream(path).good());
  }
  const camera::Media& m = camera::load_media_module(path);
  cv::Mat img(32, 48, CV_8U, cv::Scalar(90));
  std::vector<uint8_t> jpeg;
  REQUIRE(m.encode(".jpg", img, jpeg, {cv::IMWRITE_JPEG_QUALITY, 90}));
  CHECK(jpeg.size() > 4);
  CHECK(m.decode(jpeg, cv::IMREAD_GRAYSCALE).size() == img.size());
  CHECK(&camera::media() == &m);  // one instance, whichever way it was reached
  CHECK_FALSE(m.video_input()->is_opened());
  try {
    camera::load_media_module("/nonexistent/tandem_media.so");
    FAIL("a missing module loaded");
  } catch (const std::runtime_error& e) {
    CHECK_THAT(e.what(), Contains("/nonexistent/tandem_media.so") && Contains("TANDEM_MEDIA_MODULE"));
  }
}

TEST_CASE("image codec: a JPEG's declared size is read from its frame header before it is decoded") {
  cv::Mat img(48, 64, CV_8U, cv::Scalar(100));
  const image_t jpg = camera::encode_image(img, 1, image_t::MJPEG, 90);
  const auto size = camera::jpeg_frame_size(jpg.data.data(), jpg.data.size());
  REQUIRE(size);
  CHECK(size->first == 64);
  CHECK(size->second == 48);
  // the header claims 16000 x 16000 px: refused on the header, nothing decoded (no 256 MB frame)
  image_t huge = jpg;
  size_t at = 0;  // the baseline or extended frame header OpenCV's encoder writes (FF C0 / FF C1)
  for (size_t k = 2; k + 1 < huge.data.size() && !at; ++k)
    if (huge.data[k] == 0xFF && (huge.data[k + 1] == 0xC0 || huge.data[k + 1] == 0xC1)) at = k;
  REQUIRE(at > 0);
  for (size_t k : {at + 5, at + 7}) {
    huge.data[k] = 16000 >> 8;
    huge.data[k + 1] = 16000 & 255;
  }
  const auto declared = camera::jpeg_frame_size(huge.data.data(), huge.data.size());
  REQUIRE(declared);
  CHECK(declared->first == 16000);
  std::string err;
  CHECK(camera::decode_image(huge, &err).empty());
  CHECK_THAT(err, Contains("frame header declares 16000x16000, the message 64x48"));  // before decoding
  huge.width = huge.height = 16000;  // the message agreeing does not make it decodable
  CHECK(camera::decode_image(huge, &err).empty());
  CHECK_THAT(err, Contains("JPEG larger than 16777216 px"));
  // no frame header before the scan, a cut segment, not a JPEG at all
  image_t no_sof = jpg;
  no_sof.data[at + 1] = 0xC4;  // now a (broken) table segment: the scan comes first
  CHECK_FALSE(camera::jpeg_frame_size(no_sof.data.data(), no_sof.data.size()));
  CHECK(camera::decode_image(no_sof, &err).empty());
  CHECK_THAT(err, Contains("frame header"));
  CHECK_FALSE(camera::jpeg_frame_size(jpg.data.data(), at + 6));
  const uint8_t not_jpeg[] = {0x89, 'P', 'N', 'G', 0, 0, 0, 0};
  CHECK_FALSE(camera::jpeg_frame_size(not_jpeg, sizeof not_jpeg));
}

TEST_CASE("image codec: truncated MJPEG and size fields that disagree are rejected with a reason") {
  cv::Mat img(48, 64, CV_8U, cv::Scalar(128));
  std::string err;
  image_t jpg = camera::encode_image(img, 1, image_t::MJPEG, 90);
  jpg.data.resize(jpg.data.size() / 2);
  jpg.size = static_cast<int32_t>(jpg.data.size());
  CHECK(camera::decode_image(jpg, &err).empty());
  CHECK_THAT(err, Contains("truncated"));
  image_t raw = camera::encode_image(img, 1, image_t::GRAY8, 90);
  raw.height = 100;  // more rows than the data holds
  CHECK(camera::decode_image(raw, &err).empty());
  CHECK_THAT(err, Contains("shorter"));
  raw = camera::encode_image(img, 1, image_t::GRAY8, 90);
  raw.size = 10;
  CHECK(camera::decode_image(raw, &err).empty());
  CHECK_THAT(err, Contains("size disagrees"));
  raw = camera::encode_image(img, 1, image_t::GRAY8, 90);
  raw.pixelformat = 77;
  CHECK(camera::decode_image(raw, &err).empty());
  CHECK_THAT(err, Contains("pixelformat"));
  image_t wrong = camera::encode_image(img, 1, image_t::MJPEG, 90);
  wrong.width = 32;
  CHECK(camera::decode_image(wrong, &err).empty());
  CHECK_THAT(err, Contains("frame header declares 64x48, the message 32x48"));
}

TEST_CASE("calibration files: ROS ost.yaml and OpenCV YAML read the same, bad files are named errors") {
  const CameraIntrinsics ros = load_calibration(kData + "ost.yaml");
  CHECK(ros.width == 1280);
  CHECK(ros.fx() == Approx(1006.126));
  CHECK(ros.cy() == Approx(490.614));
  REQUIRE(ros.distortion.size() == 5);
  CHECK(ros.distortion[3] == Approx(0.0048467));
  const std::string cv_path = test::out_path("opencv_calib.yaml");
  save_calibration(cv_path, ros, 0.12, 20);
  const CameraIntrinsics back = load_calibration(cv_path);
  CHECK(back.fx() == Approx(ros.fx()));
  CHECK(back.distortion == ros.distortion);

  CHECK_THROWS_WITH(load_calibration("/nonexistent/calib.yaml"), Contains("cannot open"));
  CHECK_THROWS_WITH(load_calibration(write("no_k.yaml", "image_width: 640\nimage_height: 480\n")),
                    Contains("missing camera_matrix"));
  CHECK_THROWS_WITH(
      load_calibration(write("short_k.yaml",
                             "image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [1, 2]}\n"
                             "distortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}\n")),
      Contains("must have 9 values"));
  CHECK_THROWS_WITH(load_calibration(write("broken.yaml", "camera_matrix: [unclosed\n")), Contains("YAML"));
  CHECK_THROWS_AS(
      load_calibration(write("bad_cv.yaml", "%YAML:1.0\n---\ncamera_matrix: !!opencv-matrix\n   rows: 3\n")),
      CalibrationError);
}

TEST_CASE("real photograph: id 1 found, every corner within 0.5 px, distance consistent with the intrinsics") {
  const cv::Mat img = cv::imread(kData + "tag_01_d7_14cm.png", cv::IMREAD_GRAYSCALE);
  REQUIRE(!img.empty());
  std::vector<std::vector<cv::Point2f>> corners;
  std::vector<int> ids;
  cv::aruco::detectMarkers(img, cv::aruco::getPredefinedDictionary(cv::aruco::DICT_5X5_1000), corners, ids,
                           vision::detector_parameters());
  REQUIRE(ids.size() == 1);
  CHECK(ids[0] == 1);
  std::array<cv::Point2f, 4> c;
  for (int k = 0; k < 4; ++k) {
    c[k] = corners[0][k];
    INFO("corner " << k << ": " << c[k] << " vs " << kReference[k]);
    CHECK(cv::norm(c[k] - kReference[k]) < 0.5);
  }
  const CameraIntrinsics cam = load_calibration(kData + "ost.yaml");
  auto poses = vision::marker_pose_candidates(c, 0.14, cv::Mat(cam.K), cv::Mat(cam.distortion));
  for (auto& p : poses) vision::refine_pose(p, c, 0.14, cv::Mat(cam.K), cv::Mat(cam.distortion));
  REQUIRE(!poses.empty());
  // pinhole: distance ~ f * side / side in pixels
  double side_px = 0;
  for (int k = 0; k < 4; ++k) side_px += cv::norm(c[k] - c[(k + 1) % 4]) / 4;
  const double expected = 0.5 * (cam.fx() + cam.fy()) * 0.14 / side_px;
  const double distance = poses[0].T_C_A.translation().norm();
  std::printf("real photo: distance %.4f m (pinhole estimate %.4f m), reprojection %.3f px\n", distance, expected,
              poses[0].rms_px);
  CHECK(distance == Approx(expected).epsilon(0.05));
  CHECK(poses[0].rms_px < 1.0);
}

TEST_CASE("tandem detect prints the same corners as JSON and fails clearly on an unreadable image") {
  const std::string out = test::out_path("detect.json");
  const std::string cmd = std::string(TANDEM_BIN_DIR) +
                          "/tandem_detect --dict DICT_5X5_1000 --id 1 --size 0.14 --calib " + kData + "ost.yaml " +
                          kData + "tag_01_d7_14cm.png > " + out;
  REQUIRE(std::system(cmd.c_str()) == 0);
  std::ifstream f(out);
  std::string json((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  CHECK_THAT(json, Contains("\"id\": 1"));
  CHECK_THAT(json, Contains("[569.9"));
  CHECK_THAT(json, Contains("\"distance\": 0.70"));
  const std::string bad = std::string(TANDEM_BIN_DIR) + "/tandem_detect " + test::out_path("missing.png") + " 2> " +
                          test::out_path("detect.err");
  CHECK(std::system(bad.c_str()) != 0);
  std::ifstream e(test::out_path("detect.err"));
  std::string err((std::istreambuf_iterator<char>(e)), std::istreambuf_iterator<char>());
  CHECK_THAT(err, Contains("cannot read image"));
}
