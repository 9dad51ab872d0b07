#include "evaluation.hpp"

#include <tandem/channels.hpp>
#include <tandem/ekf_state_t.hpp>
#include <tandem/log_io.hpp>
#include <tandem/marker_detection_t.hpp>
#include <tandem/pose_t.hpp>
#include <tandem/position_fix_t.hpp>
#include <tandem/robot_position_t.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace tandem {
namespace {

struct Truth {
  Utime t;
  double x, y;
};

struct Series {
  std::vector<Utime> t;
  std::vector<double> x, y;
  std::map<std::string, int64_t> extra;
};

template <class T>
bool decode(const LogEvent& e, T& m) {
  return m.decode(e.data.data(), 0, static_cast<int>(e.data.size())) == static_cast<int>(e.data.size());
}

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const double pos = q * (v.size() - 1);
  const size_t i = static_cast<size_t>(pos);
  const double f = pos - i;
  return i + 1 < v.size() ? v[i] * (1 - f) + v[i + 1] * f : v[i];
}

}  // namespace

const ChannelMetrics* EvalReport::find(const std::string& channel) const {
  for (const auto& c : channels)
    if (c.channel == channel) return &c;
  return nullptr;
}

ChannelMetrics summarise(const std::string& channel, const std::vector<double>& ex, const std::vector<double>& ey,
                         const std::vector<Utime>& t) {
  ChannelMetrics m;
  m.channel = channel;
  m.count = static_cast<int64_t>(ex.size());
  if (ex.empty()) return m;
  const double span0 = to_seconds(t.back() - t.front());
  if (std::isnan(ex.front())) {  // no ground truth
    m.rmse = m.p50 = m.p95 = m.std = m.max = std::nan("");
    m.rate_hz = span0 > 0 ? (static_cast<double>(ex.size()) - 1) / span0 : 0;
    return m;
  }
  std::vector<double> e(ex.size());
  double s2 = 0, mx = 0, my = 0;
  size_t imax = 0;
  for (size_t i = 0; i < ex.size(); ++i) {
    e[i] = std::hypot(ex[i], ey[i]);
    s2 += e[i] * e[i];
    mx += ex[i];
    my += ey[i];
    if (e[i] > e[imax]) imax = i;
  }
  const double n = static_cast<double>(ex.size());
  mx /= n;
  my /= n;
  double var = 0;
  for (size_t i = 0; i < ex.size(); ++i) var += (ex[i] - mx) * (ex[i] - mx) + (ey[i] - my) * (ey[i] - my);
  m.rmse = std::sqrt(s2 / n);
  m.p50 = quantile(e, 0.5);
  m.p95 = quantile(e, 0.95);
  m.std = std::sqrt(var / n);
  m.max = e[imax];
  m.max_utime_s = to_seconds(t[imax]);
  const double span = to_seconds(t.back() - t.front());
  m.rate_hz = span > 0 ? (n - 1) / span : 0;
  return m;
}

