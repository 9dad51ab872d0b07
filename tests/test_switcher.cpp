// PositionSwitch core: source selection by the explicit flag and staleness, hysteresis, the
// flicker, jump-free handovers both ways, the offset's fade, NONE, and the node's input checks.
#include "switcher/node.hpp"
#include "switcher/position_switch.hpp"
#include "switcher_inputs.hpp"
#include "test_support.hpp"

#include <tandem/channels.hpp>
#include <tandem/loop_host.hpp>
#include <tandem/rng.hpp>
#include <tandem/robot_position_t.hpp>

#include "node_registry.hpp"

#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <deque>
#include <functional>

using namespace tandem;
using namespace tandem::switcher;
using tandem::test::running_ekf;
using tandem::test::seen_at;

namespace {

constexpr Utime kT0 = 1700000000000000;
constexpr Utime kEkfPeriod = 5000;     // 200 Hz
constexpr Utime kFramePeriod = 33333;  // 30 Hz
constexpr Utime kFixPeriod = 274000;   // ~3.65 Hz

// A robot driving a gentle curve at ~0.1 m/s; an EKF whose error is a few millimetres, drifts
// between fixes and jumps at each fix; detections of 0.3 mm noise arriving 8 ms after their image.
struct Scenario {
  PositionSwitch sw;
  Rng rng{5};
  Utime t = kT0;
  Eigen::Vector2d ekf_err{0.006, -0.004}, ekf_vel_err{0.004, -0.003};
  Utime last_fix = 0, next_fix = kT0 + kFixPeriod, next_frame = kT0 + kFramePeriod;
  std::deque<VisionInput> in_flight;
  Utime vision_latency = 8000;
  double vision_sigma = 0.0003;
  bool ekf_running = true;
  // per image time (s since start): kept out (no result at all) / detected=false
  std::function<bool(double)> frames_stop = [](double) { return false; };
  std::function<bool(double)> covered = [](double) { return false; };
  // an extra error on a detection (s since start) -> offset in m
  std::function<Eigen::Vector2d(double)> vision_error = [](double) { return Eigen::Vector2d(0, 0); };
  // an extra jump of the EKF's error at an EKF sample (utime) -> m
  std::function<Eigen::Vector2d(Utime)> ekf_jump = [](Utime) { return Eigen::Vector2d(0, 0); };

  struct Out {
    SwitchOutput o;
    Eigen::Vector2d truth;
    Eigen::Vector2d ekf;
  };
  std::vector<Out> outs;
  int ekf_samples = 0;

  explicit Scenario(const SwitchParams& p = {}) : sw(p) {}

  static double s_of(Utime u) { return to_seconds(u - kT0); }
  static Eigen::Vector2d truth(Utime u) {
    const double s = s_of(u);
    return {0.3 + 0.1 * s, -0.5 + 0.05 * std::sin(0.5 * s)};
  }
  static Eigen::Vector2d truth_velocity(Utime u) {
    const double s = s_of(u);
    return {0.1, 0.025 * std::cos(0.5 * s)};
  }

  void ekf_sample() {
    const double dt = to_seconds(kEkfPeriod);
    ekf_err += ekf_vel_err * dt;
    ekf_vel_err += Eigen::Vector2d(rng.normal(0.002), rng.normal(0.002)) * std::sqrt(dt);
    if (t >= next_fix) {
      // the correction pulls the error towards a fresh fix error: a jump of a few mm
      ekf_err = 0.6 * ekf_err + 0.4 * Eigen::Vector2d(rng.normal(0.006), rng.normal(0.006));
      ekf_vel_err *= 0.7;
      last_fix = t - 150000;  // measured 150 ms before
      next_fix += kFixPeriod;
    }
    ekf_err += ekf_jump(t);
    EkfInput e;
    e.utime = t;
    e.running = ekf_running;
    e.position = truth(t) + ekf_err;
    e.velocity = truth_velocity(t) + ekf_vel_err;
    e.position_var = 2 * 0.005 * 0.005;
    e.last_fix_utime = last_fix;
    ++ekf_samples;
    outs.push_back({sw.on_ekf(e), truth(t), e.position});
  }

