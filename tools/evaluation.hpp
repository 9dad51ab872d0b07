#pragma once
// Accuracy of every estimate channel in a log against GROUND_TRUTH interpolated at the
// estimate's utime (x-y error, as in the paper).
#include <tandem/time.hpp>

#include <array>
#include <cmath>
#include <map>
#include <tandem/log_io.hpp>

#include <optional>
#include <string>
#include <vector>

namespace tandem {

struct ChannelMetrics {
  std::string channel;
  int64_t count = 0;                                    // estimates evaluated
  double rate_hz = 0;                                   // count over the span of their utimes
  double rmse = 0, p50 = 0, p95 = 0, std = 0, max = 0;  // m; std = sqrt(var_x + var_y) of the error
  double max_utime_s = 0;                               // s after the first GROUND_TRUTH, where max occurred
  std::map<std::string, int64_t> extra;                 // channel-specific counts (fixes accepted, …)
};

struct EvalWindow {
  std::optional<double> from_s, to_s;  // relative to the first GROUND_TRUTH
  // if set: <dir>/<channel>.csv with t_s,x,y,gt_x,gt_y,error; ROBOT_POSITION.csv adds source
  // (0 NONE: x, y and error nan; 1 VISION; 2 EKF); NAIVE_SWITCH.csv is the naive switch below
  std::string csv_dir;
};

// The largest step of a switched series and where it happened. A step between consecutive
// samples k-1, k is |(p_k - p_k-1) - (gt(t_k) - gt(t_k-1))|: the jump beyond the robot's own
// motion (without ground truth: |p_k - p_k-1|). Pairs with a NONE sample have no step.
struct SwitchStep {
  double step_m = std::nan("");  // NaN: no pair qualified
  double at_s = std::nan("");    // s after the first GROUND_TRUTH, of sample k
};

struct SwitchEvent {
  double at_s = 0;       // time of the first sample with the new source
  int from = 0, to = 0;  // robot_position_t sources
  double step_m = 0;     // step over the switching pair (NaN if one side is NONE)
  SwitchStep after;      // largest step of the pairs ending in [at_s, at_s + 0.5 s]: a blend spreads it
};

// One series of positions tagged with their source, as ROBOT_POSITION is.
struct SwitchSeriesMetrics {
  int64_t count = 0;  // samples in the window
  struct Source {
    double time_s = 0, share = 0;  // held time: each sample's source until the next sample
    int64_t count = 0;
    double rmse = std::nan("");  // m, x-y against ground truth (NaN for NONE or without it)
  };
  std::array<Source, 3> sources;  // by robot_position_t source: NONE, VISION, EKF
  double rmse = std::nan("");     // m, over every sample that is not NONE
  int64_t switches = 0;           // source changes between consecutive samples
  std::vector<SwitchEvent> events;
  SwitchStep at_switch;     // largest step over a switching pair
  SwitchStep after_switch;  // largest step within 0.5 s after a switch
  SwitchStep anywhere;      // largest step over any pair, also inside a source
};

// Present when the log has ROBOT_POSITION.
struct SwitchingMetrics {
  SwitchSeriesMetrics robot_position;
  int64_t switches_reported = 0;  // the switcher's own counter over the window (last - first `switches`)
  // The paper's switch rebuilt at every RUNNING EKF_STATE: the newest MARKER_DETECTION so far
  // in log order if detected and at most 0.15 s from it (held between images), else the EKF.
  std::optional<SwitchSeriesMetrics> naive;  // absent without a RUNNING EKF_STATE
};

struct EvalReport {
  bool has_ground_truth = false;  // without it: counts and rates only, errors are NaN
  double duration_s = 0;
  int64_t ground_truth_count = 0;
  std::vector<ChannelMetrics> channels;
  std::optional<SwitchingMetrics> switching;
  LogReadStats read;  // damage the log reader skipped
  const ChannelMetrics* find(const std::string& channel) const;
};

// Throws std::runtime_error if the log cannot be read. A log without GROUND_TRUTH (a real
// run) still gives every channel's count and rate.
EvalReport evaluate_log(const std::string& path, const EvalWindow& window = {});
std::string to_table(const EvalReport& r);
std::string to_json(const EvalReport& r);

// Error summaries of a list of x-y errors (m).
ChannelMetrics summarise(const std::string& channel, const std::vector<double>& ex, const std::vector<double>& ey,
                         const std::vector<Utime>& t);

}  // namespace tandem
