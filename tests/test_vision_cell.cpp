// The vision stage in the simulated cell (simulated time): camera -> vision on the paper's
// dynamic path with the fixed overhead camera, occlusions, bad images on the bus.
#include "camera/image_codec.hpp"
#include "test_support.hpp"

#include <tandem/arm_state_t.hpp>
#include <tandem/channels.hpp>
#include <tandem/frames.hpp>
#include <tandem/log_io.hpp>
#include <tandem/loop_host.hpp>
#include <tandem/marker_detection_t.hpp>
#include <tandem/pose_t.hpp>

#include "node_registry.hpp"

#include <catch2/catch.hpp>

#include <cstdio>
#include <deque>

using namespace tandem;
using namespace tandem::test;

namespace {
const char* kVisionNodes = "sim_world,camera,vision";

struct DetectionCounts {
  int frames = 0, detected = 0, detected_in_window = 0, frames_in_window = 0;
};

DetectionCounts count_detections(const std::string& log, double from_s, double to_s) {
  DetectionCounts c;
  Utime t0 = 0;
  read_log(log, [&](const LogEvent& e) {
    if (e.channel == channel::kGroundTruth && !t0) {
      pose_t m{};
      m.decode(e.data.data(), 0, static_cast<int>(e.data.size()));
      t0 = m.utime;
    }
    if (e.channel != channel::kMarkerDetection) return;
    marker_detection_t m{};
    m.decode(e.data.data(), 0, static_cast<int>(e.data.size()));
    ++c.frames;
    c.detected += m.detected;
    const double s = to_seconds(m.utime - t0);
    if (s >= from_s && s < to_s) {
      ++c.frames_in_window;
      c.detected_in_window += m.detected;
    }
  });
  return c;
}
}  // namespace

TEST_CASE("vision cell: dynamic path, fixed overhead camera: MARKER_DETECTION RMSE <= 0.005 m") {
  const std::string log = simulate(
      "vision_dynamic", {"cell.camera_mount=fixed", "camera.occlusions=[]", "camera.freezes=[]"}, 50, kVisionNodes);
  const EvalReport r = evaluate_log(log);
  const auto& v = metrics(r, channel::kMarkerDetection);
  const DetectionCounts c = count_detections(log, 0, 1e9);
  std::printf("vision cell: MARKER_DETECTION RMSE %.4f m, p95 %.4f m, max %.4f m, %d/%d frames detected, %.1f Hz\n",
              v.rmse, v.p95, v.max, c.detected, c.frames, v.rate_hz);
  CHECK(v.rmse <= 0.005);
  CHECK(c.detected >= 0.98 * c.frames);
  CHECK(v.rate_hz == Approx(30).margin(1));
}

TEST_CASE(
    "vision cell: during a full occlusion detected=false from the first occluded frame, a covered corner never gives a "
    "wrong pose") {
  const std::string log = simulate("vision_occluded",
                                   {"camera.occlusions=[{start_s: 8, duration_s: 3, kind: full}, "
                                    "{start_s: 15, duration_s: 3, kind: corner}]",
                                    "cell.camera_mount=fixed", "camera.freezes=[]"},
                                   20, kVisionNodes);
  const DetectionCounts full = count_detections(log, 8, 11);
  const DetectionCounts corner = count_detections(log, 15, 18);
  const DetectionCounts clear = count_detections(log, 11.2, 14.8);
  std::printf("occlusions: full %d/%d detected, corner %d/%d detected, clear %d/%d detected\n", full.detected_in_window,
              full.frames_in_window, corner.detected_in_window, corner.frames_in_window, clear.detected_in_window,
              clear.frames_in_window);
  CHECK(full.frames_in_window >= 85);
  CHECK(full.detected_in_window == 0);
  CHECK(clear.detected_in_window == clear.frames_in_window);
  EvalWindow w;
  w.from_s = 15;
  w.to_s = 18;
  const EvalReport covered = evaluate_log(log, w);
  const auto* m = covered.find(channel::kMarkerDetection);
  if (m && m->count > 0) CHECK(m->max < 0.01);  // whatever is published under a covered corner is right
}

