// The two-stage switch in the simulated cell (simulated time): the eye-in-hand camera on the
// following stand-in arm, the paper's occlusion experiment (two covers, a flicker, a camera freeze),
// across seeds and paths; replay of the switcher over a log is byte-identical.
#include "test_support.hpp"

#include <tandem/channels.hpp>
#include <tandem/ekf_state_t.hpp>
#include <tandem/log_io.hpp>
#include <tandem/marker_detection_t.hpp>
#include <tandem/pose_t.hpp>
#include <tandem/robot_position_t.hpp>

#include "node_registry.hpp"

#include <catch2/catch.hpp>

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>

using namespace tandem;
using namespace tandem::test;

namespace {

// The paper's dynamic experiment (Sect. 5.3): the arm keeps the eye-in-hand camera above the
// robot all along (the hover arm), no interaction stops; the marker covered as in the profile.
const char* kFollowingCell = "sim_world,imu,ultrasonic,wheel_odometry,ekf,camera,vision,switcher,arm";
std::vector<std::string> following(std::vector<std::string> overrides) {
  overrides.push_back("arm.source=hover");
  return overrides;
}

constexpr double kFrame = 1.0 / 30;
constexpr double kStale = 4 * kFrame;  // the profile's stale_after_frames / frame_rate_hz

struct CellLog {
  struct Truth {
    Utime t;
    double x, y;
  };
  struct Position {
    Utime t;
    int source;
    double x, y;
  };
  struct Det {
    Utime t;
    bool detected;
    double x, y;
  };
  struct Ekf {
    Utime t;
    bool running;
    double x, y;
  };
  std::vector<Truth> truth;
  std::vector<Position> pos;
  std::vector<Det> det;
  std::vector<Ekf> ekf;
  Utime t0 = 0;

