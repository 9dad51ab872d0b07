// tandem eval's switching metrics (ROBOT_POSITION and the paper's naive switch) on small
// hand-made logs whose sources, steps and gaps are known exactly.
#include "test_support.hpp"

#include <tandem/channels.hpp>
#include <tandem/ekf_state_t.hpp>
#include <tandem/log_io.hpp>
#include <tandem/marker_detection_t.hpp>
#include <tandem/pose_t.hpp>
#include <tandem/robot_position_t.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <fstream>

using namespace tandem;
using namespace tandem::test;

namespace {

constexpr Utime kT0 = 1700000000000000;  // µs
constexpr Utime kDt = 5000;              // 200 Hz, as EKF_STATE
constexpr int kSamples = 2000;           // 10 s
constexpr double kGtY = -0.5;
constexpr double kEkfErrorY = -0.005;  // EKF_STATE sits 5 mm off in y
constexpr int8_t kNone = robot_position_t::NONE, kVision = robot_position_t::VISION, kEkf = robot_position_t::EKF;

double gt_x(int k) { return 0.1 + 0.0005 * k; }  // 0.1 m/s along x: 0.5 mm per sample
Utime at(int k) { return kT0 + k * kDt; }

// ROBOT_POSITION at sample k: its source and its error against the truth.
struct Planned {
  int8_t source;
  double ex, ey;
};
Planned planned(int k) {
  if (k < 800) return {kVision, 0, 0};
  if (k < 1200) return {kEkf, 0.007, 0};     // switch at 4.0 s with a 7 mm jump beyond the motion
  if (k < 1300) return {kNone, 0, 0};        // 6.0 s
  if (k < 1340) return {kVision, 0, 0};      // 6.5 s, no step (from NONE)
  if (k < 1600) return {kVision, 0, 0.004};  // 4 mm at 6.7 s, inside the 0.5 s after 6.5 s
  return {kVision, 0, 0.014};                // 10 mm at 8.0 s, far from any switch
}

// MARKER_DETECTION on every 8th sample (25 Hz) at the true position; detected=false over
// [4.0, 6.0) s; no image at all over [8.0, 8.52) s (the naive switch times out after 0.15 s).
bool has_image(int k) { return k % 8 == 0 && !(k >= 1600 && k < 1704); }
bool detected(int k) { return !(k >= 800 && k < 1200); }

template <class T>
void put(LogWriter& w, const char* ch, const T& m) {
  std::vector<uint8_t> b(m.getEncodedSize());
  m.encode(b.data(), 0, static_cast<int>(b.size()));
  w.write(ch, b, m.utime);
}

std::string make_log(const std::string& name, bool ground_truth = true, bool robot_position = true) {
  std::string path = out_path(name);
  LogWriter w(path);
  int32_t switches = 0;
  for (int k = 0; k < kSamples; ++k) {
    if (ground_truth) {
      pose_t g{};
      g.utime = at(k);
      g.position[0] = gt_x(k);
      g.position[1] = kGtY;
      g.orientation[0] = 1;
      put(w, channel::kGroundTruth, g);
    }
    if (has_image(k)) {  // before the EKF_STATE of the same instant, as the naive switch sees it
      marker_detection_t d{};
      d.utime = at(k);
      d.detected = detected(k);
      if (d.detected) {
        d.position[0] = gt_x(k);
        d.position[1] = kGtY;
      }
      put(w, channel::kMarkerDetection, d);
    }
    ekf_state_t e{};
    e.utime = at(k);
    e.status = ekf_state_t::RUNNING;
    e.state[0] = gt_x(k);
    e.state[1] = kGtY + kEkfErrorY;
    e.state[2] = 0.1;
    put(w, channel::kEkfState, e);
    if (!robot_position) continue;
    const Planned p = planned(k);
    if (k > 0 && p.source != planned(k - 1).source) ++switches;
    robot_position_t r{};
    r.utime = at(k);
    r.source = p.source;
    if (p.source != kNone) {
      r.position[0] = gt_x(k) + p.ex;
      r.position[1] = kGtY + p.ey;
    }
    r.switches = switches;
    put(w, channel::kRobotPosition, r);
  }
  return path;
}

std::vector<std::string> lines(const std::string& path) {
  std::ifstream f(path);
  std::vector<std::string> v;
  for (std::string l; std::getline(f, l);) v.push_back(l);
  return v;
}

Approx exact(double v) { return Approx(v).margin(1e-9); }

}  // namespace