  void run_for(double seconds) {
    const Utime end = t + from_seconds(seconds);
    for (; t < end; t += 1000) {
      while (next_frame <= t) {
        const double s = s_of(next_frame);
        if (!frames_stop(s)) {
          VisionInput v;
          v.utime = next_frame;
          v.detected = !covered(s);
          const Eigen::Vector2d p =
              truth(next_frame) + vision_error(s) + Eigen::Vector2d(rng.normal(vision_sigma), rng.normal(vision_sigma));
          v.position = Eigen::Vector3d(p.x(), p.y(), 0);
          in_flight.push_back(v);
        }
        next_frame += kFramePeriod;
      }
      while (!in_flight.empty() && in_flight.front().utime + vision_latency <= t) {
        sw.on_vision(in_flight.front());
        in_flight.pop_front();
      }
      if ((t - kT0) % kEkfPeriod == 0) ekf_sample();
    }
  }

  // first output time (s since start) at or after `from_s` with this source
  double first_source(Source s, double from_s) const {
    for (const auto& o : outs)
      if (s_of(o.o.utime) >= from_s && o.o.source == s) return s_of(o.o.utime);
    return 1e9;
  }
  // largest |output step - truth step| over consecutive outputs in [from_s, to_s)
  double max_step(double from_s, double to_s) const {
    double m = 0;
    for (size_t k = 1; k < outs.size(); ++k) {
      const double s = s_of(outs[k].o.utime);
      if (s < from_s || s >= to_s) continue;
      const Eigen::Vector2d d =
          (outs[k].o.position.head<2>() - outs[k - 1].o.position.head<2>()) - (outs[k].truth - outs[k - 1].truth);
      m = std::max(m, d.norm());
    }
    return m;
  }
  double rmse(double from_s, double to_s, Source only) const {
    double s2 = 0;
    int n = 0;
    for (const auto& o : outs) {
      const double s = s_of(o.o.utime);
      if (s < from_s || s >= to_s || o.o.source != only) continue;
      s2 += (o.o.position.head<2>() - o.truth).squaredNorm();
      ++n;
    }
    return n ? std::sqrt(s2 / n) : -1;
  }
  int switches_in(double from_s, double to_s) const {
    int n = 0;
    for (size_t k = 1; k < outs.size(); ++k) {
      const double s = s_of(outs[k].o.utime);
      if (s >= from_s && s < to_s && outs[k].o.source != outs[k - 1].o.source) ++n;
    }
    return n;
  }
};

}  // namespace

TEST_CASE("switcher: VISION while the marker is seen, every EKF sample answered, accuracy of vision between images") {
  Scenario sc;
  sc.run_for(5);
  CHECK(sc.outs.size() == static_cast<size_t>(sc.ekf_samples));
  const double since = sc.first_source(Source::Vision, 0);
  std::printf("switcher: first VISION output at %.3f s; VISION RMSE %.2f mm (EKF error ~%.1f mm)\n", since,
              1000 * sc.rmse(1, 5, Source::Vision), 1000 * sc.ekf_err.norm());
  CHECK(since <= 3 * 0.0334 + 0.01 + 0.006);        // the third detection, plus its latency
  CHECK(sc.first_source(Source::Ekf, 0) == 0);      // the EKF answers until vision is confirmed
  CHECK(sc.first_source(Source::Ekf, 0.2) == 1e9);  // nothing disagreed: never again
  // carried forward by the EKF's motion between 30 Hz images: vision's accuracy at 200 Hz
  CHECK(sc.rmse(1, 5, Source::Vision) < 0.0006);
  CHECK(sc.sw.counters().switches == 2);  // NONE -> EKF -> VISION
}

