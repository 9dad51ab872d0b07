// The backup EKF over a family of drawn scenarios it was not tuned on (tests/ekf_family): paths,
// IMU and ultrasonic errors, outliers, repeats, latency, blackouts, kidnaps. Beside raw inlier
// ultrasonic and a plain reference Kalman filter on the same inputs. The sim profile's ekf
// section configures the filter, as in `tandem replay --nodes ekf`.
#include "family.hpp"

#include "ekf/node.hpp"
#include "test_support.hpp"

#include <tandem/config.hpp>

#include <catch2/catch.hpp>

#include <cstdio>

using namespace tandem;
using namespace tandem::ekf_family;

namespace {

ekf::EkfParams profile_params(const std::vector<std::string>& sets = {}) {
  return ekf::parse_ekf_params(
      Config::load_file(std::string(TANDEM_SOURCE_DIR) + "/deploy/profiles/sim.yaml", sets).section("ekf"));
}

std::vector<ScenarioResult> run_family(const ekf::EkfParams& p, uint64_t first, int count) {
  std::vector<ScenarioResult> out;
  out.reserve(static_cast<size_t>(count));
  for (int i = 0; i < count; ++i) out.push_back(run_scenario(generate(draw_spec(first + static_cast<uint64_t>(i))), p));
  return out;
}

}  // namespace

TEST_CASE("scenario family: the generator's IMU integrates to its own path and its draws cover the ranges") {
  int kinds[3] = {0, 0, 0}, kidnaps = 0, blackouts = 0, short_starts = 0, coloured = 0;
  for (uint64_t seed = 1; seed <= 200; ++seed) {
    const ScenarioSpec s = draw_spec(seed);
    ++kinds[static_cast<int>(s.path)];
    kidnaps += !s.kidnaps.empty();
    blackouts += !s.blackouts.empty();
    short_starts += s.stationary_s < 2.5;
    coloured += s.bias_sigma > 0;
    CHECK(s.speed_mps >= 0.05);
    CHECK(s.speed_mps <= 0.2);
    CHECK(s.outlier_rate <= 0.1);
    CHECK(s.latency_s <= 0.3);
  }
  for (int k : kinds) CHECK(k > 40);
  CHECK(kidnaps > 40);
  CHECK(blackouts > 80);
  CHECK(short_starts > 60);
  CHECK(coloured > 50);
  // a noise-free IMU dead-reckons the truth from a moving start within 5 mm over 10 s
  for (uint64_t seed : {1, 2, 3, 4, 5, 6}) {
    ScenarioSpec s = draw_spec(seed);
    s.accel_noise = s.accel_bias_walk = s.tilt_rad = s.yaw_noise = s.yaw_drift = 0;
    s.kidnaps.clear();
    const Scenario sc = generate(s);
    size_t i0 = 0;
    while (to_seconds(sc.imu[i0].utime - sc.start) < s.stationary_s + 1) ++i0;
    Eigen::Vector2d p = sc.truth[i0].p, v = sc.truth[i0].v;
    double worst = 0;
    for (size_t i = i0 + 1; i < sc.imu.size() && to_seconds(sc.imu[i].utime - sc.imu[i0].utime) < 10; ++i) {
      const double dt = to_seconds(sc.imu[i].utime - sc.imu[i - 1].utime);
      const Eigen::Vector3d a =
          *sc.imu[i].orientation * (sc.imu[i].accel_body - s.accel_bias) - Eigen::Vector3d(0, 0, 9.80665);
      p += v * dt + 0.5 * dt * dt * a.head<2>();
      v += dt * a.head<2>();
      worst = std::max(worst, (p - sc.truth[i].p).norm());
    }
    INFO(s.describe());
    CHECK(worst < 0.005);
  }
}

