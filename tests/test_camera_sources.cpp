// The camera service's real source (cv::VideoCapture on a video file), ROI hints from
// ROBOT_POSITION, and calibration from a "live" camera (a video of board views).
#include "calibration.hpp"
#include "camera/marker_renderer.hpp"
#include "node_registry.hpp"
#include "render_support.hpp"
#include "test_support.hpp"
#include "vision/marker_tracker.hpp"

#include <tandem/channels.hpp>
#include <tandem/image_t.hpp>
#include <tandem/live_host.hpp>
#include <tandem/log_io.hpp>
#include <tandem/loop_host.hpp>
#include <tandem/rng.hpp>
#include <tandem/status_t.hpp>

#include <catch2/catch.hpp>
#include <opencv2/aruco.hpp>
#include <opencv2/videoio.hpp>

#include <cstdio>
#include <cstdlib>
#include <map>

using namespace tandem;

namespace {
// A video of the board moving about in front of the camera (MJPG in AVI: OpenCV's own writer).
std::string board_video(const CalibrationTarget& t, int frames, const std::string& name) {
  // one file per test: ctest -j runs the tests that use one at the same time (a file written
  // while another test reads it gave that one no frames)
  std::string path = test::out_path("board_" + name + "_" + std::to_string(frames) + ".avi");
  camera::MarkerRenderer r(test::board_scene(t));
  cv::VideoWriter w(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 30, cv::Size(640, 480), false);
  REQUIRE(w.isOpened());
  Rng rng(5);
  for (int k = 0; k < frames; ++k) {
    const double d = rng.uniform(0.3, 0.5), tilt = rng.uniform(10, 40) * M_PI / 180, az = k * 2 * M_PI / 12;
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = (Eigen::AngleAxisd(tilt, Eigen::Vector3d(std::cos(az), std::sin(az), 0)) *
                  Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()))
                     .toRotationMatrix();
    T.translation() = Eigen::Vector3d(rng.uniform(-0.3, 0.3) * d, rng.uniform(-0.22, 0.22) * d, d);
    camera::FrameRequest f;
    f.T_C_U = T * Eigen::Translation3d(0, 0, -0.3);
    f.T_C_A = T;
    w.write(r.render(f));
  }
  return path;
}
}  // namespace

TEST_CASE("camera service, file source: frames of a video are published as CAMERA_IMAGE") {
  CalibrationTarget t;
  t.dictionary = cv::aruco::DICT_5X5_250;
  const std::string video = board_video(t, 12, "file_source");
  LoopHost host;
  Config profile = Config::load_file(test::sim_profile(), {"camera.source=file", "camera.device=" + video});
  Config section = profile.section("camera");
  host.add_node("camera", node_spec("camera").make(section, profile));
  int frames = 0;
  host.set_tap([&](const std::string& ch, const std::vector<uint8_t>& b, Utime) {
    if (ch != channel::kCameraImage) return;
    image_t m;
    REQUIRE(m.decode(b.data(), 0, static_cast<int>(b.size())) > 0);
    CHECK(m.width == 640);
    CHECK(m.height == 480);
    CHECK(m.pixelformat == image_t::GRAY8);
    ++frames;
  });
  host.start(1000000);
  host.run_until(1000000 + from_seconds(1.0));
  CHECK(frames == 12);  // every frame of the file, then grab failures are counted
  CHECK(host.status_of("camera")->counter("grab_failed") > 0);
}

namespace {
// Runs tools/tandem_sim (a program that links neither videoio nor imgcodecs: ctest
// startup_libraries) and counts each channel of its log.
std::map<std::string, int> sim_counts(const std::string& name, const std::string& nodes, const std::string& sets) {
  const std::string out = test::out_path(name + ".lcm");
  std::remove(out.c_str());
  const std::string cmd = std::string(TANDEM_BIN_DIR) + "/tandem_sim --config " + test::sim_profile() +
                          " --duration 2 --nodes " + nodes + " " + sets + " --out " + out + " > " +
                          test::out_path(name + ".txt") + " 2>&1";
  REQUIRE(std::system(cmd.c_str()) == 0);
  std::map<std::string, int> n;
  read_log(out, [&](const LogEvent& e) {
    if (e.channel != channel::kCameraImage) {
      ++n[e.channel];
      return;
    }
    image_t m;
    REQUIRE(m.decode(e.data.data(), 0, static_cast<int>(e.data.size())) > 0);
    ++n[m.pixelformat == image_t::MJPEG ? "CAMERA_IMAGE MJPEG" : "CAMERA_IMAGE other"];
  });
  return n;
}
}  // namespace