TEST_CASE("eval switching: ROBOT_POSITION's time per source, switches and steps") {
  const EvalReport r = evaluate_log(make_log("switching.lcm"));
  REQUIRE(r.switching);
  const SwitchSeriesMetrics& s = r.switching->robot_position;
  CHECK(s.count == kSamples);
  // each sample's source holds until the next one: 1999 intervals of 5 ms
  CHECK(s.sources[kVision].time_s == exact(7.495));
  CHECK(s.sources[kEkf].time_s == exact(2.0));
  CHECK(s.sources[kNone].time_s == exact(0.5));
  CHECK(s.sources[kVision].share == exact(7.495 / 9.995));
  CHECK(s.sources[kNone].share == exact(0.5 / 9.995));
  CHECK(s.sources[kVision].count == 1500);
  CHECK(s.sources[kEkf].count == 400);
  CHECK(s.sources[kNone].count == 100);
  CHECK(s.sources[kVision].rmse == exact(std::sqrt((260 * 0.004 * 0.004 + 400 * 0.014 * 0.014) / 1500)));
  CHECK(s.sources[kEkf].rmse == exact(0.007));
  CHECK(std::isnan(s.sources[kNone].rmse));
  CHECK(s.rmse == exact(std::sqrt((260 * 0.004 * 0.004 + 400 * 0.014 * 0.014 + 400 * 0.007 * 0.007) / 1900)));

  CHECK(s.switches == 3);
  CHECK(r.switching->switches_reported == 3);
  REQUIRE(s.events.size() == 3);
  CHECK(s.events[0].at_s == exact(4.0));
  CHECK(s.events[0].from == kVision);
  CHECK(s.events[0].to == kEkf);
  CHECK(s.events[0].step_m == exact(0.007));  // 7.5 mm moved, 0.5 mm of it the robot's own motion
  CHECK(s.events[1].at_s == exact(6.0));
  CHECK(s.events[1].to == kNone);
  CHECK(std::isnan(s.events[1].step_m));
  CHECK(s.events[2].at_s == exact(6.5));
  CHECK(std::isnan(s.events[2].step_m));
  CHECK(s.events[2].after.step_m == exact(0.004));
  CHECK(s.events[2].after.at_s == exact(6.7));

  CHECK(s.at_switch.step_m == exact(0.007));
  CHECK(s.at_switch.at_s == exact(4.0));
  CHECK(s.after_switch.step_m == exact(0.007));
  CHECK(s.anywhere.step_m == exact(0.010));
  CHECK(s.anywhere.at_s == exact(8.0));

  // the channel row still scores the positions only, NONE left out
  CHECK(metrics(r, channel::kRobotPosition).count == 1900);
}