TEST_CASE("scenario family: 200 drawn scenarios, EKF beside raw ultrasonic and the reference Kalman filter") {
  const auto results = run_family(profile_params(), 1, 200);
  const FamilySummary s = summarise(results);
  std::printf("EKF over the scenario family (seeds 1-200):\n%s", s.table().c_str());
  int kidnaps_within_2cm = 0, kidnaps = 0;
  for (const auto& r : results)
    if (!r.spec.kidnaps.empty()) {
      ++kidnaps;
      kidnaps_within_2cm += r.kidnap_error_after_2s < 0.02;
    }
  std::printf("kidnaps back within 2 cm from 2 s on: %d of %d\n", kidnaps_within_2cm, kidnaps);
  // a start from fixes alone waits for three on a line and two more that agree (0.956 when written:
  // a robot that drives off after 0.85 s, accelerating, gives no line for a while)
  CHECK(s.coverage_min >= 0.95);
  CHECK(s.ratio_raw_median <= 0.70);
  CHECK(s.ratio_raw_worst_decile <= 0.90);  // 0.864 with the no-side-slip constraint, 0.920 without
  CHECK(s.ratio_ref_median <= 0.95);
  CHECK(s.big_outliers > 1000);
  CHECK(s.big_outliers_rejected == s.big_outliers);
  CHECK(s.acceptance_median >= 0.98);
  CHECK(s.acceptance_worst_decile >= 0.95);
  CHECK(s.kidnap_error_worst < 0.02);  // 17.6 mm (22.4 mm while a kidnap suspended the no-side-slip constraint)
  CHECK(s.nis_in_bounds >= 0.9);
  // NEES is held back by the errors no filter can see in position fixes (per-beacon bias, a
  // drifting speed of sound, a coloured bias): see the white-only case below
  CHECK(s.nees_in_bounds >= 0.7);
}

TEST_CASE("scenario family without the errors no filter can see: the filter's covariance describes its error") {
  // the same 200 scenarios without per-beacon bias, scale drift and coloured bias: white range
  // noise, outliers, repeats, latency, blackouts, kidnaps stay
  std::vector<ScenarioResult> results;
  for (uint64_t seed = 1; seed <= 200; ++seed) {
    results.push_back(run_scenario(generate(draw_spec(seed).without_invisible_errors()), profile_params()));
  }
  const FamilySummary s = summarise(results);
  std::printf("EKF over the white-only scenario family (seeds 1-200):\n%s", s.table().c_str());
  // samples far enough apart for the chi^2 bounds of their mean
  CHECK(std::abs(s.nees_autocorrelation) < 0.1);
  // The dangerous side is a covariance smaller than the error (the gate then turns good fixes
  // away): at most 5 % above the bounds. Below them is a filter better than it says: the
  // no-side-slip constraint takes out more of the velocity error than the room it leaves
  // (5 mm/s plus the mounting fit's uncertainty) admits: 16 of 200 below, 4 above (9 and 6 without
  // it), 90 % within (92 % without).
  int above = 0;
  for (const auto& r : results) above += r.nees > r.nees_bounds.hi;
  std::printf("white-only: NEES above its bounds in %d of %zu scenarios\n", above, results.size());
  CHECK(above <= 0.05 * static_cast<double>(results.size()));
  CHECK(s.nees_in_bounds >= 0.88);
  CHECK(s.nis_in_bounds >= 0.9);
  CHECK(s.big_outliers_rejected == s.big_outliers);
  // every scenario has output: a start whose only still fixes were outliers, with the robot
  // driving off before the filter knew where it was (seeds 150, 195), re-acquires the moving
  // robot, velocity and all
  CHECK(s.coverage_min >= 0.8);
}

TEST_CASE("scenario family: the paper gate and no latency compensation on the same 60 scenarios") {
  const auto base = summarise(run_family(profile_params(), 1, 60));
  const auto paper = summarise(run_family(profile_params({"ekf.gate.kind=paper"}), 1, 60));
  const auto no_lat = summarise(run_family(profile_params({"ekf.latency_compensation=false"}), 1, 60));
  std::printf(
      "family, 60 scenarios, median EKF/raw: Mahalanobis gate %.3f, paper gate %.3f, latency compensation "
      "off %.3f; outliers >= 0.1 m rejected %d/%d, %d/%d, %d/%d\n",
      base.ratio_raw_median, paper.ratio_raw_median, no_lat.ratio_raw_median, base.big_outliers_rejected,
      base.big_outliers, paper.big_outliers_rejected, paper.big_outliers, no_lat.big_outliers_rejected,
      no_lat.big_outliers);
  CHECK(base.ratio_raw_median < no_lat.ratio_raw_median);
  CHECK(base.ratio_raw_median <= paper.ratio_raw_median + 0.02);
}