  explicit CellLog(const std::string& path) {
    read_log(path, [&](const LogEvent& e) {
      const int n = static_cast<int>(e.data.size());
      if (e.channel == channel::kGroundTruth) {
        pose_t m;
        if (m.decode(e.data.data(), 0, n) == n) truth.push_back({m.utime, m.position[0], m.position[1]});
      } else if (e.channel == channel::kRobotPosition) {
        robot_position_t m;
        if (m.decode(e.data.data(), 0, n) == n) pos.push_back({m.utime, m.source, m.position[0], m.position[1]});
      } else if (e.channel == channel::kMarkerDetection) {
        marker_detection_t m;
        if (m.decode(e.data.data(), 0, n) == n) det.push_back({m.utime, m.detected != 0, m.position[0], m.position[1]});
      } else if (e.channel == channel::kEkfState) {
        ekf_state_t m;
        if (m.decode(e.data.data(), 0, n) == n)
          ekf.push_back({m.utime, m.status == ekf_state_t::RUNNING, m.state[0], m.state[1]});
      }
    });
    REQUIRE(!truth.empty());
    t0 = truth.front().t;
  }
  double s(Utime t) const { return to_seconds(t - t0); }
  Eigen::Vector2d gt(Utime t) const {
    auto j = std::lower_bound(truth.begin(), truth.end(), t, [](const Truth& a, Utime u) { return a.t < u; });
    if (j == truth.end()) return {truth.back().x, truth.back().y};
    if (j == truth.begin() || j->t == t) return {j->x, j->y};
    const Truth& a = *std::prev(j);
    const double w = static_cast<double>(t - a.t) / static_cast<double>(j->t - a.t);
    return {a.x + w * (j->x - a.x), a.y + w * (j->y - a.y)};
  }
  // |step of a series - step of the truth| between consecutive samples k-1, k
  template <class P>
  double step(const P& a, const P& b) const {
    return ((Eigen::Vector2d(b.x, b.y) - Eigen::Vector2d(a.x, a.y)) - (gt(b.t) - gt(a.t))).norm();
  }
};

struct Figures {
  double rmse = 0, max_handover_step = 0, max_blend_step = 0, naive_step = 0, naive_rmse = 0;
  int switches = 0, naive_switches = 0;
};

// The paper's naive switch on the same log: at every EKF sample, the newest detection's position
// if it says detected (and is fresh), else the EKF's. Its largest step at a switch.
void naive_switch(const CellLog& L, Figures* f) {
  std::vector<CellLog::Position> naive;
  size_t d = 0;
  for (const auto& e : L.ekf) {
    while (d < L.det.size() && L.det[d].t <= e.t) ++d;
    const bool vision = d > 0 && L.det[d - 1].detected && to_seconds(e.t - L.det[d - 1].t) <= kStale;
    if (vision)
      naive.push_back({e.t, 1, L.det[d - 1].x, L.det[d - 1].y});
    else if (e.running)
      naive.push_back({e.t, 2, e.x, e.y});
  }
  double s2 = 0;
  for (size_t k = 0; k < naive.size(); ++k) {
    s2 += (Eigen::Vector2d(naive[k].x, naive[k].y) - L.gt(naive[k].t)).squaredNorm();
    if (k && naive[k].source != naive[k - 1].source) {
      ++f->naive_switches;
      f->naive_step = std::max(f->naive_step, L.step(naive[k - 1], naive[k]));
    }
  }
  f->naive_rmse = std::sqrt(s2 / std::max<size_t>(1, naive.size()));
}

// Every acceptance point of the occlusion scenario on one log; prints its figures.
Figures check_occlusion_run(const std::string& log, const std::string& name, double flicker_from_s,
                            double flicker_to_s) {
  const CellLog L(log);
  Figures f;
  INFO(name);
  // one ROBOT_POSITION per EKF_STATE
  CHECK(L.pos.size() == L.ekf.size());

  double s2 = 0;
  int n = 0;
  for (const auto& p : L.pos) {
    if (p.source == robot_position_t::NONE) continue;
    s2 += (Eigen::Vector2d(p.x, p.y) - L.gt(p.t)).squaredNorm();
    ++n;
  }
  f.rmse = std::sqrt(s2 / std::max(1, n));

  // handovers between VISION and EKF: the step beyond the robot's motion, over the switching
  // sample and (returning to vision) the whole blend after it
  for (size_t k = 1; k < L.pos.size(); ++k) {
    if (L.pos[k].source == L.pos[k - 1].source) continue;
    ++f.switches;
    if (L.pos[k - 1].source == robot_position_t::NONE || L.pos[k].source == robot_position_t::NONE) continue;
    f.max_handover_step = std::max(f.max_handover_step, L.step(L.pos[k - 1], L.pos[k]));
    if (L.pos[k].source != robot_position_t::VISION) continue;
    for (size_t j = k; j < L.pos.size() && to_seconds(L.pos[j].t - L.pos[k].t) <= 0.25; ++j)
      f.max_blend_step = std::max(f.max_blend_step, L.step(L.pos[j - 1], L.pos[j]));
  }
  naive_switch(L, &f);

  // VISION -> EKF within one frame of the first detected=false
  size_t p = 0;
  int covers = 0;
  for (size_t k = 1; k < L.det.size(); ++k) {
    if (!(L.det[k - 1].detected && !L.det[k].detected) || L.s(L.det[k].t) < 5) continue;
    ++covers;
    while (p < L.pos.size() && L.pos[p].t < L.det[k].t) ++p;
    bool ekf_in_time = false;
    for (size_t j = p; j < L.pos.size() && to_seconds(L.pos[j].t - L.det[k].t) <= kFrame; ++j)
      if (L.pos[j].source == robot_position_t::EKF) ekf_in_time = true;
    INFO("first detected=false at " << L.s(L.det[k].t) << " s");
    CHECK(ekf_in_time);
  }
  CHECK(covers >= 3);  // two covers and the flicker's second half

  // frames stop: EKF within the staleness timeout of the last image
  for (size_t k = 1; k < L.det.size(); ++k) {
    if (to_seconds(L.det[k].t - L.det[k - 1].t) < 0.5 || !L.det[k - 1].detected) continue;
    const Utime last = L.det[k - 1].t;
    bool ekf_in_time = false;
    for (const auto& q : L.pos)
      if (q.t > last && to_seconds(q.t - last) <= kStale + 0.0051 && q.source == robot_position_t::EKF)
        ekf_in_time = true;
    INFO("frames stopped after " << L.s(last) << " s");
    CHECK(ekf_in_time);
  }

  // VISION whenever the marker is seen: three detections in a row, the newest fresh
  int seen = 0, seen_vision = 0;
  size_t d = 0;
  for (const auto& q : L.pos) {
    while (d < L.det.size() && L.det[d].t < q.t) ++d;
    if (d < 3 || L.s(q.t) < 5) continue;
    const bool three = L.det[d - 1].detected && L.det[d - 2].detected && L.det[d - 3].detected &&
                       to_seconds(L.det[d - 1].t - L.det[d - 3].t) < 2.5 * kFrame;  // consecutive frames
    if (!three || to_seconds(q.t - L.det[d - 1].t) > kFrame) continue;
    // the third detection must have been taken in: allow one frame after a return
    if (to_seconds(q.t - L.det[d - 1].t) < 0 ||
        (d >= 4 && !L.det[d - 4].detected && to_seconds(q.t - L.det[d - 1].t) < 0.006))
      continue;
    ++seen;
    seen_vision += q.source == robot_position_t::VISION;
  }
  CHECK(seen > 500);
  CHECK(seen_vision == seen);

  // the flicker: one good frame inside a cover does not switch
  int flicker_good = 0, flicker_switches = 0;
  for (const auto& q : L.det)
    if (L.s(q.t) > flicker_from_s && L.s(q.t) < flicker_to_s) flicker_good += q.detected;
  for (size_t k = 1; k < L.pos.size(); ++k) {
    const double s = L.s(L.pos[k].t);
    if (s > flicker_from_s + kFrame && s < flicker_to_s && L.pos[k].source != L.pos[k - 1].source) ++flicker_switches;
  }
  CHECK(flicker_good == 1);
  CHECK(flicker_switches == 0);

  std::printf(
      "%s: ROBOT_POSITION RMSE %.2f mm over %zu samples (= %zu EKF_STATE), %d switches, largest handover step %.3f mm "
      "beyond the robot's motion; the paper's naive switch on this log: %d switches, largest step %.2f mm, RMSE %.2f "
      "mm\n",
      name.c_str(), 1000 * f.rmse, L.pos.size(), L.ekf.size(), f.switches, 1000 * f.max_handover_step, f.naive_switches,
      1000 * f.naive_step, 1000 * f.naive_rmse);
  CHECK(f.rmse <= 0.004);
  std::printf("%s: largest step while blending back to vision %.3f mm\n", name.c_str(), 1000 * f.max_blend_step);
  CHECK(f.max_handover_step <= 0.005);
  CHECK(f.max_blend_step <= 0.005);
  return f;
}

}  // namespace

