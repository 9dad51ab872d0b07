// The backup stage's acceptance figures, on the simulated cell in simulated time (default seeds).
#include "test_support.hpp"

#include <tandem/channels.hpp>

#include <catch2/catch.hpp>

#include <tandem/ekf_state_t.hpp>
#include <tandem/log_io.hpp>
#include <tandem/pose_t.hpp>
#include <tandem/position_fix_t.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>

using namespace tandem;
using namespace tandem::test;

TEST_CASE("dynamic path: EKF beats the paper's 0.0057 m, 60 % of raw ultrasonic, and wheel odometry by 3x") {
  const std::string log = simulate("dynamic", {});
  const EvalReport r = evaluate_log(log);
  const auto& ekf = metrics(r, channel::kEkfState);
  const auto& us = metrics(r, channel::kUltrasonic);
  const auto& odo = metrics(r, channel::kWheelOdometry);
  std::printf("dynamic: EKF RMSE %.4f, ultrasonic RMSE %.4f, wheel odometry RMSE %.4f\n", ekf.rmse, us.rmse, odo.rmse);
  CHECK(us.rmse == Approx(0.0095).margin(0.002));  // calibrated to the paper's raw figure
  CHECK(ekf.rmse <= 0.0057);
  CHECK(ekf.rmse <= 0.6 * us.rmse);
  CHECK(odo.rmse >= 3 * ekf.rmse);
  CHECK(ekf.rate_hz == Approx(200).margin(1));
  CHECK(us.rate_hz == Approx(3.65).margin(0.1));
}

TEST_CASE("dynamic path: latency compensation lowers the max error around the U-turns") {
  auto uturn_max = [](const std::string& log) {
    double m = 0;
    for (auto w : {std::pair<double, double>{14, 23}, {32, 41}}) {
      EvalWindow win;
      win.from_s = w.first;
      win.to_s = w.second;
      m = std::max(m, metrics(evaluate_log(log, win), channel::kEkfState).max);
    }
    return m;
  };
  const double on = uturn_max(simulate("latency_on", {"ekf.latency_compensation=true"}));
  const double off = uturn_max(simulate("latency_off", {"ekf.latency_compensation=false"}));
  std::printf("U-turn max error: latency compensation on %.4f m, off %.4f m\n", on, off);
  CHECK(on < off);
  CHECK(on < 0.7 * off);
}

TEST_CASE("static P1-P4 (Table 1): EKF STD <= raw ultrasonic STD at every point") {
  const std::vector<std::pair<const char*, const char*>> points = {{"P1", "[0.009, -0.75, 0.0]"},
                                                                   {"P2", "[0.775, -1.49, 0.0]"},
                                                                   {"P3", "[1.55, -0.75, 0.0]"},
                                                                   {"P4", "[0.92, -0.065, 0.0]"}};
  for (const auto& [name, pose] : points) {
    const std::string log = simulate(std::string("static_") + name,
                                     {"sim_world.script=static", std::string("sim_world.start_pose=") + pose}, 40);
    EvalWindow w;
    w.from_s = 4;  // after calibration and the first seconds of running
    const EvalReport r = evaluate_log(log, w);
    const auto& ekf = metrics(r, channel::kEkfState);
    const auto& us = metrics(r, channel::kUltrasonic);
    std::printf(
        "static %s: EKF p50 %.4f p95 %.4f STD %.4f | ultrasonic p50 %.4f p95 %.4f STD %.4f | rate %.1f vs %.2f Hz\n",
        name, ekf.p50, ekf.p95, ekf.std, us.p50, us.p95, us.std, ekf.rate_hz, us.rate_hz);
    INFO(name);
    CHECK(ekf.std <= us.std);
  }
}

