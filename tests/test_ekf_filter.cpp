// EkfFilter core: calibration, convergence, gating, stale/late fixes, latency compensation.
#include "ekf/filter.hpp"
#include "ekf/node.hpp"
#include "test_support.hpp"

#include <tandem/frames.hpp>
#include <tandem/rng.hpp>

#include <catch2/catch.hpp>

#include <algorithm>
#include <cstdio>
#include <deque>
#include <fstream>

using namespace tandem;
using namespace tandem::ekf;

namespace {

constexpr Utime kT0 = 1700000000000000;
constexpr Utime kImuPeriod = 5000;  // 200 Hz

ImuSample still_sample(Utime t, Rng& rng, const Eigen::Vector3d& bias = {0.05, -0.03, 0.08}, double sigma = 0.02) {
  ImuSample s;
  s.utime = t;
  s.accel_body =
      Eigen::Vector3d(0, 0, 9.80665) + bias + Eigen::Vector3d(rng.normal(sigma), rng.normal(sigma), rng.normal(sigma));
  s.orientation = Eigen::Quaterniond::Identity();
  return s;
}

// Runs a stationary robot at `p` with fixes of noise sigma every 274 ms (no latency).
struct StaticRun {
  EkfFilter f;
  Rng rng{7};
  Eigen::Vector2d p;
  double sigma;
  Utime t = kT0;
  Utime next_fix = kT0 + 274000;
  StaticRun(const EkfParams& params, const Eigen::Vector2d& truth, double fix_sigma)
      : f(params), p(truth), sigma(fix_sigma) {}
  void run_for(double seconds, std::vector<double>* errors = nullptr) {
    const Utime end = t + from_seconds(seconds);
    while (t < end) {
      t += kImuPeriod;
      f.on_imu(still_sample(t, rng));
      if (t >= next_fix) {
        f.on_fix(Fix{t, p + Eigen::Vector2d(rng.normal(sigma), rng.normal(sigma))});
        next_fix += 274000;
      }
      if (errors && f.phase() != Phase::Calibrating) errors->push_back((f.state().head<2>() - p).norm());
    }
  }
};

// The start-up calibration of a 3 s stationary run at (0.8, -0.8) with 6 mm fixes, as a service
// stores it, and the time that run ended (a restarted filter takes it up from there).
struct StoredCalibration {
  Calibration cal;
  Utime end;
};
StoredCalibration stationary_calibration(const EkfParams& params) {
  StaticRun first(params, {0.8, -0.8}, 0.006);
  first.run_for(3.0);
  const auto cal = first.f.calibration();
  REQUIRE(cal);
  return {*cal, first.t};
}

// RMSE of a filter over 20 s of a robot standing at (0.8, -0.8) with 6 mm fixes, after 3 s of
// start-up; and its counters then.
double standing_rmse(const EkfParams& params, Counters* counters = nullptr) {
  StaticRun run(params, {0.8, -0.8}, 0.006);
  run.run_for(3.0);
  std::vector<double> errors;
  run.run_for(20.0, &errors);
  double s2 = 0;
  for (double e : errors) s2 += e * e;
  if (counters) *counters = run.f.counters();
  return std::sqrt(s2 / static_cast<double>(errors.size()));
}

// A restart while the robot drives along x at constant speed (its IMU as quiet as a still one's):
// the filter takes up the calibration of a 3 s stationary run (its x bias edited first, if
// asked) and starts from the first fixes that agree on a line.
struct Restarted {
  EkfFilter f;
  Utime t = kT0;
  Rng rng;
  Eigen::Vector2d p;
  double speed;
  Restarted(const EkfParams& params, const Eigen::Vector2d& start, double speed_mps, uint64_t seed,
            double x_bias_error = 0)
      : f(params), rng(seed), p(start), speed(speed_mps) {
    StoredCalibration stored = stationary_calibration(params);
    stored.cal.accel_bias.x() += x_bias_error;
    f.preset_calibration(stored.cal);
    t = stored.end;
  }
  // IMU sample i of the drive; a fix (6 mm noise) every 55 samples
  void step(int i) {
    t += kImuPeriod;
    p.x() += speed * to_seconds(kImuPeriod);
    f.on_imu(still_sample(t, rng));
    if (i % 55 == 0) f.on_fix(Fix{t, p + Eigen::Vector2d(rng.normal(0.006), rng.normal(0.006))});
  }
  double error() const { return (f.state().head<2>() - p).norm(); }
};

// The supervised cell's case: a restart while the robot passes at 0.1 m/s, its third fix a 5 cm
// outlier (the start from one fix it had before let it in, with a wrong velocity; the track
// starter leaves it out), then a stop for the grasp and driving on. Fixes come 150 ms late,
// every 0.275 s. Returns the worst error while RUNNING after 5 s (of 8).
double restart_outlier_stop(uint64_t seed, bool* running_at_end) {
  Restarted r(EkfParams{}, {0.34, -0.35}, 0.0, seed);
  auto speed_at = [](double t) {  // m/s along x: drive, stop over 0.4 s, stand, drive on
    if (t < 1.2) return 0.1;
    if (t < 1.6) return 0.1 - 0.25 * (t - 1.2);
    if (t < 3.0) return 0.0;
    if (t < 3.4) return 0.25 * (t - 3.0);
    return 0.1;
  };
  std::deque<std::pair<Utime, Fix>> in_flight;  // delivery time, fix
  const Utime start = r.t;
  int fixes = 0;
  double worst = 0;
  for (int i = 1; i <= 200 * 8; ++i) {
    const double t = to_seconds(r.t - start);
    const double v0 = speed_at(t);
    r.t += kImuPeriod;
    const double v1 = speed_at(to_seconds(r.t - start));
    r.p.x() += 0.5 * (v0 + v1) * to_seconds(kImuPeriod);
    ImuSample s = still_sample(r.t, r.rng);
    s.accel_body.x() += (v1 - v0) / to_seconds(kImuPeriod);
    r.f.on_imu(s);
    if (i % 55 == 0) {
      Eigen::Vector2d z = r.p + Eigen::Vector2d(r.rng.normal(0.006), r.rng.normal(0.006));
      if (++fixes == 3) z += Eigen::Vector2d(0.05, -0.03);
      in_flight.emplace_back(r.t + 150000, Fix{r.t, z});
    }
    while (!in_flight.empty() && in_flight.front().first <= r.t) {
      r.f.on_fix(in_flight.front().second);
      in_flight.pop_front();
    }
    if (r.f.phase() == Phase::Running && t > 5.0) worst = std::max(worst, r.error());
  }
  *running_at_end = r.f.phase() == Phase::Running;
  return worst;
}

}  // namespace

