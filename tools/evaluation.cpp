#include "evaluation.hpp"

#include <tandem/arm_state_t.hpp>
#include <tandem/bounded_decode.hpp>
#include <tandem/channels.hpp>
#include <tandem/ekf_state_t.hpp>
#include <tandem/interaction_t.hpp>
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
  std::vector<int> source;       // switched series only (robot_position_t sources)
  std::vector<int32_t> counter;  // ROBOT_POSITION only: the switcher's `switches`
  bool csv_source = false;       // write source as the CSV's last column
  std::map<std::string, int64_t> extra;
};

// A switched series' samples in the window, for the switching metrics.
struct Tagged {
  std::vector<Utime> t;  // relative to t0
  std::vector<int> source;
  std::vector<double> ex, ey;  // error against ground truth; without it, the position itself
  std::vector<int32_t> counter;
};

constexpr const char* kNaiveSwitch = "NAIVE_SWITCH";
constexpr Utime kNaiveMaxAge = 150000;  // µs: how old a detection the naive switch still takes
constexpr Utime kAfterSwitch = 500000;  // µs: window after a switch that a blend may spread over
const char* const kSourceNames[3] = {"NONE", "VISION", "EKF"};

template <class T>
bool decode(const LogEvent& e, T& m) {
  return decode_bounded(m, e.data.data(), e.data.size());
}

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const double pos = q * (v.size() - 1);
  const size_t i = static_cast<size_t>(pos);
  const double f = pos - i;
  return i + 1 < v.size() ? v[i] * (1 - f) + v[i + 1] * f : v[i];
}

// Ground truth interpolated at t; false outside its span.
bool truth_at(const std::vector<Truth>& truth, Utime t, double* gx, double* gy) {
  if (truth.empty() || t < truth.front().t || t > truth.back().t) return false;
  auto j = std::lower_bound(truth.begin(), truth.end(), t, [](const Truth& a, Utime u) { return a.t < u; });
  *gx = j->x;
  *gy = j->y;
  if (j != truth.begin() && j->t != t) {
    const Truth& a = *std::prev(j);
    const double f = static_cast<double>(t - a.t) / static_cast<double>(j->t - a.t);
    *gx = a.x + f * (j->x - a.x);
    *gy = a.y + f * (j->y - a.y);
  }
  return true;
}

void take_larger(SwitchStep& best, double step, double at_s) {
  if (!std::isnan(step) && (std::isnan(best.step_m) || step > best.step_m)) best = {step, at_s};
}

