// tandem_ekf_family: the EKF over a drawn family of scenarios, beside raw ultrasonic and the
// reference Kalman filter; or one scenario written as an lcm-logger log for `tandem replay`.
#include "family.hpp"

#include "ekf/node.hpp"

#include <tandem/channels.hpp>
#include <tandem/config.hpp>
#include <tandem/frames.hpp>
#include <tandem/imu_t.hpp>
#include <tandem/log_io.hpp>
#include <tandem/pose_t.hpp>
#include <tandem/position_fix_t.hpp>

#include <tandem/cli.hpp>

#include <CLI/CLI.hpp>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>

using namespace tandem;
using namespace tandem::ekf_family;

namespace {

template <class M>
std::vector<uint8_t> encode(const M& m) {
  std::vector<uint8_t> b(static_cast<size_t>(m.getEncodedSize()));
  m.encode(b.data(), 0, static_cast<int>(b.size()));
  return b;
}

// IMU, ULTRASONIC (stamped at delivery) and GROUND_TRUTH, in delivery order
void write_log(const Scenario& sc, const std::string& path) {
  LogWriter w(path);
  size_t fi = 0;
  int32_t fix_seq = 0;
  for (size_t i = 0; i < sc.imu.size(); ++i) {
    const ekf::ImuSample& s = sc.imu[i];
    for (; fi < sc.fixes.size() && sc.fixes[fi].deliver <= s.utime; ++fi) {
      const DeliveredFix& d = sc.fixes[fi];
      position_fix_t f{};
      f.utime = d.fix.utime;
      f.receive_utime = d.deliver;
      f.position[0] = d.fix.z.x();
      f.position[1] = d.fix.z.y();
      f.position[2] = 0.19;
      f.address = 9;
      f.seq = fix_seq++;
      w.write(channel::kUltrasonic, encode(f), d.deliver);
    }
    pose_t gt{};
    gt.utime = s.utime;
    gt.position[0] = sc.truth[i].p.x();
    gt.position[1] = sc.truth[i].p.y();
    gt.orientation[0] = 1;
    gt.velocity[0] = sc.truth[i].v.x();
    gt.velocity[1] = sc.truth[i].v.y();
    w.write(channel::kGroundTruth, encode(gt), s.utime);
    imu_t m{};
    m.utime = s.utime;
    to_array(s.accel_body, m.linear_accel);
    to_array(s.gyro_body, m.angular_velocity);
    m.has_orientation = s.orientation.has_value();
    const Eigen::Quaterniond q = s.orientation.value_or(Eigen::Quaterniond::Identity());
    m.orientation[0] = q.w();
    m.orientation[1] = q.x();
    m.orientation[2] = q.y();
    m.orientation[3] = q.z();
    m.seq = static_cast<int32_t>(i);
    w.write(channel::kImu, encode(m), s.utime);
  }
}

}  // namespace