TEST_CASE("video and image module: a program without videoio and imgcodecs reads a video file and JPEG frames") {
  // the module's own libraries resolve its symbols (-Wl,--no-undefined); here a program that does
  // not have them loaded uses it for both: the camera's file source, and JPEG encoded by the
  // camera and decoded by vision
  CalibrationTarget t;
  t.dictionary = cv::aruco::DICT_5X5_250;
  const std::string video = board_video(t, 12, "module_file_source");
  auto file = sim_counts("module_file_source", "camera",
                         "--set camera.source=file --set camera.device=" + video + " --set camera.encoding=gray8");
  CHECK(file["CAMERA_IMAGE other"] == 12);  // every frame of the file
  auto jpeg = sim_counts("module_jpeg", "sim_world,arm,arm_control,camera,vision", "--set camera.encoding=mjpeg");
  CHECK(jpeg["CAMERA_IMAGE MJPEG"] == 60);       // 2 s at 30 Hz
  CHECK(jpeg[channel::kMarkerDetection] == 60);  // every one decoded by vision
  CHECK(jpeg["CAMERA_IMAGE other"] == 0);
}

namespace {
// Beside the camera in one live host: counts CAMERA_IMAGE, notes the longest gap between its
// 5 ms ticks (a camera read on the host's thread would show as a gap of a frame period or more)
// and stops the host after `seconds`.
class CameraWatcher : public Node {
 public:
  CameraWatcher(std::atomic<bool>& stop, double seconds) : stop_(stop), seconds_(seconds) {}
  void start(NodeContext& ctx) override {
    ctx.subscribe<status_t>(channel::kStatus, [this](const status_t& m) {
      if (m.service != "camera") return;
      last_state = m.state;
      if (!m.message.empty()) last_status = m.message;  // the newest reason given
    });
    ctx.subscribe<image_t>(channel::kCameraImage, [this](const image_t& m) {
      ++frames;
      sizes_ok = sizes_ok && m.width == 640 && m.height == 480 && m.pixelformat == image_t::GRAY8;
    });
    const Utime t0 = ctx.now();
    ctx.every(5000, [this, t0](Utime now) {
      if (last_ > 0) max_tick_gap_s = std::max(max_tick_gap_s, to_seconds(now - last_));
      last_ = now;
      if (to_seconds(now - t0) > seconds_) stop_ = true;
    });
  }
  int frames = 0;
  bool sizes_ok = true;
  int8_t last_state = -1;
  std::string last_status;
  double max_tick_gap_s = 0;

 private:
  std::atomic<bool>& stop_;
  double seconds_;
  Utime last_ = 0;
};
}  // namespace

// Runs the camera with `overrides` beside a CameraWatcher in one live host for `seconds`.
CameraWatcher run_device_camera(const std::vector<std::string>& overrides, double seconds) {
  Config profile = Config::load_file(test::sim_profile(), overrides);
  Config section = profile.section("camera");
  std::atomic<bool> stop{false};
  auto watcher = std::make_unique<CameraWatcher>(stop, seconds);
  CameraWatcher* w = watcher.get();
  LiveHost host("memq://");
  host.add_node("camera", node_spec("camera").make(section, profile));
  host.add_node("watcher", std::move(watcher));
  REQUIRE(host.run(stop) == 0);
  return *w;
}