TEST_CASE("eval switching: the paper's naive switch rebuilt from MARKER_DETECTION and EKF_STATE") {
  const EvalReport r = evaluate_log(make_log("switching_naive.lcm"));
  REQUIRE(r.switching);
  REQUIRE(r.switching->naive);
  const SwitchSeriesMetrics& n = *r.switching->naive;
  CHECK(n.count == kSamples);
  // EKF over [4.0, 6.0) (not detected) and from 8.115 s (the 7.96 s image is > 0.15 s old) to
  // the next image at 8.52 s
  CHECK(n.switches == 4);
  REQUIRE(n.events.size() == 4);
  CHECK(n.events[0].at_s == exact(4.0));
  CHECK(n.events[1].at_s == exact(6.0));
  CHECK(n.events[2].at_s == exact(8.115));
  CHECK(n.events[2].to == kEkf);
  CHECK(n.events[3].at_s == exact(8.52));
  CHECK(n.sources[kEkf].time_s == exact(2.405));
  CHECK(n.sources[kVision].time_s == exact(7.59));
  CHECK(n.sources[kEkf].rmse == exact(0.005));
  // the held image lags the robot by up to 7 samples (3.5 mm); the EKF is 5 mm off in y
  CHECK(n.events[0].step_m == exact(std::hypot(0.0035, 0.005)));
  CHECK(n.events[1].step_m == exact(0.005));
  // 150 ms of holding the last image: 15 mm behind, then the EKF's 5 mm across
  CHECK(n.at_switch.step_m == exact(std::hypot(0.015, 0.005)));
  CHECK(n.at_switch.at_s == exact(8.115));
  CHECK(n.anywhere.step_m == exact(std::hypot(0.015, 0.005)));

  const std::string table = to_table(r);
  INFO(table);
  CHECK(table.find("naive switch") != std::string::npos);
  CHECK(table.find("0.0070 at 4.000 s") != std::string::npos);
  CHECK(table.find("0.0158 at 8.115 s") != std::string::npos);
  const std::string json = to_json(r);
  CHECK(json.find("\"switching\": {\"switches_reported\": 3, \"robot_position\": {\"count\": 2000,") !=
        std::string::npos);
  CHECK(json.find("\"naive_switch\": {\"count\": 2000,") != std::string::npos);
}

TEST_CASE("eval switching: the window limits the switches, the CSVs carry source and the naive series") {
  const std::string dir = out_path("switching_csv");
  std::filesystem::create_directories(dir);
  EvalWindow w;
  w.from_s = 5;
  w.to_s = 10;
  w.csv_dir = dir;
  const EvalReport r = evaluate_log(make_log("switching_window.lcm"), w);
  REQUIRE(r.switching);
  CHECK(r.switching->robot_position.switches == 2);
  CHECK(r.switching->switches_reported == 2);
  CHECK(r.switching->naive->switches == 3);

  const auto rp = lines(dir + "/ROBOT_POSITION.csv");
  REQUIRE(rp.size() == 1 + 1000);  // 5.000 .. 9.995 s
  CHECK(rp[0] == "t_s,x,y,gt_x,gt_y,error,source");
  CHECK(rp[1] == "5,0.607,-0.5,0.6,-0.5,0.007,2");        // EKF, 7 mm ahead
  CHECK(rp[1 + 250] == "6.25,nan,nan,0.725,-0.5,nan,0");  // NONE has no position
  const auto naive = lines(dir + "/NAIVE_SWITCH.csv");
  CHECK(naive[0] == "t_s,x,y,gt_x,gt_y,error");
  CHECK(naive.size() == rp.size());
}

TEST_CASE("eval switching: without GROUND_TRUTH the step is the whole jump, motion included") {
  const EvalReport r = evaluate_log(make_log("switching_no_truth.lcm", false));
  REQUIRE(r.switching);
  const SwitchSeriesMetrics& s = r.switching->robot_position;
  CHECK(s.switches == 3);
  CHECK(s.at_switch.step_m == exact(0.0075));
  CHECK(s.at_switch.at_s == exact(4.0));
  CHECK(std::isnan(s.rmse));
  CHECK(std::isnan(s.sources[kVision].rmse));
  CHECK(s.sources[kEkf].time_s == exact(2.0));
}

TEST_CASE("eval switching: a log without ROBOT_POSITION has no switching section") {
  const std::string dir = out_path("no_switching_csv");
  std::filesystem::create_directories(dir);
  EvalWindow w;
  w.csv_dir = dir;
  const EvalReport r = evaluate_log(make_log("no_switching.lcm", true, false), w);
  CHECK_FALSE(r.switching);
  CHECK(r.find(channel::kRobotPosition) == nullptr);
  CHECK(metrics(r, channel::kEkfState).count == kSamples);
  CHECK(to_table(r).find("switching") == std::string::npos);
  CHECK(to_json(r).find("switching") == std::string::npos);
  CHECK_FALSE(std::filesystem::exists(dir + "/NAIVE_SWITCH.csv"));
}
