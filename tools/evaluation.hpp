#pragma once
// Accuracy of every estimate channel in a log against GROUND_TRUTH interpolated at the
// estimate's utime (x-y error, as in the paper).
#include <tandem/time.hpp>

#include <map>
#include <optional>
#include <string>
#include <vector>

namespace tandem {

struct ChannelMetrics {
  std::string channel;
  int64_t count = 0;        // estimates evaluated
  double rate_hz = 0;       // count over the span of their utimes
  double rmse = 0, p50 = 0, p95 = 0, std = 0, max = 0;  // m; std = sqrt(var_x + var_y) of the error
  double max_utime_s = 0;   // s after the first GROUND_TRUTH, where max occurred
  std::map<std::string, int64_t> extra;  // channel-specific counts (fixes accepted, …)
};

struct EvalWindow {
  std::optional<double> from_s, to_s;  // relative to the first GROUND_TRUTH
  std::string csv_dir;                 // if set: <dir>/<channel>.csv with t_s,x,y,gt_x,gt_y,error
};

struct EvalReport {
  bool has_ground_truth = false;  // without it: counts and rates only, errors are NaN
  double duration_s = 0;
  int64_t ground_truth_count = 0;
  std::vector<ChannelMetrics> channels;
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