TEST_CASE("camera service, device source: read on its own thread, the host never waits, a lost device is reopened") {
  CalibrationTarget t;
  t.dictionary = cv::aruco::DICT_5X5_250;
  // a video file stands in for the device: the same reader thread, paced at capture.fps; at its
  // end the read fails as an unplugged camera's does, and it is opened again after reopen_s
  const std::string video = board_video(t, 12, "device_source");
  const CameraWatcher w = run_device_camera(
      {"camera.source=device", "camera.device=" + video, "camera.capture.fps=40", "camera.capture.reopen_s=0.2"}, 1.5);
  // 12 frames in 0.3 s, 0.2 s closed, again: about 40 frames in 1.5 s; more than one pass
  CHECK(w.frames >= 20);
  CHECK(w.sizes_ok);
  CHECK(w.max_tick_gap_s <
        0.1);  // the grabber's 0.2 s reopen waits, on the host, would show; a loaded machine's scheduling not
  CHECK(w.last_status.find("lost ") != std::string::npos);
}

TEST_CASE("camera service, device source: a device that is not there is an ERROR naming it, not a hang") {
  const std::string missing = test::out_path("no_camera");
  const CameraWatcher w = run_device_camera({"camera.source=device", "camera.device=" + missing}, 1.2);
  CHECK(w.frames == 0);
  CHECK(w.max_tick_gap_s <
        0.1);  // the grabber's 0.2 s reopen waits, on the host, would show; a loaded machine's scheduling not
  CHECK(w.last_state == status_t::ERROR);
  CHECK(w.last_status == "cannot open " + missing);
  // simulated time has no descriptors: the same profile there says why
  Config profile = Config::load_file(test::sim_profile(), {"camera.source=device", "camera.device=" + missing});
  Config section = profile.section("camera");
  LoopHost loop;
  loop.add_node("camera", node_spec("camera").make(section, profile));
  CHECK_THROWS_WITH(loop.start(0), Catch::Contains("no file descriptors"));
}

TEST_CASE("tandem calibrate --camera: intrinsics from a video of board views") {
  CalibrationTarget t;
  t.dictionary = cv::aruco::DICT_5X5_250;
  const std::string video = board_video(t, 240, "calibrate");  // calibrate takes every 10th frame
  const CalibrationResult r = calibrate_from_camera(video, 24, t);
  std::printf("calibration from video: %d views, fx %.2f fy %.2f cx %.2f cy %.2f, RMS %.3f px\n", r.views,
              r.camera.fx(), r.camera.fy(), r.camera.cx(), r.camera.cy(), r.rms_px);
  CHECK(r.views >= 15);
  CHECK(r.camera.fx() == Approx(600).epsilon(0.01));
  CHECK(r.camera.cy() == Approx(240).epsilon(0.01));
}

TEST_CASE("vision ROI from a ROBOT_POSITION hint: the first frame is found in the predicted region") {
  camera::SceneParams sp;
  sp.camera = test::sim_camera();
  sp.dictionary = cv::aruco::DICT_5X5_250;
  camera::MarkerRenderer r(sp);
  CellGeometry cell;
  cell.camera = sp.camera;
  cell.marker.dictionary = sp.dictionary;
  cell.T_M_A.translation() = Eigen::Vector3d(0, 0, 0.19);
  // overhead camera 1.5 m above the table, looking down
  Eigen::Isometry3d T_U_C = Eigen::Isometry3d::Identity();
  T_U_C.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  T_U_C.translation() = Eigen::Vector3d(0.8, -0.8, 1.5);
  const Eigen::Vector3d robot(0.9, -0.7, 0);
  camera::FrameRequest f;
  f.T_C_U = T_U_C.inverse();
  f.T_C_A = T_U_C.inverse() * Eigen::Translation3d(robot) * cell.T_M_A;
  const cv::Mat img = r.render(f);
  vision::MarkerTracker tracker(vision::TrackerParams{}, cell);
  tracker.hint(1000000, robot + Eigen::Vector3d(0.01, -0.01, 0));  // the switcher's estimate, 1.4 cm off
  const vision::Detection d = tracker.process(img, 1010000, T_U_C);
  INFO("reason: " << d.reason);
  REQUIRE(d.detected);
  CHECK(d.used_roi);
  CHECK((d.robot_U - robot).norm() < 0.003);
}