SwitchSeriesMetrics switching_metrics(const Tagged& s, bool has_truth) {
  SwitchSeriesMetrics m;
  const size_t n = s.t.size();
  m.count = static_cast<int64_t>(n);
  double total = 0, sum2_all = 0;
  int64_t n_all = 0;
  std::array<double, 3> sum2{};
  for (size_t i = 0; i < n; ++i) {
    auto& src = m.sources[s.source[i]];
    ++src.count;
    if (i + 1 < n) {  // the source holds until the next sample
      const double dt = to_seconds(std::max<Utime>(0, s.t[i + 1] - s.t[i]));
      src.time_s += dt;
      total += dt;
    }
    if (has_truth && s.source[i] != robot_position_t::NONE) {
      const double e2 = s.ex[i] * s.ex[i] + s.ey[i] * s.ey[i];
      sum2[s.source[i]] += e2;
      sum2_all += e2;
      ++n_all;
    }
  }
  for (int k = 0; k < 3; ++k) {
    auto& src = m.sources[k];
    src.share = total > 0 ? src.time_s / total : 0;
    if (has_truth && k != robot_position_t::NONE && src.count > 0) src.rmse = std::sqrt(sum2[k] / src.count);
  }
  if (n_all > 0) m.rmse = std::sqrt(sum2_all / n_all);
  // step k = change of the error between k-1 and k, i.e. the jump beyond the robot's motion
  std::vector<double> step(n, std::nan(""));
  for (size_t k = 1; k < n; ++k)
    if (s.source[k] != robot_position_t::NONE && s.source[k - 1] != robot_position_t::NONE)
      step[k] = std::hypot(s.ex[k] - s.ex[k - 1], s.ey[k] - s.ey[k - 1]);
  for (size_t k = 1; k < n; ++k) {
    take_larger(m.anywhere, step[k], to_seconds(s.t[k]));
    if (s.source[k] == s.source[k - 1]) continue;
    SwitchEvent e;
    e.at_s = to_seconds(s.t[k]);
    e.from = s.source[k - 1];
    e.to = s.source[k];
    e.step_m = step[k];
    for (size_t j = k; j < n && s.t[j] - s.t[k] <= kAfterSwitch; ++j) take_larger(e.after, step[j], to_seconds(s.t[j]));
    take_larger(m.at_switch, e.step_m, e.at_s);
    take_larger(m.after_switch, e.after.step_m, e.after.at_s);
    m.events.push_back(e);
  }
  m.switches = static_cast<int64_t>(m.events.size());
  return m;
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
  struct {
    bool seen = false, detected = false;
    Utime t = 0;
    double x = 0, y = 0;
  } newest_detection;  // in log order, for the naive switch
  struct ArmRow {
    Utime t;
    double x, y, z;
  };
  struct ModeRow {
    Utime t;
    int mode;
    double d_rel;
  };
  std::vector<ArmRow> arm_rows;    // end-effector (ARM_STATE), for the plot
  std::vector<ModeRow> mode_rows;  // INTERACTION, for the plot
  LogReadStats log_stats;
  read_log(
      path,
      [&](const LogEvent& e) {
        if (!window.csv_dir.empty() && e.channel == channel::kArmState) {
          arm_state_t m{};
          if (decode(e, m)) arm_rows.push_back({m.utime, m.ee_position[0], m.ee_position[1], m.ee_position[2]});
          return;
        }
        if (!window.csv_dir.empty() && e.channel == channel::kInteraction) {
          interaction_t m{};
          if (decode(e, m)) mode_rows.push_back({m.utime, m.mode, m.relative_distance});
          return;
        }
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
          if (m.status == ekf_state_t::RUNNING) {
            const auto& d = newest_detection;
            const bool vision = d.seen && d.detected && std::llabs(m.utime - d.t) <= kNaiveMaxAge;
            add(kNaiveSwitch, m.utime, vision ? d.x : m.state[0], vision ? d.y : m.state[1]);
            series[kNaiveSwitch].source.push_back(vision ? robot_position_t::VISION : robot_position_t::EKF);
          }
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
          if (!decode(e, m)) return;
          if (m.source < robot_position_t::NONE || m.source > robot_position_t::EKF) {
            series[e.channel].extra["unknown_source"] += 1;
            return;
          }
          // NONE stays in the series for the switching metrics; its position means nothing
          add(e.channel, m.utime, m.position[0], m.position[1]);
          series[e.channel].source.push_back(m.source);
          series[e.channel].counter.push_back(m.switches);
          series[e.channel].csv_source = true;
        } else if (e.channel == channel::kMarkerDetection) {
          marker_detection_t m{};
          if (!decode(e, m)) return;
          series[e.channel].extra["frames"] += 1;
          newest_detection = {true, m.detected != 0, m.utime, m.position[0], m.position[1]};
          if (m.detected) add(e.channel, m.utime, m.position[0], m.position[1]);
        }
      },
      &log_stats);
  std::sort(truth.begin(), truth.end(), [](const Truth& a, const Truth& b) { return a.t < b.t; });
  for (auto& kv : ekf_last) series[channel::kEkfState].extra[kv.first] = kv.second;
  if (series.count(channel::kEkfState)) series[channel::kEkfState].extra["imu_messages"] = imu_messages;

  EvalReport r;
  r.read = log_stats;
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
  if (!window.csv_dir.empty() && !arm_rows.empty()) {
    std::ofstream f(window.csv_dir + "/ARM_STATE.csv");
    f << "t_s,x,y,z\n";
    for (const auto& a : arm_rows) f << to_seconds(a.t - t0) << "," << a.x << "," << a.y << "," << a.z << "\n";
  }
  if (!window.csv_dir.empty() && !mode_rows.empty()) {
    std::ofstream f(window.csv_dir + "/INTERACTION.csv");
    f << "t_s,mode,d_rel\n";
    for (const auto& m : mode_rows) f << to_seconds(m.t - t0) << "," << m.mode << "," << m.d_rel << "\n";
  }
  const Utime lo = window.from_s ? t0 + from_seconds(*window.from_s) : INT64_MIN;
  const Utime hi = window.to_s ? t0 + from_seconds(*window.to_s) : INT64_MAX;
  const bool switched = series.count(channel::kRobotPosition) > 0;
  std::map<std::string, Tagged> tagged;
  auto csv_num = [](std::ostream& o, double v) -> std::ostream& { return std::isnan(v) ? o << "nan" : o << v; };
  for (const char* ch : {channel::kEkfState, channel::kUltrasonic, channel::kWheelOdometry, channel::kRobotPosition,
                         channel::kMarkerDetection, kNaiveSwitch}) {
    auto it = series.find(ch);
    if (it == series.end()) continue;
    const bool naive = std::string(ch) == kNaiveSwitch;
    if (naive && !switched) continue;  // only there to compare ROBOT_POSITION with
    const Series& s = it->second;
    Tagged* tg = s.source.empty() ? nullptr : &tagged[ch];
    std::vector<double> ex, ey;
    std::vector<Utime> ts;
    std::ofstream csv;
    if (!window.csv_dir.empty()) {
      csv.open(window.csv_dir + "/" + ch + ".csv");
      if (!csv) throw std::runtime_error("cannot write " + window.csv_dir + "/" + ch + ".csv");
      csv << "t_s,x,y,gt_x,gt_y,error" << (s.csv_source ? ",source" : "") << "\n";
    }
    for (size_t i = 0; i < s.t.size(); ++i) {
      const Utime t = s.t[i];
      if (t < lo || t > hi) continue;
      // without ground truth the estimate counts, its error is unknown (NaN)
      double gx = std::nan(""), gy = std::nan("");
      if (r.has_ground_truth && !truth_at(truth, t, &gx, &gy)) continue;
      const bool none = tg && s.source[i] == robot_position_t::NONE;
      const double x = none ? std::nan("") : s.x[i], y = none ? std::nan("") : s.y[i];
      if (!none) {
        ex.push_back(x - gx);
        ey.push_back(y - gy);
        ts.push_back(t - t0);
      }
      if (tg) {
        tg->t.push_back(t - t0);
        tg->source.push_back(s.source[i]);
        tg->ex.push_back(r.has_ground_truth ? x - gx : x);
        tg->ey.push_back(r.has_ground_truth ? y - gy : y);
        if (!s.counter.empty()) tg->counter.push_back(s.counter[i]);
      }
      if (csv) {
        csv << to_seconds(t - t0) << ",";
        csv_num(csv, x) << ",";
        csv_num(csv, y) << ",";
        csv_num(csv, gx) << ",";
        csv_num(csv, gy) << ",";
        csv_num(csv, std::hypot(x - gx, y - gy));
        if (s.csv_source) csv << "," << s.source[i];
        csv << "\n";
      }
    }
    if (naive) continue;
    ChannelMetrics m = summarise(ch, ex, ey, ts);
    m.extra = s.extra;
    if (m.extra.count("latency_us_sum")) {
      const int64_t sum = m.extra["latency_us_sum"];
      m.extra.erase("latency_us_sum");
      if (!s.t.empty()) m.extra["mean_latency_ms"] = sum / static_cast<int64_t>(s.t.size()) / 1000;
    }
    r.channels.push_back(m);
  }
  if (switched) {
    SwitchingMetrics sw;
    const Tagged& rp = tagged[channel::kRobotPosition];
    sw.robot_position = switching_metrics(rp, r.has_ground_truth);
    if (!rp.counter.empty()) sw.switches_reported = rp.counter.back() - rp.counter.front();
    if (tagged.count(kNaiveSwitch)) sw.naive = switching_metrics(tagged[kNaiveSwitch], r.has_ground_truth);
    r.switching = sw;
  }
  return r;
}