TEST_CASE(
    "switcher: EKF within one frame of the first detected=false, back after N agreeing frames, no step either way") {
  Scenario sc;
  sc.covered = [](double s) { return s >= 3.0 && s < 5.0; };
  sc.run_for(8);
  const double lost = sc.first_source(Source::Ekf, 2.9);
  // the first covered image is at the first frame time >= 3.0 s; its result arrives 8 ms later
  const double first_covered = std::ceil(3.0 / to_seconds(kFramePeriod)) * to_seconds(kFramePeriod);
  std::printf("switcher: first covered image %.3f s, EKF from %.3f s; VISION again at %.3f s\n", first_covered, lost,
              sc.first_source(Source::Vision, 4.9));
  CHECK(lost >= first_covered);
  CHECK(lost <= first_covered + to_seconds(kFramePeriod));
  const double back = sc.first_source(Source::Vision, 4.9);
  // the third clear frame's result (latency 8 ms), at the next EKF sample
  const double third_clear = (std::ceil(5.0 / to_seconds(kFramePeriod)) + 2) * to_seconds(kFramePeriod) + 0.008;
  CHECK(back >= third_clear);
  CHECK(back <= third_clear + 0.0051);
  CHECK(sc.sw.counters().to_ekf_lost == 1);
  CHECK(sc.sw.counters().to_vision_reacquired == 2);  // start-up and the return
  // handovers: the step beyond the robot's own motion stays sub-millimetre, while the naive
  // switch would jump by the EKF's whole error
  const double step_out = sc.max_step(lost - 0.001, lost + 0.001);
  const double step_back = sc.max_step(back - 0.001, back + 0.25);  // the whole blend
  double naive = 0;
  for (const auto& o : sc.outs)
    if (std::fabs(Scenario::s_of(o.o.utime) - lost) < 1e-6) naive = (o.ekf - o.truth).norm();
  std::printf("switcher: step at VISION->EKF %.3f mm, over the blend back %.3f mm; naive switch %.2f mm\n",
              1000 * step_out, 1000 * step_back, 1000 * naive);
  CHECK(step_out < 0.0015);  // the smoothed vision anchor against the last frame: vision noise
  CHECK(step_back < 0.0015);
  CHECK(naive > 0.002);
  // during the cover the EKF + frozen offset beats the bare EKF
  double bare2 = 0, ours2 = 0;
  int n = 0;
  for (const auto& o : sc.outs) {
    const double s = Scenario::s_of(o.o.utime);
    if (s < 3.05 || s >= 3.6) continue;
    bare2 += (o.ekf - o.truth).squaredNorm();
    ours2 += (o.o.position.head<2>() - o.truth).squaredNorm();
    ++n;
  }
  std::printf("switcher: first 0.55 s of the cover: EKF+offset %.2f mm RMSE vs bare EKF %.2f mm\n",
              1000 * std::sqrt(ours2 / n), 1000 * std::sqrt(bare2 / n));
  CHECK(ours2 < bare2);
}

TEST_CASE("switcher: an EKF correction landing on the very sample of the return to vision does not step") {
  auto run = [](Utime jump_at) {
    Scenario sc;
    sc.covered = [](double s) { return s >= 3.0 && s < 5.0; };
    sc.ekf_jump = [=](Utime t) { return t == jump_at ? Eigen::Vector2d(0.005, -0.004) : Eigen::Vector2d(0, 0); };
    sc.run_for(6);
    return sc;
  };
  const Scenario first = run(0);
  const double back = first.first_source(Source::Vision, 4.9);
  const Scenario sc = run(kT0 + from_seconds(back));
  REQUIRE(sc.first_source(Source::Vision, 4.9) == back);
  const double step = sc.max_step(back - 0.001, back + 0.25);
  std::printf("switcher: 6.4 mm EKF jump on the switching sample: largest step over the blend %.3f mm\n", 1000 * step);
  CHECK(step < 0.0015);
}

TEST_CASE("switcher: a single good frame inside a cover does not switch (flicker)") {
  Scenario sc;
  // covered from 3.0 s to 5.0 s except for exactly one frame around 4.0 s
  const double frame = to_seconds(kFramePeriod);
  const double good = std::ceil(4.0 / frame) * frame;
  sc.covered = [=](double s) { return s >= 3.0 && s < 5.0 && std::fabs(s - good) > frame / 2; };
  sc.run_for(6);
  CHECK(sc.switches_in(3.2, 4.99) == 0);
  CHECK(sc.first_source(Source::Vision, 3.2) >= 5.0);
  SECTION("two good frames are not enough either (N = 3)") {
    Scenario two;
    two.covered = [=](double s) { return s >= 3.0 && s < 5.0 && (s < good - frame / 2 || s > good + 1.5 * frame); };
    two.run_for(6);
    CHECK(two.switches_in(3.2, 4.99) == 0);
  }
}