namespace {

struct GateOutcome {
  int jumps = 0, jumps_rejected = 0, good = 0, good_accepted = 0;
};

// Each fix's verdict, read from the EKF_STATE counters right after the fix was delivered; a fix
// whose raw error (against ground truth at its utime) is >= 0.1 m is an injected jump.
GateOutcome gate_outcome(const std::string& log) {
  GateOutcome g;
  std::vector<std::array<double, 3>> truth;
  ekf_state_t last{};
  bool have_last = false, pending = false;
  double pending_error = 0;
  read_log(log, [&](const LogEvent& e) {
    if (e.channel == channel::kGroundTruth) {
      pose_t m{};
      m.decode(e.data.data(), 0, static_cast<int>(e.data.size()));
      truth.push_back({static_cast<double>(m.utime), m.position[0], m.position[1]});
    } else if (e.channel == channel::kUltrasonic) {
      position_fix_t m{};
      m.decode(e.data.data(), 0, static_cast<int>(e.data.size()));
      auto it = std::lower_bound(truth.begin(), truth.end(), static_cast<double>(m.utime),
                                 [](const std::array<double, 3>& a, double t) { return a[0] < t; });
      if (it == truth.end()) return;
      pending_error = std::hypot(m.position[0] - (*it)[1], m.position[1] - (*it)[2]);
      pending = have_last && last.status != ekf_state_t::CALIBRATING;
    } else if (e.channel == channel::kEkfState) {
      ekf_state_t m{};
      m.decode(e.data.data(), 0, static_cast<int>(e.data.size()));
      if (pending) {
        const bool accepted = m.fixes_accepted > last.fixes_accepted;
        const bool rejected = m.fixes_rejected_outlier > last.fixes_rejected_outlier;
        if (pending_error >= 0.1) {
          ++g.jumps;
          g.jumps_rejected += rejected;
        } else if (accepted || rejected) {
          ++g.good;
          g.good_accepted += accepted;
        }
        pending = false;
      }
      last = m;
      have_last = true;
    }
  });
  return g;
}

}  // namespace

TEST_CASE("outliers: every jump >= 0.1 m rejected and >= 98 % of good fixes accepted, both gates") {
  for (const char* gate : {"paper", "mahalanobis"}) {
    const std::string log =
        simulate(std::string("outliers_") + gate,
                 {std::string("ekf.gate.kind=") + gate, "ultrasonic.outlier_probability=0.1",
                  "ultrasonic.outlier_min_m=0.2", "ultrasonic.outlier_max_m=0.6", "ultrasonic.stale_probability=0",
                  "sim_world.script=figure_eight", "sim_world.start_pose=[0.8, -0.8, 0.0]", "sim_world.loop=true"},
                 120);
    const GateOutcome o = gate_outcome(log);
    std::printf("gate %s: %d/%d jumps >= 0.1 m rejected, %d/%d good fixes accepted\n", gate, o.jumps_rejected, o.jumps,
                o.good_accepted, o.good);
    INFO(gate);
    REQUIRE(o.jumps >= 10);
    CHECK(o.jumps_rejected == o.jumps);
    CHECK(o.good_accepted >= 0.98 * o.good);
  }
}

TEST_CASE("kidnap after a 5 s blackout: back within 2 cm in <= 2 s, both gates") {
  for (const char* gate : {"paper", "mahalanobis"}) {
    // blackout 20-25 s after start, then the robot is displaced by 0.3 m at 25.5 s
    const std::string log =
        simulate(std::string("kidnap_") + gate,
                 {std::string("ekf.gate.kind=") + gate, "ultrasonic.blackouts=[{start_s: 20, duration_s: 5}]",
                  "sim_world.kidnaps=[{time_s: 25.5, dx: 0.0, dy: -0.3}]"},
                 40);
    EvalWindow w;
    w.from_s = 27.5;  // 2 s after the kidnap
    w.to_s = 40;
    const auto& ekf = metrics(evaluate_log(log, w), channel::kEkfState);
    std::printf("kidnap, gate %s: max error from 2 s after the kidnap on: %.4f m\n", gate, ekf.max);
    INFO(gate);
    CHECK(ekf.max < 0.02);
  }
}