namespace {

std::string switching_table(const SwitchingMetrics& sw) {
  const SwitchSeriesMetrics& a = sw.robot_position;
  const SwitchSeriesMetrics* b = sw.naive ? &*sw.naive : nullptr;
  std::ostringstream o;
  char line[256];
  auto row = [&](const char* label, const std::string& x, const std::string& y) {
    std::snprintf(line, sizeof line, "  %-30s %22s %22s\n", label, x.c_str(), y.c_str());
    o << line;
  };
  auto fmt = [](const char* f, auto... v) {
    char buf[64];
    std::snprintf(buf, sizeof buf, f, v...);
    return std::string(buf);
  };
  auto m = [&](double v) { return std::isnan(v) ? std::string("-") : fmt("%.4f", v); };
  auto step = [&](const SwitchStep& s) {
    return std::isnan(s.step_m) ? std::string("-") : fmt("%.4f at %.3f s", s.step_m, s.at_s);
  };
  auto both = [&](const char* label, auto f) { row(label, f(a), b ? f(*b) : "-"); };
  o << "switching: ROBOT_POSITION beside the paper's naive switch rebuilt on this log (at every RUNNING EKF_STATE\n"
       "the newest MARKER_DETECTION if detected and <= 0.15 s away, else the EKF); step = jump beyond the robot's\n"
       "own motion between consecutive samples, m\n";
  row("", "ROBOT_POSITION", "naive switch");
  both("samples", [&](const SwitchSeriesMetrics& s) { return fmt("%lld", static_cast<long long>(s.count)); });
  for (int k : {robot_position_t::VISION, robot_position_t::EKF, robot_position_t::NONE}) {
    const std::string label = std::string(kSourceNames[k]) + " time, share";
    both(label.c_str(), [&](const SwitchSeriesMetrics& s) {
      return fmt("%.2f s %5.1f %%", s.sources[k].time_s, 100 * s.sources[k].share);
    });
  }
  for (int k : {robot_position_t::VISION, robot_position_t::EKF}) {
    const std::string label = std::string(kSourceNames[k]) + " RMSE_m";
    both(label.c_str(), [&](const SwitchSeriesMetrics& s) { return m(s.sources[k].rmse); });
  }
  both("RMSE_m (all but NONE)", [&](const SwitchSeriesMetrics& s) { return m(s.rmse); });
  row("switches",
      fmt("%lld (switcher: %lld)", static_cast<long long>(a.switches), static_cast<long long>(sw.switches_reported)),
      b ? fmt("%lld", static_cast<long long>(b->switches)) : "-");
  both("largest step at a switch", [&](const SwitchSeriesMetrics& s) { return step(s.at_switch); });
  both("largest step <= 0.5 s after one", [&](const SwitchSeriesMetrics& s) { return step(s.after_switch); });
  both("largest step anywhere", [&](const SwitchSeriesMetrics& s) { return step(s.anywhere); });
  constexpr size_t kListed = 20;  // a flickering source would flood the table; JSON has all
  const char* kList = "  %-24s %9s  %-13s %7s  %s\n";
  if (!a.events.empty()) {
    std::snprintf(line, sizeof line, kList, "ROBOT_POSITION switches", "at_s", "from->to", "step_m",
                  "largest step in the 0.5 s after");
    o << line;
  }
  for (size_t i = 0; i < a.events.size() && i < kListed; ++i) {
    const SwitchEvent& e = a.events[i];
    const std::string dir = std::string(kSourceNames[e.from]) + "->" + kSourceNames[e.to];
    std::snprintf(line, sizeof line, kList, "", fmt("%.3f", e.at_s).c_str(), dir.c_str(), m(e.step_m).c_str(),
                  step(e.after).c_str());
    o << line;
  }
  if (a.events.size() > kListed) o << "  ... " << a.events.size() - kListed << " more (see --json)\n";
  return o.str();
}

}  // namespace