TEST_CASE("scenario family: the kind of independent scenario issue 8 describes, 20 noise draws") {
  // a faster figure-eight (0.12 m/s), a slowly varying (coloured) fix bias, 3 % decimetre
  // outliers, 5 % repeated fixes with fresh stamps, 120-180 ms latency, a 5 s blackout and a
  // 0.3 m kidnap; each draw its own IMU, noise and kidnap direction
  std::vector<ScenarioResult> results;
  double ref_ratio_sum = 0, worst_kidnap = 0;
  for (uint64_t k = 1; k <= 20; ++k) {
    ScenarioSpec s = draw_spec(1000 + k);
    s.path = PathKind::FigureEight;
    s.speed_mps = 0.12;
    s.size_m = 0.25;
    s.stationary_s = 4;
    s.stops.clear();
    s.bias_sigma = 0.004;
    s.bias_tau_s = 30;
    s.range_noise = 0.008;
    s.fix_rate_hz = 4;
    s.outlier_rate = 0.03;
    s.outlier_min_m = 0.1;
    s.outlier_max_m = 0.3;
    s.stale_rate = 0.05;
    s.stale_fresh_share = 1.0;
    s.latency_s = 0.15;
    s.latency_jitter_s = 0.03;
    s.blackouts = {{20, 5}};
    const double a = static_cast<double>(k);
    s.kidnaps = {{40, 0.3 * Eigen::Vector2d(std::cos(a), std::sin(a))}};
    results.push_back(run_scenario(generate(s), profile_params()));
    ref_ratio_sum += results.back().ekf_rmse / results.back().ref_rmse;
    worst_kidnap = std::max(worst_kidnap, results.back().kidnap_error_after_2s);
  }
  const FamilySummary s = summarise(results);
  std::printf("issue 8's kind of scenario, 20 draws:\n%sEKF / reference KF mean %.3f\n", s.table().c_str(),
              ref_ratio_sum / 20);
  CHECK(ref_ratio_sum / 20 <= 0.85);
  CHECK(s.ratio_raw_median <= 0.85);
  CHECK(s.big_outliers_rejected == s.big_outliers);
  CHECK(s.acceptance_worst_decile >= 0.98);
  CHECK(worst_kidnap < 0.025);  // 19.9 mm when written, 20.6 mm since a kidnap keeps the no-side-slip constraint
  CHECK(s.nis_in_bounds >= 0.9);
}

TEST_CASE("scenario family: a restart mid-run (stored calibration, the robot driving) over 60 scenarios") {
  // as a crashed service's restart: the new filter takes up the stored calibration and starts from
  // the fixes of a robot driving at up to 0.2 m/s, with the family's latency, outliers and repeats
  const ekf::EkfParams p = profile_params();
  std::vector<RestartResult> restarts;
  for (uint64_t seed = 1; seed <= 60; ++seed) {
    const Scenario sc = generate(draw_spec(seed));
    restarts.push_back(run_restart(sc, p, restart_time(sc.spec)));
  }
  const RestartSummary s = summarise(restarts);
  std::printf("family, 60 restarts mid-run:\n%s", s.table().c_str());
  CHECK(s.restarts >= 55);
  CHECK(s.never_running == 0);
  CHECK(s.fell_back == 0);  // no start given up after it was RUNNING
  CHECK(s.to_running_median < 2.0);
  CHECK(s.worst_median < 0.02);
  CHECK(s.worst_max < 0.06);
}

