#pragma once
// `tandem regress`: the regression net over logs/. Each LOG.lcm has LOG.expected beside it:
// comment lines (the header, kept as written), `# replay: NODES` (the nodes replayed over the
// log), optional `# set: section.key=value` lines (overrides of that replay), and one line per
// metric: `CHANNEL.metric expected tolerance`. The log is replayed through the current services
// (replay_log), the output evaluated (evaluate_log, interaction_cycles) and every metric compared.
#include <map>
#include <string>
#include <vector>

namespace tandem {

struct ExpectedMetric {
  std::string key;             // CHANNEL.metric
  double expected = 0;         // NaN: the metric must be absent or NaN
  double tolerance = 0;        // |got - expected| <= tolerance
  std::string tolerance_text;  // as written, so --update keeps it exactly
};

struct ExpectedFile {
  std::string path;
  std::vector<std::string> lines;  // every line as read; metric lines are rewritten by --update
  std::vector<int> metric_line;    // metrics[k] is lines[metric_line[k]]
  std::vector<ExpectedMetric> metrics;
  std::string nodes;                   // from `# replay: NODES`
  std::vector<std::string> overrides;  // from `# set: k=v` lines
};

// Throws std::runtime_error naming the file and line (unreadable, a malformed metric line, no
// `# replay:` line, no metric).
ExpectedFile read_expected(const std::string& path);

// Every figure regress can check, by key, from a log that holds the nodes' outputs: for each
// evaluated channel CHANNEL.{count,rate_hz,rmse,p50,p95,std,max} and its counters
// (CHANNEL.fixes_accepted, …); with ROBOT_POSITION ROBOT_POSITION.{switches, step_at_switch,
// step_after_switch, vision_share, ekf_share, none_share, vision_rmse, ekf_rmse} and the same for
// NAIVE_SWITCH; with INTERACTION INTERACTION.{count, grasps, first_stop_d_rel, <mode>_s} (mode
// approach, stop, withdraw, feed, failsafe, out_of_scope). Errors are NaN without GROUND_TRUTH.
std::map<std::string, double> regression_metrics(const std::string& log);

struct MetricCheck {
  ExpectedMetric metric;
  double got = 0;
  bool present = false;  // the replay gave this metric at all (a misspelt key is not)
  bool ok = false;
};

struct LogCheck {
  std::string log, expected_path;
  std::string nodes;
  double replay_s = 0;  // wall time of replay and evaluation
  std::vector<MetricCheck> checks;
  int failed() const;
};

// Replays `log` as its .expected says (plus `extra_overrides`, applied last) with `config` and
// compares. Throws ConfigError (a bad override) or std::runtime_error (unreadable log or
// .expected).
LogCheck check_log(const std::string& log, const std::string& config, const std::vector<std::string>& extra_overrides);

// The .expected file with every metric's value replaced by what `check` got (tolerances, header
// and comments as they were). Returns the number of values that changed. Throws (and writes
// nothing) if a metric of the file is not among what the replay gave.
int update_expected(const LogCheck& check);

// The table of one log's checks: metric, expected, got, tolerance, ok/FAIL.
std::string to_table(const LogCheck& check);

// How a value is written into .expected (6 significant digits; integers as integers).
std::string format_metric(double v);

}  // namespace tandem