std::string to_table(const EvalReport& r) {
  std::ostringstream o;
  char line[256];
  if (r.has_ground_truth)
    std::snprintf(line, sizeof line, "ground truth: %lld samples over %.1f s\n",
                  static_cast<long long>(r.ground_truth_count), r.duration_s);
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
  if (r.switching) o << switching_table(*r.switching);
  return o.str();
}

std::string to_json(const EvalReport& r) {
  std::ostringstream o;
  o.precision(9);
  auto num = [](double v) {  // JSON has no NaN
    std::ostringstream s;
    s.precision(9);
    if (std::isnan(v))
      s << "null";
    else
      s << v;
    return s.str();
  };
  o << "{\"has_ground_truth\": " << (r.has_ground_truth ? "true" : "false") << ", \"duration_s\": " << r.duration_s
    << ", \"ground_truth_count\": " << r.ground_truth_count << ", \"channels\": {";
  for (size_t i = 0; i < r.channels.size(); ++i) {
    const auto& c = r.channels[i];
    o << (i ? ", " : "") << "\"" << c.channel << "\": {\"count\": " << c.count << ", \"rate_hz\": " << c.rate_hz
      << ", \"rmse\": " << num(c.rmse) << ", \"p50\": " << num(c.p50) << ", \"p95\": " << num(c.p95)
      << ", \"std\": " << num(c.std) << ", \"max\": " << num(c.max) << ", \"max_at_s\": " << num(c.max_utime_s);
    for (const auto& kv : c.extra) o << ", \"" << kv.first << "\": " << kv.second;
    o << "}";
  }
  o << "}";
  if (r.switching) {
    auto step = [&](const SwitchStep& s) {
      return "{\"step_m\": " + num(s.step_m) + ", \"at_s\": " + num(s.at_s) + "}";
    };
    auto series = [&](const SwitchSeriesMetrics& s) {
      std::ostringstream j;
      j << "{\"count\": " << s.count << ", \"rmse\": " << num(s.rmse) << ", \"switches\": " << s.switches
        << ", \"sources\": {";
      for (int k = 0; k < 3; ++k)
        j << (k ? ", " : "") << "\"" << kSourceNames[k] << "\": {\"time_s\": " << num(s.sources[k].time_s)
          << ", \"share\": " << num(s.sources[k].share) << ", \"count\": " << s.sources[k].count
          << ", \"rmse\": " << num(s.sources[k].rmse) << "}";
      j << "}, \"largest_step_at_switch\": " << step(s.at_switch)
        << ", \"largest_step_after_switch\": " << step(s.after_switch) << ", \"largest_step\": " << step(s.anywhere)
        << ", \"events\": [";
      for (size_t i = 0; i < s.events.size(); ++i) {
        const SwitchEvent& e = s.events[i];
        j << (i ? ", " : "") << "{\"at_s\": " << num(e.at_s) << ", \"from\": \"" << kSourceNames[e.from]
          << "\", \"to\": \"" << kSourceNames[e.to] << "\", \"step_m\": " << num(e.step_m)
          << ", \"after\": " << step(e.after) << "}";
      }
      j << "]}";
      return j.str();
    };
    o << ", \"switching\": {\"switches_reported\": " << r.switching->switches_reported
      << ", \"robot_position\": " << series(r.switching->robot_position)
      << ", \"naive_switch\": " << (r.switching->naive ? series(*r.switching->naive) : "null") << "}";
  }
  o << "}\n";
  return o.str();
}

}  // namespace tandem
