#pragma once
// The paper's experiments (Sect. 5) on the simulated cell in simulated time: each runs the real
// service nodes, writes an lcm-logger log and a report folder (metrics.json, CSVs, gnuplot plots
// as PNG and SVG, report.md with tandem's figures beside the paper's). Variants of one
// experiment (gates, latency compensation) are replays of the same recorded sensor data.
// Live (`--live`), each simulated run is instead the same services as processes on the live bus
// under supervisord, in real time, recorded by lcm-logger (the launcher's `live-run`), and the
// recording is evaluated as a simulated one is.
#include <cstdint>
#include <limits>
#include <map>
#include <string>
#include <vector>

namespace tandem {

struct ExperimentOptions {
  std::string name;          // one of experiment_names()
  std::string config;        // the profile (deploy/profiles/sim.yaml)
  std::string out_dir;       // the report folder is out_dir/name; refused if it exists and is not empty
  uint64_t seed = 1;         // 1: the profile's own seeds (the figures the tests check); others shift them
  bool with_images = false;  // keep CAMERA_IMAGE in the logs (~9 MB per simulated second at 640x480)
  bool live = false;         // the runs on the live bus under supervisord, in real time (not bit-deterministic)
  std::string launcher;      // live: the tandem launcher whose `live-run` starts, records and stops a run
};

struct ExperimentOutcome {
  std::string dir;     // the report folder
  std::string report;  // report.md's path
  std::vector<std::string> plots;
  std::vector<std::string> failed_targets;  // targets of the issues that this run misses (empty: all met)
};

const std::vector<std::string>& experiment_names();
// One line per experiment, for --help.
std::string describe_experiments();

// Throws std::runtime_error (unknown name, folder not empty, gnuplot failing) or ConfigError.
ExperimentOutcome run_experiment(const ExperimentOptions& o);

// `tandem report LOG`: the same analysis for any log (live, hardware): what it holds, errors
// and plots when it has GROUND_TRUTH, switching, interaction cycles, EKF against vision.
// Throws NotALogError (not a log) or std::runtime_error.
ExperimentOutcome report_log(const std::string& log, const std::string& out_dir);

// The grasp cycles of a log, from its INTERACTION messages: the last grasp counter, the time held
// in each mode (arm_control::Mode as int; from the first GROUND_TRUTH on when there is one, so a
// live recording's time before sim_world starts is left out), the first STOP's d_rel (NaN: none)
// and the robot's path from GROUND_TRUTH.
struct InteractionCycles {
  int64_t messages = 0;
  int32_t grasps = 0;
  std::map<int, double> mode_s;
  double first_stop_d_rel = std::numeric_limits<double>::quiet_NaN();  // without a STOP
  double robot_path_m = 0;
};
InteractionCycles interaction_cycles(const std::string& log);

// The seed overrides for a run: empty for seed 1, otherwise every simulated sensor's seed shifted.
std::vector<std::string> seed_overrides(uint64_t seed);

}  // namespace tandem