TEST_CASE("calibration estimates the accelerometer bias from stationary samples") {
  EkfParams params;
  StaticRun run(params, {0.8, -0.8}, 0.006);
  REQUIRE(run.f.phase() == Phase::Calibrating);
  run.run_for(1.0);
  CHECK(run.f.phase() == Phase::Calibrating);
  run.run_for(1.5);
  REQUIRE(run.f.phase() == Phase::Running);
  CHECK(run.f.bias().x() == Approx(0.05).margin(0.005));
  CHECK(run.f.bias().y() == Approx(-0.03).margin(0.005));
  CHECK(run.f.bias().z() == Approx(0.08).margin(0.005));
  CHECK(run.f.accel_sigma().x() == Approx(0.02).margin(0.004));
}

TEST_CASE("a stationary filter averages fixes: its spread is well below the fixes'") {
  Counters c;
  const double rmse = standing_rmse(EkfParams{}, &c);
  INFO("rmse " << rmse);
  CHECK(rmse < 0.6 * 0.006 * std::sqrt(2.0));  // 2-D RMS of a single fix is sigma * sqrt(2)
  CHECK(c.rejected_outlier == 0);
}

TEST_CASE("convergence from a 5 cm initial error to below 1 cm within 0.5 s (Fig. 11)") {
  EkfParams params;
  StaticRun run(params, {0.8, -0.8}, 0.006);
  run.run_for(2.5);
  REQUIRE(run.f.phase() == Phase::Running);
  // displace the estimate by 5 cm and give it the covariance of an uncertain start
  EkfFilter::Vec4 x = run.f.state();
  x.head<2>() = run.p + Eigen::Vector2d(0.03, 0.04);
  run.f.set_state(x);
  run.f.inflate_position(0.05);
  run.run_for(0.5);
  const double error = (run.f.state().head<2>() - run.p).norm();
  std::printf("convergence: 5 cm initial error -> %.2f mm after 0.5 s\n", 1000 * error);
  CHECK(error < 0.01);
}

TEST_CASE("repeated readings are dropped as stale, not used") {
  EkfParams params;
  StaticRun run(params, {0.8, -0.8}, 0.006);
  run.run_for(3.0);
  const auto accepted = run.f.counters().accepted;
  const Fix f{run.t, {0.81, -0.8}};
  CHECK(run.f.on_fix(f) == FixVerdict::Accepted);
  CHECK(run.f.on_fix(f) == FixVerdict::RejectedStale);                    // same stamp, same values
  CHECK(run.f.on_fix(Fix{run.t + 1, f.z}) == FixVerdict::RejectedStale);  // same values (eq. 16 "= 0")
  CHECK(run.f.counters().accepted == accepted + 1);
  CHECK(run.f.counters().rejected_stale == 2);
}

TEST_CASE("a late fix is applied at its own time: same result as delivering it on time") {
  EkfParams params;
  StaticRun on_time(params, {0.8, -0.8}, 0.006), late(params, {0.8, -0.8}, 0.006);
  on_time.run_for(3.0);
  late.run_for(3.0);
  // the robot now accelerates along x at 0.2 m/s^2; a fix at t_f arrives 150 ms late
  auto moving = [](Utime t, Utime t0) {
    ImuSample s;
    s.utime = t;
    s.accel_body = Eigen::Vector3d(0.2 + 0.05, -0.03, 9.80665 + 0.08);
    s.orientation = Eigen::Quaterniond::Identity();
    (void)t0;
    return s;
  };
  const Utime t0 = on_time.t;
  const Utime t_fix = t0 + 100000;
  const Fix fix{t_fix, on_time.f.state().head<2>() + Eigen::Vector2d(0.004, 0.0)};
  for (Utime t = t0 + kImuPeriod; t <= t0 + 250000; t += kImuPeriod) {
    on_time.f.on_imu(moving(t, t0));
    if (t == t_fix) on_time.f.on_fix(fix);
    late.f.on_imu(moving(t, t0));
  }
  CHECK(late.f.on_fix(fix) == FixVerdict::Accepted);
  CHECK((late.f.state() - on_time.f.state()).norm() < 1e-9);
  CHECK((late.f.covariance() - on_time.f.covariance()).norm() < 1e-12);
}

TEST_CASE("a fix older than the history is rejected as late") {
  EkfParams params;
  params.history_s = 0.5;
  StaticRun run(params, {0.8, -0.8}, 0.006);
  run.run_for(4.0);
  CHECK(run.f.on_fix(Fix{run.t - from_seconds(0.8), {0.8, -0.8}}) == FixVerdict::RejectedLate);
  CHECK(run.f.counters().rejected_late == 1);
}

TEST_CASE("both gates reject a 0.1 m jump and accept ordinary fixes") {
  for (GateKind kind : {GateKind::Paper, GateKind::Mahalanobis}) {
    EkfParams params;
    params.gate.kind = kind;
    StaticRun run(params, {0.8, -0.8}, 0.006);
    run.run_for(6.0);
    INFO("gate " << (kind == GateKind::Paper ? "paper" : "mahalanobis"));
    CHECK(run.f.counters().rejected_outlier == 0);
    for (double angle : {0.0, 1.0, 2.0, 3.0, 4.0, 5.0}) {
      const Eigen::Vector2d jump = 0.1 * Eigen::Vector2d(std::cos(angle), std::sin(angle));
      run.t += kImuPeriod;
      run.f.on_imu(still_sample(run.t, run.rng));
      CHECK(run.f.on_fix(Fix{run.t, run.p + jump}) == FixVerdict::RejectedOutlier);
      run.run_for(0.3);  // good fixes in between
    }
  }
}