TEST_CASE("switcher: frames stop (camera frozen, vision down): EKF within the staleness timeout, reason stale") {
  Scenario sc;
  sc.frames_stop = [](double s) { return s >= 3.0 && s < 4.0; };
  sc.run_for(5);
  // last result: the image before 3.0 s, arrived 8 ms later; stale 4 frame periods after that image
  const double frame = to_seconds(kFramePeriod);
  const double last_image = std::floor(3.0 / frame) * frame;
  const double ekf_from = sc.first_source(Source::Ekf, 2.9);
  std::printf("switcher: last image %.3f s, EKF from %.3f s (timeout %.3f s)\n", last_image, ekf_from, 4 * frame);
  CHECK(ekf_from > last_image + 4 * frame - 0.006);
  CHECK(ekf_from <= last_image + 4 * frame + 0.006);
  CHECK(sc.sw.counters().to_ekf_stale == 1);
  CHECK(sc.first_source(Source::Vision, 4.0) < 4.2);
}

TEST_CASE("switcher: an EKF that is not RUNNING is never used, NONE when vision is gone too") {
  Scenario sc;
  sc.ekf_running = false;
  sc.ekf_err = Eigen::Vector2d(50, 50);  // far off: any use of it would show
  sc.covered = [](double s) { return s >= 2.0; };
  sc.run_for(3);
  double worst = 0;
  for (const auto& o : sc.outs)
    if (o.o.source != Source::None) worst = std::max(worst, (o.o.position.head<2>() - o.truth).norm());
  CHECK(worst < 0.01);
  CHECK(sc.first_source(Source::Vision, 0) < 0.2);  // vision alone, from detections
  CHECK(sc.first_source(Source::Ekf, 0) == 1e9);
  CHECK(sc.outs.back().o.source == Source::None);
  CHECK(sc.outs.size() == static_cast<size_t>(sc.ekf_samples));  // still one answer per EKF_STATE
}

TEST_CASE(
    "switcher: a wrong detection in VISION is rejected, vision that persistently disagrees wins after the override "
    "count") {
  Scenario sc;
  sc.vision_error = [](double s) {
    if (std::fabs(s - 2.0) < 0.02) return Eigen::Vector2d(0.10, 0);  // one wrong frame
    if (s >= 4.0) return Eigen::Vector2d(0.08, 0.0);                 // the EKF is 8 cm off from here
    return Eigen::Vector2d(0, 0);
  };
  sc.run_for(3);
  CHECK(sc.sw.counters().vision_rejected == 1);
  CHECK(sc.max_step(1.9, 2.2) < 0.001);  // the wrong frame never reached the output
  CHECK(sc.switches_in(1.9, 3) == 0);
  sc.run_for(3);  // to 6 s: the detections now disagree with the estimate by 8 cm, consistently
  CHECK(sc.sw.counters().vision_overrides == 1);
  CHECK(sc.sw.counters().to_ekf_rejected == 1);  // rejected for longer than the timeout
  // vision won: the output follows it again
  const auto& last = sc.outs.back();
  CHECK((last.o.position.head<2>() - (last.truth + Eigen::Vector2d(0.08, 0))).norm() < 0.002);
  CHECK(last.o.source == Source::Vision);
}

TEST_CASE("switcher: the offset holds while the EKF gets no fixes and fades with them") {
  SwitchParams p;
  p.offset_fade_s = 1.0;
  p.fix_gap_s = 1.0;
  Scenario sc(p);
  sc.covered = [](double s) { return s >= 2.0; };
  sc.run_for(2.1);
  REQUIRE(sc.sw.source() == Source::Ekf);
  const Eigen::Vector2d o0 = sc.outs.back().o.offset;
  REQUIRE(o0.norm() > 0.001);
  SECTION("fixes keep coming: exp(-t/tau)") {
    sc.run_for(1.0);
    const double ratio = sc.outs.back().o.offset.norm() / o0.norm();
    CHECK(ratio == Approx(std::exp(-1.0)).epsilon(0.03));
  }
  SECTION("no fix for longer than fix_gap_s: it holds") {
    sc.next_fix = kT0 + from_seconds(100);  // blackout from now
    sc.run_for(1.5);                        // the last fix ages past 1 s after ~0.85 s
    sc.run_for(1.0);
    const Eigen::Vector2d o1 = sc.outs.back().o.offset;
    sc.run_for(1.0);
    CHECK((sc.outs.back().o.offset - o1).norm() < 1e-12);
  }
}