// NOLINTNEXTLINE(bugprone-exception-escape): only CLI11's option set-up is outside the try, and it
// throws on a programming error (a duplicate option), not on input
int main(int argc, char** argv) {
  CLI::App app{
      "The backup EKF over a drawn family of scenarios (paths, IMU and ultrasonic errors, outliers, "
      "repeats, latency, blackouts, kidnaps), beside raw ultrasonic and a reference Kalman filter"};
  uint64_t first = 1;
  int count = 200;
  std::string config = std::string(TANDEM_SOURCE_DIR) + "/deploy/profiles/sim.yaml", csv_path, log_path;
  std::vector<std::string> sets;
  bool verbose = false, white_only = false, ideal_imu = false;
  double lever_m = 0, mount_yaw = 0, remount_yaw = 0;
  NeesOptions nees_options;
  app.add_option("--first-seed", first, "seed of the first scenario")->capture_default_str();
  app.add_option("--count", count, "number of scenarios (seeds first-seed, first-seed+1, ...)")
      ->check(tandem::cli::positive_number())
      ->capture_default_str();
  app.add_option("--config", config, "profile whose ekf section configures the filter")
      ->check(CLI::ExistingFile)
      ->capture_default_str();
  app.add_option("--set", sets, "override, e.g. --set ekf.gate.kind=paper");
  app.add_option("--csv", csv_path, "write one line per scenario here (never over an existing file)");
  app.add_option("--write-log", log_path,
                 "write the scenario --first-seed as an lcm-logger log (IMU, ULTRASONIC, GROUND_TRUTH) and stop");
  app.add_flag("-v,--verbose", verbose, "print each scenario's figures");
  app.add_flag("--white-only", white_only,
               "drop the ultrasonic errors no filter can see (per-beacon bias, scale drift, coloured bias): what is "
               "left is white range noise, outliers, repeats and latency");
  app.add_flag("--ideal-imu", ideal_imu, "an IMU without noise, bias drift, tilt or yaw error (a diagnostic)");
  app.add_flag("--oracle-colour-bias", nees_options.oracle_colour_bias,
               "NEES against the filter's covariance plus each scenario's drawn coloured-bias variance: what knowing "
               "the size of the bias no fix shows would give (a diagnostic of the check, not of the filter)");
  app.add_option("--lever", lever_m,
                 "m: the IMU and the hedgehog this far ahead of the wheels' axis in every scenario (they slide "
                 "sideways in turns)")
      ->check(CLI::Range(-1.0, 1.0));
  app.add_option("--mount-yaw", mount_yaw,
                 "rad: the IMU's x axis turned this far from the robot's forward direction in every scenario")
      ->check(CLI::Range(-M_PI, M_PI));
  app.add_option("--remount-yaw", remount_yaw,
                 "rad: halfway through every scenario the IMU is knocked this far askew on the robot")
      ->check(CLI::Range(-M_PI, M_PI));
  tandem::cli::parse(app, argc, argv);

  try {
    if (!log_path.empty()) {
      if (std::filesystem::exists(log_path)) throw std::runtime_error(log_path + " exists: not overwritten");
      const Scenario sc = generate(draw_spec(first));
      write_log(sc, log_path);
      std::cout << sc.spec.describe() << "\nwrote " << log_path << " (" << sc.imu.size() << " IMU, " << sc.fixes.size()
                << " fixes)\n";
      return 0;
    }
    if (!csv_path.empty() && std::filesystem::exists(csv_path))
      throw std::runtime_error(csv_path + " exists: not overwritten");
    const Config root = Config::load_file(config, sets);
    const ekf::EkfParams params = ekf::parse_ekf_params(root.section("ekf"));
    std::vector<ScenarioResult> results;
    std::vector<RestartResult> restarts;
    for (int i = 0; i < count; ++i) {
      const uint64_t seed = first + static_cast<uint64_t>(i);
      ScenarioSpec spec = draw_spec(seed);
      if (white_only) spec = spec.without_invisible_errors();
      spec.lever_m = lever_m;
      spec.mount_yaw = mount_yaw;
      if (remount_yaw != 0) {
        spec.remount_s = 0.5 * spec.duration_s;
        spec.remount_yaw = mount_yaw + remount_yaw;
      }
      if (ideal_imu) {
        spec.accel_noise = spec.accel_bias_walk = spec.tilt_rad = spec.yaw_noise = spec.yaw_drift = 0;
        spec.gyro_noise = 0;
      }
      const Scenario sc = generate(spec);
      results.push_back(run_scenario(sc, params, {}, nees_options));
      restarts.push_back(run_restart(sc, params, restart_time(spec)));
      const ScenarioResult& r = results.back();
      if (verbose)
        std::printf(
            "%4llu %-13s ekf %5.2f raw %5.2f ref %5.2f mm  acc %5.1f %%  out %d/%d  kid %5.1f mm  "
            "nees %5.2f [%4.2f %4.2f] nis %5.2f [%4.2f %4.2f] cov %.3f\n",
            static_cast<unsigned long long>(seed), path_name(r.spec.path), 1e3 * r.ekf_rmse, 1e3 * r.raw_rmse,
            1e3 * r.ref_rmse, 100 * r.good_acceptance(), r.big_outliers_rejected, r.big_outliers,
            1e3 * r.kidnap_error_after_2s, r.nees, r.nees_bounds.lo, r.nees_bounds.hi, r.nis, r.nis_bounds.lo,
            r.nis_bounds.hi, r.coverage);
    }
    std::cout << summarise(results).table() << summarise(restarts).table();
    if (!csv_path.empty()) {
      std::ofstream(csv_path) << csv(results);
      std::cout << "wrote " << csv_path << "\n";
    }
  } catch (const std::exception& e) {
    std::cerr << "tandem_ekf_family: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