TEST_CASE("paper rule, mended: a stationary robot keeps accepting fixes") {
  GateParams g;
  const LastAccepted last{0, {0.5, -0.5}};
  // the unmended rule (rho * v * dT with v = 0) would reject everything
  CHECK(paper_gate_accepts(g, last, 274000, {0.51, -0.5}, {0, 0}));
  CHECK_FALSE(paper_gate_accepts(g, last, 274000, {0.6, -0.5}, {0, 0}));
  // moving at 0.1 m/s: compared with the last accepted fix advanced by the velocity
  CHECK(paper_gate_accepts(g, last, 274000, {0.5274, -0.5}, {0.1, 0}));
  CHECK_FALSE(paper_gate_accepts(g, last, 274000, {0.4274, -0.5}, {0.1, 0}));
}

TEST_CASE("a kidnapped robot is re-acquired after a consistent run of rejected fixes") {
  EkfParams params;
  StaticRun run(params, {0.8, -0.8}, 0.006);
  run.run_for(5.0);
  run.p += Eigen::Vector2d(0.3, 0.0);
  run.run_for(1.5);
  CHECK(run.f.counters().reacquisitions == 1);
  CHECK((run.f.state().head<2>() - run.p).norm() < 0.02);
}

TEST_CASE("IMU samples whose time does not increase change nothing") {
  EkfParams params;
  StaticRun run(params, {0.8, -0.8}, 0.006);
  run.run_for(3.0);
  const auto x = run.f.state();
  ImuSample s = still_sample(run.t, run.rng);
  s.accel_body.x() += 5;
  CHECK_FALSE(run.f.on_imu(s));
  s.utime = run.t - 1000;
  CHECK_FALSE(run.f.on_imu(s));
  CHECK(run.f.state() == x);
}

TEST_CASE("calibration waits while the robot cruises at constant speed (quiet accelerometer, moving fixes)") {
  EkfParams params;
  EkfFilter f(params);
  Rng rng(9);
  Utime t = kT0, next_fix = kT0 + 274000;
  Eigen::Vector2d p(0.3, -0.5);
  const Eigen::Vector2d v(0.1, 0.0);
  // 4 s cruising: the IMU sees no acceleration, but the fixes move 0.4 m
  for (int i = 0; i < 800; ++i) {
    t += kImuPeriod;
    p += v * 0.005;
    f.on_imu(still_sample(t, rng));
    if (t >= next_fix) {
      f.on_fix(Fix{t, p});
      next_fix += 274000;
    }
  }
  CHECK(f.phase() == Phase::Calibrating);
  CHECK(f.counters().calibration_restarts >= 1);
  // then it stops: calibration completes on the stationary window
  for (int i = 0; i < 500; ++i) {
    t += kImuPeriod;
    f.on_imu(still_sample(t, rng));
    if (t >= next_fix) {
      f.on_fix(Fix{t, p + Eigen::Vector2d(rng.normal(0.006), rng.normal(0.006))});
      next_fix += 274000;
    }
  }
  CHECK(f.phase() == Phase::Running);
  CHECK((f.state().head<2>() - p).norm() < 0.01);
}

TEST_CASE("a stored calibration is taken up again: three agreeing fixes start the filter, no stationary window") {
  EkfParams params;
  const auto [cal, end] = stationary_calibration(params);
  const std::string path = tandem::test::out_path("ekf_calibration.yaml");
  REQUIRE(write_calibration(path, cal));
  std::string why;
  const auto back = read_calibration(path, &why);
  REQUIRE(back);
  CHECK((back->accel_bias - cal.accel_bias).norm() < 1e-9);
  CHECK((back->fix_sigma - cal.fix_sigma).norm() < 1e-9);

  EkfFilter restarted(params);
  restarted.preset_calibration(*back);
  Rng rng(3);
  const Utime t = end + 5000;
  // the start: once three fixes agree on one line (the robot may be driving; no stationary window),
  // RUNNING once two more agree with it
  for (int k = 0; k <= 5; ++k) {
    const Utime tk = t + Utime{k} * 270000;
    restarted.on_imu(still_sample(tk, rng));
    const FixVerdict v = restarted.on_fix(Fix{tk, {0.8 + 0.002 * k, -0.8}});
    CHECK(v == (k < 2 ? FixVerdict::Calibrating : k == 2 ? FixVerdict::Initialised : FixVerdict::Accepted));
    CHECK(restarted.phase() == (k < 4 ? Phase::Calibrating : Phase::Running));
  }
  CHECK(restarted.bias().x() == Approx(cal.accel_bias.x()).margin(0.001));  // the fixes since refine it

  CHECK_FALSE(read_calibration(tandem::test::out_path("missing_calibration.yaml"), &why));
  std::ofstream(tandem::test::out_path("bad_calibration.yaml")) << "utime: 1\naccel_bias: [1, 2]\n";
  CHECK_FALSE(read_calibration(tandem::test::out_path("bad_calibration.yaml"), &why));
  CHECK(why.find("wrong length") != std::string::npos);
}

TEST_CASE("a repeated position with a fresh stamp is a repeat too, also after other fixes") {
  EkfParams params;
  StaticRun run(params, {0.8, -0.8}, 0.006);
  run.run_for(3.0);
  const Fix a{run.t, {0.805, -0.8}}, b{run.t + 100000, {0.797, -0.803}};
  CHECK(run.f.on_fix(a) == FixVerdict::Accepted);
  CHECK(run.f.on_fix(b) == FixVerdict::Accepted);
  // the system hands out a's reading again, stamped now
  CHECK(run.f.on_fix(Fix{run.t + 200000, a.z}) == FixVerdict::RejectedStale);
}