TEST_CASE("switcher: an EKF reacquisition (its position jumped) resets the frozen offset") {
  Scenario sc;
  sc.covered = [](double s) { return s >= 2.0; };
  sc.run_for(2.5);
  REQUIRE(sc.outs.back().o.offset.norm() > 0.001);
  EkfInput e;
  e.utime = sc.t;
  e.running = true;
  e.position = Scenario::truth(sc.t);
  e.velocity = Scenario::truth_velocity(sc.t);
  e.last_fix_utime = sc.t;
  e.reacquisitions = 1;
  const SwitchOutput o = sc.sw.on_ekf(e);
  CHECK(o.offset.norm() == 0);
  CHECK(sc.sw.counters().offset_resets == 1);
}

TEST_CASE("switcher: with the EKF silent, detections answer alone, with both silent, a NONE heartbeat") {
  PositionSwitch sw;
  for (int k = 0; k < 5; ++k) {
    VisionInput v{kT0 + k * kFramePeriod, true, {0.5 + 0.003 * k, -0.5, 0}};
    auto o = sw.on_vision(v);
    REQUIRE(o);  // no EKF at all: vision alone
    if (k >= 2) CHECK(o->source == Source::Vision);
  }
  CHECK(!sw.on_tick(kT0 + 5 * kFramePeriod));  // vision fresh: nothing to add
  auto none = sw.on_tick(kT0 + from_seconds(1));
  REQUIRE(none);
  CHECK(none->source == Source::None);
  CHECK(none->position.x() == Approx(0.512).margin(0.002));  // the last position, held
  CHECK(none->age_s > 0.8);
}

TEST_CASE("switcher node: undecodable, NaN and backwards utime on both inputs are counted and dropped") {
  LoopHost host;
  Config profile = Config::load_file(test::sim_profile());
  Config section = profile.section("switcher");
  host.add_node("switcher", node_spec("switcher").make(section, profile));
  std::vector<robot_position_t> outs;
  host.set_tap([&](const std::string& ch, const std::vector<uint8_t>& b, Utime) {
    if (ch != channel::kRobotPosition) return;
    robot_position_t m;
    REQUIRE(m.decode(b.data(), 0, static_cast<int>(b.size())) == static_cast<int>(b.size()));
    outs.push_back(m);
  });
  host.start(kT0);
  auto push = [&](const char* ch, const auto& m) {
    std::vector<uint8_t> b(static_cast<size_t>(m.getEncodedSize()));
    m.encode(b.data(), 0, static_cast<int>(b.size()));
    host.push(ch, b, m.utime);
  };
  const auto ekf = [](Utime u, double x) { return running_ekf(u, x); };
  const auto det = [](Utime u, double x) { return seen_at(u, x); };
  Utime t = kT0 + 5000;
  for (int k = 0; k < 40; ++k, t += 5000) {
    push(channel::kEkfState, ekf(t, 0.5));
    if (k % 7 == 0) push(channel::kMarkerDetection, det(t, 0.5));
  }
  host.drain();
  const size_t good = outs.size();
  REQUIRE(good == 40);
  host.push(channel::kEkfState, {1, 2, 3}, t);
  host.push(channel::kMarkerDetection, {1, 2, 3}, t);
  push(channel::kEkfState, ekf(t, std::nan("")));
  auto d = det(t, std::nan(""));
  push(channel::kMarkerDetection, d);
  push(channel::kEkfState, ekf(t - 100000, 0.5));         // backwards
  push(channel::kMarkerDetection, det(t - 100000, 0.5));  // backwards
  auto not_seen = det(t + 1, std::nan(""));
  not_seen.detected = false;  // detected=false: its other fields are meaningless, NaN is fine
  push(channel::kMarkerDetection, not_seen);
  host.run_until(t + 2 * kMicrosPerSecond);
  const StatusCounters* st = host.status_of("switcher");
  REQUIRE(st);
  CHECK(st->dropped_bad_input() == 6);
  // nothing for the bad input; once the EKF falls silent, NONE heartbeats at 10 Hz (the last
  // position held)
  CHECK(outs.size() >= good + 17);
  CHECK(outs.size() <= good + 20);
  for (size_t k = 0; k < outs.size(); ++k) {
    CHECK(std::isfinite(outs[k].position[0]));
    CHECK(std::fabs(outs[k].position[0] - 0.5) < 1e-9);
    if (k >= good) CHECK(outs[k].source == robot_position_t::NONE);
  }
}