TEST_CASE("vision node: truncated MJPEG, sizes that disagree and undecodable bytes are counted on STATUS, not fatal") {
  LoopHost host;
  Config profile = Config::load_file(sim_profile());
  Config section = profile.section("vision");
  host.add_node("vision", node_spec("vision").make(section, profile));
  int detections = 0;
  host.set_tap([&](const std::string& ch, const std::vector<uint8_t>&, Utime) {
    detections += ch == channel::kMarkerDetection;
  });
  host.start(1000000);
  auto push = [&](const image_t& m, Utime t) {
    std::vector<uint8_t> b(static_cast<size_t>(m.getEncodedSize()));
    m.encode(b.data(), 0, static_cast<int>(b.size()));
    host.push(channel::kCameraImage, b, t);
  };
  cv::Mat img(480, 640, CV_8U, cv::Scalar(120));
  image_t jpg = camera::encode_image(img, 1100000, image_t::MJPEG, 90);
  jpg.data.resize(jpg.data.size() - 100);
  jpg.size = static_cast<int32_t>(jpg.data.size());
  push(jpg, 1100000);
  image_t raw = camera::encode_image(img, 1200000, image_t::GRAY8, 90);
  raw.width = 800;
  push(raw, 1200000);
  host.push(channel::kCameraImage, {0xde, 0xad, 0xbe, 0xef}, 1300000);
  image_t small = camera::encode_image(cv::Mat(240, 320, CV_8U, cv::Scalar(100)), 1400000, image_t::GRAY8, 90);
  push(small, 1400000);                                                   // decodes, but is not the calibrated size
  push(camera::encode_image(img, 1500000, image_t::GRAY8, 90), 1500000);  // a good, empty frame
  host.run_until(2500000);
  const StatusCounters* st = host.status_of("vision");
  REQUIRE(st);
  CHECK(st->dropped_bad_input() == 4);
  CHECK(detections == 1);  // the good frame still gets its detected=false
}

namespace {
// Stands in for arm_sim: the end-effector follows the robot 0.8 m above the table, 0.3 s late,
// looking down with a slow yaw, and publishes ARM_STATE at 125 Hz.
class FollowingArm : public Node {
 public:
  void start(NodeContext& ctx) override {
    ctx.advertise(channel::kArmState);
    ctx.subscribe<pose_t>(channel::kGroundTruth, [this](const pose_t& m) { history_.push_back(m); });
    ctx.every(8000, [this, &ctx](Utime t) {
      if (history_.empty()) return;
      while (history_.size() > 1 && history_[1].utime <= t - 300000) history_.pop_front();
      const pose_t& target = history_.front();
      arm_state_t a{};
      a.utime = t;
      a.num_joints = 0;
      a.ee_position[0] = target.position[0] + 0.05;
      a.ee_position[1] = target.position[1] - 0.04;
      a.ee_position[2] = 0.8;
      const double yaw = 0.2 * std::sin(to_seconds(t) * 0.5);
      const Eigen::Quaterniond q = Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ())) *
                                   Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()));
      a.ee_orientation[0] = q.w();
      a.ee_orientation[1] = q.x();
      a.ee_orientation[2] = q.y();
      a.ee_orientation[3] = q.z();
      ctx.publish(channel::kArmState, a);
    });
  }

 private:
  std::deque<pose_t> history_;
};
}  // namespace

TEST_CASE("vision cell, eye-in-hand: the robot through ARM_STATE (interpolated) and T_E_C stays accurate") {
  LoopHost host;
  Config profile =
      Config::load_file(sim_profile(), {"cell.camera_mount=arm", "camera.occlusions=[]", "camera.freezes=[]"});
  for (const char* n : {"sim_world", "camera", "vision"}) {
    Config section = profile.section(n);
    host.add_node(n, node_spec(n).make(section, profile));
  }
  host.add_node("arm", std::make_unique<FollowingArm>());
  const std::string log = out_path("vision_eye_in_hand.lcm");
  {
    LogWriter w(log);
    host.set_tap([&](const std::string& ch, const std::vector<uint8_t>& b, Utime t) {
      if (ch != channel::kCameraImage) w.write(ch, b, t);
    });
    host.start(1700000000000000);
    host.run_until(1700000000000000 + from_seconds(30));
  }
  const auto& v = metrics(evaluate_log(log), channel::kMarkerDetection);
  const DetectionCounts c = count_detections(log, 1, 1e9);
  std::printf("eye-in-hand: MARKER_DETECTION RMSE %.2f mm, max %.2f mm, %d/%d frames detected\n", 1000 * v.rmse,
              1000 * v.max, c.detected, c.frames);
  CHECK(c.detected >= 0.95 * c.frames);
  CHECK(v.rmse <= 0.005);
}