TEST_CASE("R calibrated too small from a few start-up fixes adapts to the real noise") {
  // 7 start-up fixes that happen to agree within 1 mm, the true noise is 7 mm. Taken alone
  // (no prior weight) R calibrates to its floor and, without adaptation, the gate then rejects
  // good fixes; the configured r_sigma weighted as r_prior_fixes fixes keeps R near the truth
  // from the start, and adaptation mends what is left.
  struct Variant {
    bool adapt;
    int prior_fixes;
  };
  for (const Variant variant : {Variant{false, 0}, Variant{false, 8}, Variant{true, 0}, Variant{true, 8}}) {
    const bool adapt = variant.adapt;
    EkfParams params;
    params.adapt_r = adapt;
    params.r_prior_fixes = variant.prior_fixes;
    EkfFilter f(params);
    Rng rng(3);
    Utime t = kT0;
    const Eigen::Vector2d p(0.8, -0.8);
    int fixes = 0, accepted = 0;
    for (int i = 0; i < 200 * 120; ++i) {
      t += kImuPeriod;
      f.on_imu(still_sample(t, rng));
      if (i % 55 != 54) continue;
      const double sigma = fixes < 7 ? 0.0005 : 0.007;
      const auto v = f.on_fix(Fix{t, p + Eigen::Vector2d(rng.normal(sigma), rng.normal(sigma))});
      if (++fixes > 40) accepted += v == FixVerdict::Accepted;
    }
    const double share = static_cast<double>(accepted) / (fixes - 40);
    const double r = std::sqrt(f.measurement_noise()(0, 0));
    std::printf("R adaptation %s, prior %d fixes: R sigma %.1f mm, %.1f %% of good fixes accepted\n",
                adapt ? "on " : "off", variant.prior_fixes, 1e3 * r, 100 * share);
    if (adapt || variant.prior_fixes > 0) {
      CHECK(r == Approx(0.007).epsilon(0.3));
      CHECK(share >= 0.98);
    } else {
      CHECK(r < 0.0031);  // stuck at its floor
    }
  }
}

TEST_CASE("the accelerometer bias and the IMU's yaw error are learned online while the robot turns") {
  // calibrated at rest with the true bias; then the bias steps by 0.03 m/s^2 and the IMU's yaw
  // reference is 0.03 rad off, while the robot drives a 0.3 m circle at 0.1 m/s
  EkfParams params;
  EkfFilter f(params);
  Rng rng(5);
  Utime t = kT0;
  const Eigen::Vector3d bias0(0.05, -0.03, 0.08), bias1(0.08, -0.05, 0.08);
  const Eigen::Vector2d c(0.8, -0.8);
  const double r = 0.3, v = 0.1, w = v / r;
  Eigen::Vector2d p = c + Eigen::Vector2d(r, 0);
  double worst_late = 0;
  for (int i = 0; i < 200 * 90; ++i) {
    t += kImuPeriod;
    const double s = to_seconds(t - kT0);
    ImuSample m;
    m.utime = t;
    if (s < 3) {
      m = still_sample(t, rng, bias0);
    } else {
      const double th = w * (s - 3), psi = th + M_PI / 2;
      p = c + r * Eigen::Vector2d(std::cos(th), std::sin(th));
      // centripetal acceleration v^2/r towards the centre: in the body frame (x forward) it is +y
      m.accel_body = Eigen::Vector3d(0, v * v / r, 9.80665) + bias1 +
                     Eigen::Vector3d(rng.normal(0.02), rng.normal(0.02), rng.normal(0.02));
      m.gyro_body = Eigen::Vector3d(0, 0, w);
      m.orientation = quat_from_yaw(psi - 0.03);
    }
    f.on_imu(m);
    if (i % 55 == 54) f.on_fix(Fix{t, p + Eigen::Vector2d(rng.normal(0.006), rng.normal(0.006))});
    if (s > 60) worst_late = std::max(worst_late, (f.state().head<2>() - p).norm());
  }
  std::printf(
      "online IMU errors: bias %.4f %.4f (true %.4f %.4f), yaw correction %.4f rad (true 0.03); worst error "
      "after 60 s %.1f mm\n",
      f.bias().x(), f.bias().y(), bias1.x(), bias1.y(), f.yaw_correction(), 1e3 * worst_late);
  CHECK(f.bias().x() == Approx(bias1.x()).margin(0.01));
  CHECK(f.bias().y() == Approx(bias1.y()).margin(0.01));
  CHECK(f.yaw_correction() == Approx(0.03).margin(0.015));
  CHECK(worst_late < 0.02);
}

TEST_CASE("calibration ends when the robot starts moving, from the still samples before") {
  EkfParams params;  // 400 samples = 2 s wanted; the robot waits only 0.6 s
  EkfFilter f(params);
  Rng rng(6);
  Utime t = kT0;
  const Eigen::Vector3d bias(0.05, -0.03, 0.08);
  for (int i = 0; i < 200 * 2; ++i) {
    t += kImuPeriod;
    ImuSample m = still_sample(t, rng, bias);
    if (i >= 120) m.accel_body.x() += 0.2;  // accelerating from 0.6 s on
    f.on_imu(m);
    if (i % 20 == 19)
      f.on_fix(Fix{t, Eigen::Vector2d(0.8, -0.8) + Eigen::Vector2d(rng.normal(0.004), rng.normal(0.004))});
  }
  CHECK(f.phase() != Phase::Calibrating);
  CHECK_FALSE(f.counters().calibration_fallback);
  CHECK(f.bias().x() == Approx(bias.x()).margin(0.01));
}

TEST_CASE("a gentle start the IMU notices late: the samples before it are the calibration, not the ramp") {
  // still for 1.2 s, then the acceleration rises at 0.1 m/s^3 (a smooth start): the motion test
  // fires only once it stands out of the noise, so the ramp's first samples must not become bias
  EkfParams params;
  params.calibration_samples = 800;
  EkfFilter f(params);
  Rng rng(12);
  Utime t = kT0, next_fix = kT0 + 274000;
  const Eigen::Vector3d bias(0.05, -0.03, 0.08);
  const Eigen::Vector2d p0(0.8, -0.8);
  double x = 0, v = 0;
  for (int i = 0; i < 200 * 5 && f.phase() == Phase::Calibrating; ++i) {
    t += kImuPeriod;
    const double a = i >= 240 ? std::min(0.1, 0.1 * (i - 240) * 0.005) : 0.0;
    v += a * 0.005;
    x += v * 0.005;
    ImuSample m = still_sample(t, rng, bias);
    m.accel_body.x() += a;
    f.on_imu(m);
    if (t >= next_fix) {
      f.on_fix(Fix{t, p0 + Eigen::Vector2d(x + rng.normal(0.003), rng.normal(0.003))});
      next_fix += 274000;
    }
  }
  REQUIRE(f.phase() != Phase::Calibrating);
  CHECK_FALSE(f.counters().calibration_fallback);
  CHECK(f.bias().x() == Approx(bias.x()).margin(0.005));
}