EvalReport evaluate_log(const std::string& path, const EvalWindow& window) {
  std::vector<Truth> truth;
  std::map<std::string, Series> series;
  auto add = [&](const std::string& ch, Utime t, double x, double y) {
    Series& s = series[ch];
    s.t.push_back(t);
    s.x.push_back(x);
    s.y.push_back(y);
  };
  std::map<std::string, int64_t> ekf_last;
  int64_t imu_messages = 0;
  read_log(path, [&](const LogEvent& e) {
    if (e.channel == channel::kGroundTruth) {
      pose_t m{};
      if (decode(e, m)) truth.push_back({m.utime, m.position[0], m.position[1]});
    } else if (e.channel == channel::kImu) {
      ++imu_messages;  // EKF_STATE should match it one for one
    } else if (e.channel == channel::kEkfState) {
      ekf_state_t m{};
      if (!decode(e, m)) return;
      series[e.channel].extra["ekf_messages"] += 1;
      series[e.channel].extra["calibrating_outputs"] += m.status == ekf_state_t::CALIBRATING;
      series[e.channel].extra["dead_reckoning_outputs"] += m.status == ekf_state_t::DEAD_RECKONING;
      ekf_last = {{"fixes_accepted", m.fixes_accepted},
                  {"fixes_rejected_outlier", m.fixes_rejected_outlier},
                  {"fixes_rejected_stale", m.fixes_rejected_stale},
                  {"fixes_rejected_late", m.fixes_rejected_late},
                  {"reacquisitions", m.reacquisitions}};
      if (m.status != ekf_state_t::CALIBRATING) add(e.channel, m.utime, m.state[0], m.state[1]);
    } else if (e.channel == channel::kUltrasonic) {
      position_fix_t m{};
      if (!decode(e, m) || (m.flags & position_fix_t::FLAG_NOT_AVAILABLE)) return;
      add(e.channel, m.utime, m.position[0], m.position[1]);
      series[e.channel].extra["latency_us_sum"] += m.receive_utime - m.utime;
    } else if (e.channel == channel::kWheelOdometry) {
      pose_t m{};
      if (decode(e, m)) add(e.channel, m.utime, m.position[0], m.position[1]);
    } else if (e.channel == channel::kRobotPosition) {
      robot_position_t m{};
      if (decode(e, m) && m.source != robot_position_t::NONE) add(e.channel, m.utime, m.position[0], m.position[1]);
    } else if (e.channel == channel::kMarkerDetection) {
      marker_detection_t m{};
      if (!decode(e, m)) return;
      series[e.channel].extra["frames"] += 1;
      if (m.detected) add(e.channel, m.utime, m.position[0], m.position[1]);
    }
  });
  std::sort(truth.begin(), truth.end(), [](const Truth& a, const Truth& b) { return a.t < b.t; });
  for (auto& kv : ekf_last) series[channel::kEkfState].extra[kv.first] = kv.second;
  if (series.count(channel::kEkfState)) series[channel::kEkfState].extra["imu_messages"] = imu_messages;

  EvalReport r;
  r.has_ground_truth = !truth.empty();
  Utime t0 = INT64_MAX, t_end = INT64_MIN;
  if (r.has_ground_truth) {
    t0 = truth.front().t;
    t_end = truth.back().t;
  } else {
    for (const auto& kv : series)
      if (!kv.second.t.empty()) {
        t0 = std::min(t0, *std::min_element(kv.second.t.begin(), kv.second.t.end()));
        t_end = std::max(t_end, *std::max_element(kv.second.t.begin(), kv.second.t.end()));
      }
    if (t0 > t_end) t0 = t_end = 0;
  }
  r.duration_s = to_seconds(t_end - t0);
  r.ground_truth_count = static_cast<int64_t>(truth.size());
  if (!window.csv_dir.empty() && r.has_ground_truth) {
    std::ofstream gt(window.csv_dir + "/GROUND_TRUTH.csv");
    gt << "t_s,x,y\n";
    for (const auto& g : truth) gt << to_seconds(g.t - t0) << "," << g.x << "," << g.y << "\n";
  }
  const Utime lo = window.from_s ? t0 + from_seconds(*window.from_s) : INT64_MIN;
  const Utime hi = window.to_s ? t0 + from_seconds(*window.to_s) : INT64_MAX;
  for (const char* ch : {channel::kEkfState, channel::kUltrasonic, channel::kWheelOdometry, channel::kRobotPosition,
                         channel::kMarkerDetection}) {
    auto it = series.find(ch);
    if (it == series.end()) continue;
    const Series& s = it->second;
    std::vector<double> ex, ey;
    std::vector<Utime> ts;
    std::ofstream csv;
    if (!window.csv_dir.empty()) {
      csv.open(window.csv_dir + "/" + ch + ".csv");
      if (!csv) throw std::runtime_error("cannot write " + window.csv_dir + "/" + ch + ".csv");
      csv << "t_s,x,y,gt_x,gt_y,error\n";
    }
    for (size_t i = 0; i < s.t.size(); ++i) {
      const Utime t = s.t[i];
      if (t < lo || t > hi) continue;
      if (!r.has_ground_truth) {
        // no reference: the estimate counts, its error is unknown
        ex.push_back(std::nan(""));
        ey.push_back(std::nan(""));
        ts.push_back(t - t0);
        if (csv) csv << to_seconds(t - t0) << "," << s.x[i] << "," << s.y[i] << ",nan,nan,nan\n";
        continue;
      }
      if (t < truth.front().t || t > truth.back().t) continue;
      auto j = std::lower_bound(truth.begin(), truth.end(), t, [](const Truth& a, Utime u) { return a.t < u; });
      double gx = j->x, gy = j->y;
      if (j != truth.begin() && j->t != t) {
        const Truth& a = *std::prev(j);
        const double f = static_cast<double>(t - a.t) / static_cast<double>(j->t - a.t);
        gx = a.x + f * (j->x - a.x);
        gy = a.y + f * (j->y - a.y);
      }
      ex.push_back(s.x[i] - gx);
      ey.push_back(s.y[i] - gy);
      ts.push_back(t - t0);
      if (csv) csv << to_seconds(t - t0) << "," << s.x[i] << "," << s.y[i] << "," << gx << "," << gy << ","
                   << std::hypot(ex.back(), ey.back()) << "\n";
    }
    ChannelMetrics m = summarise(ch, ex, ey, ts);
    m.extra = s.extra;
    if (m.extra.count("latency_us_sum")) {
      const int64_t sum = m.extra["latency_us_sum"];
      m.extra.erase("latency_us_sum");
      if (!s.t.empty()) m.extra["mean_latency_ms"] = sum / static_cast<int64_t>(s.t.size()) / 1000;
    }
    r.channels.push_back(m);
  }
  return r;
}