TEST_CASE(
    "switching cell: the occlusion scenario (default seeds) — VISION when seen, EKF within a frame, no jump, RMSE <= 4 "
    "mm") {
  const std::string log = simulate("switching_default", following({}), 48, kFollowingCell);
  const Figures f = check_occlusion_run(log, "occlusion, default seeds", 20.0, 21.03);
  CHECK(f.naive_step > f.max_handover_step);

  SECTION("replaying the switcher over the log twice gives byte-identical ROBOT_POSITION") {
    auto replay = [&](const std::string& out) {
      ReplayOptions o;
      o.in = log;
      o.out = out_path(out);
      o.config = sim_profile();
      o.nodes = "switcher";
      replay_log(o);
      std::vector<std::vector<uint8_t>> positions;
      read_log(o.out, [&](const LogEvent& e) {
        if (e.channel == channel::kRobotPosition) positions.push_back(e.data);
      });
      return positions;
    };
    const auto a = replay("switching_replay_a.lcm"), b = replay("switching_replay_b.lcm");
    REQUIRE(a.size() > 9000);
    CHECK(a == b);
    // the same bytes as the live-in-simulation switcher produced
    std::vector<std::vector<uint8_t>> recorded;
    read_log(log, [&](const LogEvent& e) {
      if (e.channel == channel::kRobotPosition) recorded.push_back(e.data);
    });
    CHECK(a == recorded);
  }
}

TEST_CASE("switching cell: other seeds and a figure-eight hold the same figures") {
  struct Variant {
    const char* name;
    std::vector<std::string> overrides;
  };
  const std::vector<Variant> variants = {
      {"occlusion, seeds 3/4/5", {"imu.seed=3", "ultrasonic.seed=4", "camera.render.seed=5"}},
      {"occlusion, figure-eight at 0.12 m/s, seeds 7/8/9",
       {"sim_world.script=figure_eight", "sim_world.start_pose=[0.8, -0.8, 0.0]", "sim_world.speed_mps=0.12",
        "imu.seed=7", "ultrasonic.seed=8", "camera.render.seed=9"}},
  };
  for (const auto& v : variants) {
    const std::string log = simulate(std::string("switching_") + std::to_string(&v - variants.data()),
                                     following(v.overrides), 40, kFollowingCell);
    check_occlusion_run(log, v.name, 20.0, 21.03);
  }
}