TEST_CASE("re-acquisition: a run of rejected fixes with one offset moves the filter, outliers never do") {
  {
    // 10 minutes of a still robot with 10 % outliers of 5-50 cm: never a re-acquisition
    EkfParams params;
    EkfFilter f(params);
    Rng rng(8);
    Utime t = kT0;
    const Eigen::Vector2d p(0.8, -0.8);
    int outliers = 0;
    for (int i = 0; i < 200 * 600; ++i) {
      t += kImuPeriod;
      f.on_imu(still_sample(t, rng));
      if (i % 55 != 54) continue;
      Eigen::Vector2d z = p + Eigen::Vector2d(rng.normal(0.006), rng.normal(0.006));
      if (i > 200 * 3 && rng.chance(0.1)) {
        const double a = rng.uniform(-M_PI, M_PI), d = rng.uniform(0.05, 0.5);
        z += d * Eigen::Vector2d(std::cos(a), std::sin(a));
        ++outliers;
      }
      f.on_fix(Fix{t, z});
    }
    INFO(outliers << " outliers");
    CHECK(outliers > 150);
    CHECK(f.counters().reacquisitions == 0);
  }
  // the reacquirer: the same 0.3 m offset (with fix noise); an outlier in between does not
  // break the run
  GateParams g;
  Reacquirer kidnap(g);
  const Eigen::Vector2d offset(0.3, -0.1);
  CHECK_FALSE(kidnap.add_rejected(0, offset + Eigen::Vector2d(0.004, -0.003)));
  CHECK_FALSE(kidnap.add_rejected(270000, Eigen::Vector2d(-0.2, 0.25)));
  CHECK_FALSE(kidnap.add_rejected(540000, offset + Eigen::Vector2d(-0.005, 0.002)));
  CHECK(kidnap.add_rejected(810000, offset + Eigen::Vector2d(0.001, 0.006)));
  CHECK((kidnap.offset() - offset).norm() < 0.01);
}

TEST_CASE("a restart while the robot drives: RUNNING only once fixes agree, and then within 2 cm") {
  // the stored calibration is taken up while the robot passes at 0.1 m/s: the filter starts from
  // the first fixes that agree on a line
  Restarted r(EkfParams{}, {0.5, -0.8}, 0.1, 4);
  int running = 0;
  double worst_running = 0;
  for (int i = 0; i < 200 * 6; ++i) {
    r.step(i);
    if (r.f.phase() == Phase::Running) {
      ++running;
      worst_running = std::max(worst_running, r.error());
    }
  }
  std::printf("restart while driving: RUNNING for %.2f of 6 s, worst error while RUNNING %.1f mm\n", running * 0.005,
              1e3 * worst_running);
  CHECK(running > 200 * 4);
  CHECK(worst_running < 0.02);
}

TEST_CASE("restart while driving, an outlier in the first fixes, a stop: RUNNING again within 2 cm") {
  std::vector<double> worst;
  for (uint64_t seed = 1; seed <= 12; ++seed) {
    bool running = false;
    worst.push_back(restart_outlier_stop(seed, &running));
    CHECK(running);
  }
  std::sort(worst.begin(), worst.end());
  std::printf("restart, outlier, stop (12 seeds): worst error while RUNNING after 5 s, median %.1f mm, max %.1f mm\n",
              1e3 * worst[6], 1e3 * worst.back());
  CHECK(worst[6] < 0.015);
  CHECK(worst.back() < 0.025);
}

TEST_CASE("propagate_covariance: the structured F P F' equals the dense product to 1e-12") {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1, 1);
  double worst = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    Eigen::Matrix<double, 7, 7> L;
    for (int i = 0; i < 49; ++i) L(i) = u(rng);
    Eigen::Matrix<double, 7, 7> P = L * L.transpose();  // symmetric positive semi-definite, like a covariance
    const double dt = 0.001 + 0.05 * std::fabs(u(rng)), h = 0.5 * dt * dt;
    Eigen::Matrix<double, 2, 3> g;
    for (int i = 0; i < 6; ++i) g(i) = u(rng);
    if (trial % 3 == 0) g.leftCols<2>().setZero();  // bias not estimated
    if (trial % 5 == 0) g.col(2).setZero();         // yaw error not estimated
    Eigen::Matrix<double, 7, 7> F = Eigen::Matrix<double, 7, 7>::Identity();
    F(0, 2) = F(1, 3) = dt;
    F.block<2, 3>(0, 4) = h * g;
    F.block<2, 3>(2, 4) = dt * g;
    const Eigen::Matrix<double, 7, 7> dense = F * P * F.transpose();
    propagate_covariance(P, dt, h, g);
    worst = std::max(worst, (P - dense).cwiseAbs().maxCoeff() / dense.cwiseAbs().maxCoeff());
  }
  INFO("largest difference, relative to the largest element: " << worst);
  CHECK(worst < 1e-12);
}

TEST_CASE("a start from fixes that rejects fix after fix starts over from the calibration and a new line") {
  EkfParams params;
  const auto [cal, end] = stationary_calibration(params);
  EkfFilter f(params);
  f.preset_calibration(cal);
  Rng rng(9);
  Utime t = end;
  auto step = [&](const Eigen::Vector2d& z) {
    for (int i = 0; i < 54; ++i) f.on_imu(still_sample(t += kImuPeriod, rng));
    return f.on_fix(Fix{t, z});
  };
  // a fix older than the history, and one far ahead of the IMU's time, start nothing
  f.on_imu(still_sample(t += kImuPeriod, rng));
  CHECK(f.on_fix(Fix{t - from_seconds(1.5), {0.7, -0.7}}) == FixVerdict::RejectedLate);
  CHECK(f.counters().rejected_late == 1);
  CHECK(f.on_fix(Fix{t + from_seconds(1.5), {0.9, -0.9}}) == FixVerdict::Calibrating);
  // three on a line start the track (not yet RUNNING)
  for (int k = 0; k < 3; ++k) step({0.8 + 0.001 * k, -0.8});
  REQUIRE(f.has_position());
  CHECK(f.phase() == Phase::Calibrating);
  // then fixes 1 m off in ever other directions: no offset, no line; after 2 * reacquire_after
  // of them in a row the start is given up
  int k = 0;
  for (; k < 10 && f.has_position(); ++k) {
    const double a = 2.4 * k;
    step(Eigen::Vector2d(0.8, -0.8) + 1.0 * Eigen::Vector2d(std::cos(a), std::sin(a)));
  }
  CHECK(k == 2 * params.gate.reacquire_after + 1);
  CHECK_FALSE(f.has_position());
  CHECK(f.bias().x() == Approx(cal.accel_bias.x()).margin(1e-9));  // back to the calibration's
  CHECK(f.bias().y() == Approx(cal.accel_bias.y()).margin(1e-9));
  // a new line, and two more agreeing: RUNNING where the fixes are
  for (int j = 0; j < 5; ++j) step({0.8 + 0.001 * j, -0.8});
  CHECK(f.phase() == Phase::Running);
  CHECK((f.state().head<2>() - Eigen::Vector2d(0.804, -0.8)).norm() < 0.01);
}