std::string to_table(const EvalReport& r) {
  std::ostringstream o;
  char line[256];
  if (r.has_ground_truth)
    std::snprintf(line, sizeof line, "ground truth: %lld samples over %.1f s\n", static_cast<long long>(r.ground_truth_count),
                  r.duration_s);
  else
    std::snprintf(line, sizeof line, "no GROUND_TRUTH in this log (%.1f s): counts and rates only\n", r.duration_s);
  o << line;
  std::snprintf(line, sizeof line, "%-17s %7s %8s %8s %8s %8s %8s %8s %8s\n", "channel", "n", "rate_Hz", "RMSE_m",
                "p50_m", "p95_m", "STD_m", "max_m", "at_s");
  o << line;
  for (const auto& c : r.channels) {
    if (std::isnan(c.rmse))
      std::snprintf(line, sizeof line, "%-17s %7lld %8.2f %8s %8s %8s %8s %8s %8s\n", c.channel.c_str(),
                    static_cast<long long>(c.count), c.rate_hz, "-", "-", "-", "-", "-", "-");
    else
      std::snprintf(line, sizeof line, "%-17s %7lld %8.2f %8.4f %8.4f %8.4f %8.4f %8.4f %8.1f\n", c.channel.c_str(),
                    static_cast<long long>(c.count), c.rate_hz, c.rmse, c.p50, c.p95, c.std, c.max, c.max_utime_s);
    o << line;
  }
  for (const auto& c : r.channels) {
    if (c.extra.empty()) continue;
    o << c.channel << ":";
    for (const auto& kv : c.extra) o << " " << kv.first << "=" << kv.second;
    o << "\n";
  }
  return o.str();
}

std::string to_json(const EvalReport& r) {
  std::ostringstream o;
  o.precision(9);
  auto num = [](double v) {  // JSON has no NaN
    std::ostringstream s;
    s.precision(9);
    if (std::isnan(v)) s << "null";
    else s << v;
    return s.str();
  };
  o << "{\"has_ground_truth\": " << (r.has_ground_truth ? "true" : "false") << ", \"duration_s\": " << r.duration_s << ", \"ground_truth_count\": " << r.ground_truth_count << ", \"channels\": {";
  for (size_t i = 0; i < r.channels.size(); ++i) {
    const auto& c = r.channels[i];
    o << (i ? ", " : "") << "\"" << c.channel << "\": {\"count\": " << c.count << ", \"rate_hz\": " << c.rate_hz
      << ", \"rmse\": " << num(c.rmse) << ", \"p50\": " << num(c.p50) << ", \"p95\": " << num(c.p95)
      << ", \"std\": " << num(c.std) << ", \"max\": " << num(c.max) << ", \"max_at_s\": " << num(c.max_utime_s);
    for (const auto& kv : c.extra) o << ", \"" << kv.first << "\": " << kv.second;
    o << "}";
  }
  o << "}}\n";
  return o.str();
}

}  // namespace tandem