TEST_CASE(
    "scenario family: the no-side-slip constraint is learned from the fixes, with the IMU mounted turned or not") {
  // on in the sim profile; it must help a differential-drive robot whatever the IMU's mounting,
  // and never be applied to a robot whose IMU's forward axis is not its direction of travel (an
  // IMU turned by 90 degrees: the fit's slope is out of range). Both set here, whatever the profile.
  const auto on = profile_params({"ekf.no_side_slip.enabled=true"});
  const auto off = [] { return profile_params({"ekf.no_side_slip.enabled=false"}); };
  auto with_mount = [&](const ekf::EkfParams& p, double mount_yaw, int* verified) {
    std::vector<ScenarioResult> out;
    for (uint64_t seed = 1; seed <= 30; ++seed) {
      ScenarioSpec spec = draw_spec(seed);
      spec.mount_yaw = mount_yaw;
      out.push_back(run_scenario(generate(spec), p));
      if (verified && out.back().side_slip_verified) ++*verified;
    }
    return summarise(out);
  };
  const auto without = with_mount(off(), 0, nullptr);
  int v0 = 0, v03 = 0, v90 = 0;
  const auto straight = with_mount(on, 0, &v0);
  const auto turned = with_mount(on, 0.3, &v03);
  const auto sideways = with_mount(on, M_PI / 2, &v90);
  const auto sideways_off = with_mount(off(), M_PI / 2, nullptr);
  std::printf(
      "no side slip, 30 scenarios, median EKF/raw: off %.3f; on, IMU mounted straight %.3f (verified in %d), turned "
      "0.3 rad %.3f (%d), turned 90 deg %.3f (%d; off %.3f)\n",
      without.ratio_raw_median, straight.ratio_raw_median, v0, turned.ratio_raw_median, v03, sideways.ratio_raw_median,
      v90, sideways_off.ratio_raw_median);
  CHECK(v0 >= 20);
  CHECK(v03 >= 20);
  CHECK(v90 == 0);
  CHECK(straight.ratio_raw_median < without.ratio_raw_median);
  CHECK(turned.ratio_raw_median < without.ratio_raw_median);
  CHECK(sideways.ratio_raw_median == Approx(sideways_off.ratio_raw_median).margin(1e-12));  // never applied
}

TEST_CASE("scenario family: an IMU knocked askew mid-run costs the no-side-slip constraint nothing lasting") {
  // verified while the IMU sat straight, then turned by 0.4 or 0.15 rad halfway (the robot now
  // moves that far off the IMU's axis). The unconstrained filter run beside it must notice the
  // constrained estimate leaving it and take over: the result is then that of a filter that never
  // used the constraint. Without that guard 0.4 rad was 8.5x raw ultrasonic here, with the check
  // alone 1.08x off; a guard that skipped its test while the two covariances were not nested
  // doubled one scenario's error at 0.15 rad (seed 125 of the family: 8.6 -> 18.5 mm), and one
  // that tested against the unconstrained covariance there withdrew the constraint falsely.
  auto run = [](const ekf::EkfParams& p, double yaw, int* not_applied) {
    std::vector<ScenarioResult> out;
    for (uint64_t seed = 1; seed <= 30; ++seed) {
      ScenarioSpec spec = draw_spec(seed);
      spec.remount_s = 0.5 * spec.duration_s;
      spec.remount_yaw = yaw;
      out.push_back(run_scenario(generate(spec), p));
      if (not_applied && !out.back().side_slip_verified) ++*not_applied;
    }
    return out;
  };
  for (const double yaw : {0.4, 0.15}) {
    int not_applied = 0;
    const auto on_runs = run(profile_params({"ekf.no_side_slip.enabled=true"}), yaw, &not_applied);
    const auto off_runs = run(profile_params({"ekf.no_side_slip.enabled=false"}), yaw, nullptr);
    const auto on = summarise(on_runs), off = summarise(off_runs);
    double worst = 0;  // the worst scenario, EKF RMSE with the constraint over without
    for (size_t i = 0; i < on_runs.size(); ++i) worst = std::max(worst, on_runs[i].ekf_rmse / off_runs[i].ekf_rmse);
    std::printf(
        "IMU turned %.2f rad halfway, 30 scenarios: not applied at the end in %d; median EKF/raw %.3f (off %.3f), "
        "worst decile %.3f (off %.3f), worst scenario %.2fx off\n",
        yaw, not_applied, on.ratio_raw_median, off.ratio_raw_median, on.ratio_raw_worst_decile,
        off.ratio_raw_worst_decile, worst);
    INFO("knocked " << yaw << " rad");
    // a knock this large is withdrawn for good; a small one the check and the guard tell from
    // noise only slowly, which costs some (0.15 rad: 1.04x off at the median here, 1.00x over
    // the family's 200)
    if (yaw > 0.3) CHECK(not_applied >= 25);
    CHECK(on.ratio_raw_median <= (yaw > 0.3 ? 1.03 : 1.05) * off.ratio_raw_median);
    CHECK(on.ratio_raw_worst_decile <= 1.03 * off.ratio_raw_worst_decile);
    CHECK(worst <= 1.3);  // 1.17x and 1.21x; a guard blind while not nested: 1.58x and 1.88x
  }
}