TEST_CASE("after a start from fixes, the fixes measured within its latency are applied, not late") {
  // 10 Hz fixes delivered 0.25 s late (a hedgehog's rate): when the third starts the track, the
  // next two were measured before the filter's time; the history begins at the line's stamp
  EkfParams params;
  const auto stored = stationary_calibration(params);
  EkfFilter f(params);
  f.preset_calibration(stored.cal);
  Rng rng(4);
  const Utime t0 = stored.end;
  std::vector<FixVerdict> verdicts;
  for (int i = 1; i <= 200 * 2; ++i) {
    const Utime t = t0 + Utime{i} * kImuPeriod;
    f.on_imu(still_sample(t, rng));
    // the fix measured 0.25 s ago, one every 0.1 s (20 samples)
    if (i >= 50 && i % 20 == 10) {
      const Utime measured = t - 250000;
      verdicts.push_back(f.on_fix(Fix{measured, {0.8 + rng.normal(0.004), -0.8 + rng.normal(0.004)}}));
    }
  }
  REQUIRE(verdicts.size() > 10);
  const auto start = std::find(verdicts.begin(), verdicts.end(), FixVerdict::Initialised);
  REQUIRE(start != verdicts.end());
  CHECK(std::count(start + 1, verdicts.end(), FixVerdict::Accepted) == verdicts.end() - start - 1);
  CHECK(f.counters().rejected_late == 0);
  CHECK(f.phase() == Phase::Running);
  CHECK((f.state().head<2>() - Eigen::Vector2d(0.8, -0.8)).norm() < 0.01);
}

TEST_CASE("the track starter: a line through agreeing fixes, outliers left out, the newest must agree") {
  TrackStartParams tp;
  Rng rng(5);
  const Eigen::Vector2d p0(0.4, -0.6), v(0.15, -0.05);
  auto fix_at = [&](int k) {
    const double t = 0.27 * k;
    return std::make_pair(from_seconds(100 + t),
                          Eigen::Vector2d(p0 + v * t + Eigen::Vector2d(rng.normal(0.005), rng.normal(0.005))));
  };
  // three fixes on the line of a robot driving at 0.16 m/s: a start on the third
  TrackStarter line(tp);
  std::optional<TrackStart> s;
  for (int k = 0; k < 3; ++k) {
    const auto [t, z] = fix_at(k);
    s = line.add(t, z, 0.005);
    if (k < 2) CHECK_FALSE(s);
  }
  REQUIRE(s);
  CHECK(s->members == 3);
  CHECK(s->utime == from_seconds(100 + 0.54));
  CHECK((s->v - v).norm() < 0.04);
  CHECK((s->p - (p0 + v * 0.54)).norm() < 0.01);
  CHECK(s->P.isApprox(s->P.transpose()));
  CHECK(s->P.topLeftCorner<2, 2>()(0, 0) > 0);
  CHECK(s->P(0, 2) > 0);  // the line pivots about its mean stamp, before the newest: a steeper one ends further on
  // an outlier (12 cm off) among them is left out: the start waits for a third agreeing fix
  TrackStarter with_outlier(tp);
  std::optional<TrackStart> o;
  int k = 0;
  for (; k < 6 && !o; ++k) {
    auto [t, z] = fix_at(k);
    if (k == 1) z += Eigen::Vector2d(0.12, 0.02);
    o = with_outlier.add(t, z, 0.005);
  }
  REQUIRE(o);
  CHECK(k == 4);  // fixes 0, 2, 3
  CHECK(o->members == 3);
  CHECK((o->v - v).norm() < 0.04);
  // the newest fix an outlier: no start from the older line of three (it would not describe now);
  // the third good fix arrives last but is older than the outlier
  TrackStarter newest_off(tp);
  for (int j : {0, 2}) {
    const auto [t, z] = fix_at(j);
    CHECK_FALSE(newest_off.add(t, z, 0.005));
  }
  const auto [t3, z3] = fix_at(3);
  CHECK_FALSE(newest_off.add(t3, z3 + Eigen::Vector2d(0, 0.15), 0.005));
  const auto [t1, z1] = fix_at(1);
  CHECK_FALSE(newest_off.add(t1, z1, 0.005));
  const auto [t4, z4] = fix_at(4);
  const auto after = newest_off.add(t4, z4, 0.005);  // a good newest fix: the line of four
  REQUIRE(after);
  CHECK(after->members == 4);
  // faster than any robot (1 m/s between fixes): no line
  TrackStarter fast(tp);
  for (int j = 0; j < 4; ++j)
    CHECK_FALSE(fast.add(from_seconds(0.1 * j), Eigen::Vector2d(0.1 * j * (j % 2 ? 1 : -1), 0), 0.005));
  // out of stamp order, and fixes older than the window drop out
  TrackStarter order(tp);
  CHECK_FALSE(order.add(from_seconds(1.0), Eigen::Vector2d(0.10, 0), 0.004));
  CHECK_FALSE(order.add(from_seconds(1.6), Eigen::Vector2d(0.16, 0), 0.004));
  const auto late = order.add(from_seconds(1.3), Eigen::Vector2d(0.13, 0), 0.004);
  REQUIRE(late);
  CHECK(late->utime == from_seconds(1.6));
  CHECK(late->v.x() == Approx(0.1).margin(0.01));
  TrackStarter window(tp);
  window.add(from_seconds(0), Eigen::Vector2d(0, 0), 0.004);
  window.add(from_seconds(5), Eigen::Vector2d(0, 0), 0.004);
  CHECK(window.size() == 1);
  // a long window at a high rate keeps the newest kMaxFixes only (scattered: no line forms)
  TrackStartParams long_window = tp;
  long_window.window_s = 60;
  TrackStarter many(long_window);
  for (int j = 0; j < 200; ++j)
    many.add(from_seconds(0.0625 * j), Eigen::Vector2d(0.5 * std::cos(2.4 * j), 0.5 * std::sin(2.4 * j)), 0.004);
  CHECK(many.size() == TrackStartParams::kMaxFixes);
}

TEST_CASE("the reacquirer: an offset growing at a steady rate is a velocity error, outliers never form one") {
  GateParams g;
  Rng rng(21);
  // innovations growing at 0.3 m/s (a filter that believes a moving robot still), every 0.29 s
  const Eigen::Vector2d rate(0.24, -0.18), start(0.05, 0.02);
  Reacquirer drift(g);
  bool moved = false;
  int fixes = 0;
  for (; fixes < 6 && !moved; ++fixes) {
    const double t = 0.29 * fixes;
    moved =
        drift.add_rejected(from_seconds(t), start + rate * t + Eigen::Vector2d(rng.normal(0.004), rng.normal(0.004)));
  }
  REQUIRE(moved);
  CHECK(fixes == g.reacquire_after + 1);  // a line takes one fix more than a constant offset
  CHECK((drift.rate() - rate).norm() < 0.03);
  CHECK((drift.offset() - (start + rate * 0.29 * (fixes - 1))).norm() < 0.01);
  CHECK(drift.rate_sigma(0.004) > 0);
  // fixes arrive out of stamp order (a late one after a newer one): still one run
  Reacquirer late(g);
  late.add_rejected(from_seconds(1.0), Eigen::Vector2d(0.300, 0));
  late.add_rejected(from_seconds(1.3), Eigen::Vector2d(0.310, 0));
  CHECK(late.add_rejected(from_seconds(1.1), Eigen::Vector2d(0.325, 0)));
  CHECK(late.newest() == from_seconds(1.3));
  // a constant offset keeps a zero rate (the kidnap: velocity untouched)
  Reacquirer kidnap(g);
  for (int i = 0; i < 3; ++i) kidnap.add_rejected(from_seconds(0.29 * i), Eigen::Vector2d(0.3, -0.1));
  CHECK(kidnap.rate().isZero());
  CHECK(kidnap.rate_sigma(0.004) == 0);
  // decimetre outliers (5-50 cm, any direction), six in a row (where good fixes between them
  // would clear the run): the line hypothesis adds next to no false move to the offset rule's
  auto false_moves = [&](double max_rate) {
    GateParams gp;
    gp.reacquire_max_rate_mps = max_rate;
    Rng r(21);
    int moves = 0;
    for (int run = 0; run < 20000; ++run) {
      Reacquirer re(gp);
      for (int i = 0; i < 6; ++i) {
        const double a = r.uniform(-M_PI, M_PI), d = r.uniform(0.05, 0.5);
        moves += re.add_rejected(from_seconds(0.29 * i), d * Eigen::Vector2d(std::cos(a), std::sin(a)));
      }
    }
    return moves;
  };
  const int offsets_only = false_moves(0.0), with_lines = false_moves(g.reacquire_max_rate_mps);
  INFO("runs of six outliers that moved the filter, of 20000: " << offsets_only << " with offsets only, " << with_lines
                                                                << " with lines too");
  CHECK(with_lines - offsets_only <= 20);
}

TEST_CASE("a stored bias 0.1 m/s^2 off is learned from the fixes while the robot drives, not kept") {
  // the stored calibration says the accelerometer's x bias is 0.1 m/s^2 off: a robot driving a
  // straight line at constant speed looks to the filter as if it accelerated; the fixes pull
  // the bias state back (a re-acquisition, if one comes, takes the position). The line
  // re-acquisition that resets the bias is exercised by the white-only family's starts
  // (seeds 150, 195) and the reacquirer's own test.
  Restarted r(EkfParams{}, {0.5, -0.8}, 0.05, 5, -0.1);
  const EkfFilter& f = r.f;
  double late_worst = 0, mid_worst = 0, bias_error_10s = 0;
  for (int i = 0; i < 200 * 40; ++i) {
    r.step(i);
    if (i > 200 * 20) late_worst = std::max(late_worst, r.error());
    if (i == 200 * 10) bias_error_10s = f.bias().x() - 0.05;
    if (i > 200 * 5 && i <= 200 * 20) mid_worst = std::max(mid_worst, r.error());
  }
  std::printf("bias error at 10 s %.4f, worst error 5-20 s %.1f mm\n", bias_error_10s, 1e3 * mid_worst);
  std::printf(
      "a wrong stored bias (0.1 m/s^2): %d reacquisitions, bias error now %.4f m/s^2, worst error 20-40 s %.1f mm\n",
      f.counters().reacquisitions, f.bias().x() - 0.05, 1e3 * late_worst);
  CHECK(std::abs(f.bias().x() - 0.05) < 0.01);
  CHECK(late_worst < 0.02);
}

TEST_CASE("a standing robot: zero-velocity updates, and the position averages its fixes") {
  auto rmse_of = [](bool zupt, int64_t* updates) {
    EkfParams params;
    params.zupt = zupt;
    Counters c;
    const double rmse = standing_rmse(params, &c);
    *updates = c.still_updates;
    return rmse;
  };
  int64_t with_updates = 0, without_updates = 0;
  const double with = rmse_of(true, &with_updates), without = rmse_of(false, &without_updates);
  std::printf("standing 20 s, fixes 6 mm: EKF RMSE %.2f mm with zero-velocity updates (%lld), %.2f mm without\n",
              1e3 * with, static_cast<long long>(with_updates), 1e3 * without);
  CHECK(without_updates == 0);
  CHECK(with_updates > 200 * 10);  // most samples, once the filter knows its speed well enough
  CHECK(with < 0.6 * without);
}

TEST_CASE("a robot cruising straight at constant speed (a quiet IMU) gets no zero-velocity update") {
  // a start from one fix while the robot drives: at first the filter believes it stands (and
  // may hold it so for a moment); once the fixes have shown the motion, never again
  Restarted r(EkfParams{}, {0.3, -0.8}, 0.08, 4);
  const EkfFilter& f = r.f;
  int64_t updates_at_5s = -1;
  double worst_after_5s = 0;
  for (int i = 0; i < 200 * 12; ++i) {
    r.step(i);
    if (i == 200 * 5) updates_at_5s = f.counters().still_updates;
    if (i > 200 * 5) worst_after_5s = std::max(worst_after_5s, r.error());
  }
  std::printf(
      "cruising at 0.08 m/s: %lld zero-velocity updates in the first 5 s, %lld after; worst error after %.1f mm\n",
      static_cast<long long>(updates_at_5s), static_cast<long long>(f.counters().still_updates - updates_at_5s),
      1e3 * worst_after_5s);
  CHECK(f.counters().still_updates == updates_at_5s);
  CHECK(worst_after_5s < 0.02);
}

TEST_CASE("a gentle start below the stillness test's acceleration ends the stand: the fixes release it") {
  // 20 s standing, then 0.01 m/s^2 (half the stillness threshold) up to 0.1 m/s, then 30 s
  // cruising: the IMU never looks busy, only the fixes show the motion
  auto run = [](const EkfParams& params, Counters* counters) {
    EkfFilter f(params);
    Rng rng(13);
    Utime t = kT0;
    Eigen::Vector2d p(0.4, -0.8);
    double v = 0, worst_late = 0;
    for (int i = 0; i < 200 * 60; ++i) {
      t += kImuPeriod;
      const double a = (i > 200 * 20 && v < 0.1) ? 0.01 : 0.0;
      v += a * 0.005;
      p.x() += v * 0.005;
      ImuSample s = still_sample(t, rng);
      s.accel_body.x() += a;
      f.on_imu(s);
      if (i % 55 == 0) f.on_fix(Fix{t, p + Eigen::Vector2d(rng.normal(0.006), rng.normal(0.006))});
      if (i > 200 * 40) worst_late = std::max(worst_late, (f.state().head<2>() - p).norm());
    }
    *counters = f.counters();
    return worst_late;
  };
  Counters c, held;
  const double worst = run(EkfParams{}, &c);
  EkfParams never_released;
  never_released.zupt_release_nis = 1e9;
  const double worst_held = run(never_released, &held);
  std::printf(
      "gentle start: worst error 40-60 s %.1f mm (%lld stands released), %.1f mm when a stand is never released\n",
      1e3 * worst, static_cast<long long>(c.still_releases), 1e3 * worst_held);
  CHECK(c.still_releases >= 1);
  CHECK(worst < 0.02);
}

namespace {
// Fixes (5 mm noise, 4 Hz) of a robot driving at 0.1 m/s: arcs of radius 0.4 m for 12 s, then
// 8 s straight, again and again. Its direction of travel is `travel_minus_imu` left of the
// IMU's forward axis; a holonomic base's IMU heading turns on its own instead.
struct SlipDrive {
  double travel_minus_imu = 0;
  bool holonomic = false;
  double change_s = 1e9, travel_minus_imu_after = 0;  // from change_s on, the travel is this far off instead
};
void drive(ekf::SideSlipCheck& check, const SlipDrive& d, double from_s, double to_s) {
  Rng rng(7 + static_cast<uint64_t>(from_s));
  const Eigen::Matrix2d R = Eigen::Matrix2d::Identity() * 0.005 * 0.005;
  Eigen::Vector2d p(0, 0), forward_integral(0, 0);
  double psi = 0, yaw_integral = 0;
  const double h = 0.005;  // integration step, s (the IMU's 200 Hz)
  int n = 0;
  for (double t = 0; t < to_s; t += h, ++n) {
    const double w = std::fmod(t, 20.0) < 12.0 ? 0.25 : 0.0;  // rad/s
    p += 0.1 * h * Eigen::Vector2d(std::cos(psi + 0.5 * w * h), std::sin(psi + 0.5 * w * h));
    psi += w * h;
    const double off = t < d.change_s ? d.travel_minus_imu : d.travel_minus_imu_after;
    const double imu_psi = d.holonomic ? 0.7 * std::sin(0.3 * t) : psi - off;
    forward_integral += h * Eigen::Vector2d(std::cos(imu_psi), std::sin(imu_psi));
    yaw_integral += h * (d.holonomic ? 0.21 * std::cos(0.3 * t) : w);
    if (t < from_s || n % 50 != 0) continue;  // a fix every 0.25 s
    const Eigen::Vector2d z = p + Eigen::Vector2d(rng.normal(0.005), rng.normal(0.005));
    check.add(from_seconds(1 + t), z, R, forward_integral, yaw_integral);
  }
}
ekf::SideSlipCheck driven(const SlipDrive& d, double seconds) {
  ekf::SideSlipCheck check({});
  drive(check, d, 0, seconds);
  return check;
}
}  // namespace

TEST_CASE("no-side-slip check: learns the IMU's mounting from the fixes, refuses a robot that slides") {
  const auto straight = driven({}, 60);
  CHECK(straight.verified());
  CHECK(straight.model().slope == Approx(0).margin(0.03));
  CHECK(straight.pairs() > 100);

  // the IMU turned by 0.2 rad on the robot: the travel is 0.2 rad left of its forward axis
  const auto turned = driven({0.2, false}, 60);
  CHECK(turned.verified());
  CHECK(turned.model().slope == Approx(std::tan(0.2)).margin(0.03));

  // turned by 90 degrees: no mounting of |slope| <= 0.5 explains it
  CHECK_FALSE(driven({M_PI / 2, false}, 60).verified());
  // a holonomic base whose heading turns on its own
  CHECK_FALSE(driven({0, true}, 60).verified());

  // verified, then the robot is pushed sideways (its heading turned away from its travel): withdrawn
  const SlipDrive pushed{0, false, 40, 0.6};
  REQUIRE(driven(pushed, 40).verified());
  const auto later = driven(pushed, 60);
  CHECK_FALSE(later.verified());
  CHECK(later.withdrawals() == 1);
}
