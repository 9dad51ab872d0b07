#include "experiments.hpp"

#include "evaluation.hpp"
#include "interaction_figure.hpp"
#include "log_tools.hpp"
#include "offline.hpp"

#include <tandem/bounded_decode.hpp>
#include <tandem/cell_defaults.hpp>
#include <tandem/channels.hpp>
#include <tandem/ekf_state_t.hpp>
#include <tandem/interaction_t.hpp>
#include <tandem/log_io.hpp>
#include <tandem/pose_t.hpp>
#include <tandem/position_fix_t.hpp>

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <sstream>
#include <stdexcept>

namespace tandem {
namespace {

namespace fs = std::filesystem;

// ---------------------------------------------------------------------------------------------
// What a report needs beyond evaluate_log: the EKF's 1-sigma from its covariance and the EKF's
// verdict on every fix (read from its counters in the first EKF_STATE after the fix).

enum class Verdict { Accepted = 0, Outlier = 1, Stale = 2, Late = 3, NotRunning = 4 };

struct FixRow {
  double t_s, x, y, error;
  Verdict verdict;
};

struct Extras {
  std::vector<FixRow> fixes;
  int64_t ekf_rows = 0;
};

Extras write_extras(const std::string& log, const std::string& dir) {
  struct Truth {
    Utime t;
    double x, y;
  };
  std::vector<Truth> truth;
  std::ofstream sigma(dir + "/EKF_SIGMA.csv");
  sigma << "t_s,x,y,sigma_x,sigma_y,status\n";
  Extras out;
  ekf_state_t last{};
  bool have_last = false;
  std::vector<position_fix_t> pending;
  std::vector<position_fix_t> all_fixes;
  std::vector<Verdict> verdicts;
  Utime t0 = 0;
  read_log(log, [&](const LogEvent& e) {
    const uint8_t* d = e.data.data();
    const size_t n = e.data.size();
    if (e.channel == channel::kGroundTruth) {
      pose_t g{};
      if (!decode_bounded(g, d, n)) return;
      if (truth.empty()) t0 = g.utime;
      truth.push_back({g.utime, g.position[0], g.position[1]});
    } else if (e.channel == channel::kUltrasonic) {
      position_fix_t f{};
      if (decode_bounded(f, d, n) && !(f.flags & position_fix_t::FLAG_NOT_AVAILABLE)) pending.push_back(f);
    } else if (e.channel == channel::kEkfState) {
      ekf_state_t m{};
      if (!decode_bounded(m, d, n) || truth.empty()) return;
      if (m.status != ekf_state_t::CALIBRATING) {
        sigma << to_seconds(m.utime - t0) << ',' << m.state[0] << ',' << m.state[1] << ','
              << std::sqrt(std::max(0.0, m.covariance[0])) << ',' << std::sqrt(std::max(0.0, m.covariance[5])) << ','
              << int(m.status) << '\n';
        ++out.ekf_rows;
      }
      for (const auto& f : pending) {
        Verdict v = Verdict::NotRunning;
        if (have_last && last.status != ekf_state_t::CALIBRATING) {
          if (m.fixes_accepted > last.fixes_accepted || m.reacquisitions > last.reacquisitions)
            v = Verdict::Accepted;
          else if (m.fixes_rejected_outlier > last.fixes_rejected_outlier)
            v = Verdict::Outlier;
          else if (m.fixes_rejected_stale > last.fixes_rejected_stale)
            v = Verdict::Stale;
          else if (m.fixes_rejected_late > last.fixes_rejected_late)
            v = Verdict::Late;
        }
        all_fixes.push_back(f);
        verdicts.push_back(v);
      }
      pending.clear();
      last = m;
      have_last = true;
    }
  });
  std::ofstream fixes(dir + "/FIX_VERDICTS.csv");
  fixes << "t_s,x,y,error,verdict\n";
  for (size_t k = 0; k < all_fixes.size(); ++k) {
    const auto& f = all_fixes[k];
    auto it = std::lower_bound(truth.begin(), truth.end(), f.utime, [](const Truth& a, Utime t) { return a.t < t; });
    if (it == truth.end() || it == truth.begin()) continue;
    const auto& b = *it;
    const auto& a = *(it - 1);
    const double w = b.t == a.t ? 0 : static_cast<double>(f.utime - a.t) / static_cast<double>(b.t - a.t);
    const double gx = a.x + w * (b.x - a.x), gy = a.y + w * (b.y - a.y);
    FixRow r{to_seconds(f.utime - t0), f.position[0], f.position[1], std::hypot(f.position[0] - gx, f.position[1] - gy),
             verdicts[k]};
    out.fixes.push_back(r);
    fixes << r.t_s << ',' << r.x << ',' << r.y << ',' << r.error << ',' << int(r.verdict) << '\n';
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// Runs, plots, numbers.

std::string m4(double m) {
  char b[32];
  std::snprintf(b, sizeof b, "%.4f", m);
  return b;
}
std::string f1(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.1f", v);
  return b;
}

// s in single quotes for /bin/sh
std::string shell_quoted(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

struct Run {
  std::string name;  // file stem: <name>.lcm, csv/<name>/
  std::string log;
  std::string csv_dir;
  EvalReport report;
  Extras extras;
};

class Experiment {
 public:
  Experiment(const ExperimentOptions& o, const std::string& dir) : o_(o), dir_(dir) {}

  // The simulated cell for `seconds` with the experiment's overrides.
  Run& simulate(const std::string& name, std::vector<std::string> overrides, double seconds, const char* nodes,
                const EvalWindow& window = {}) {
    SimOptions s;
    s.config = o_.config;
    s.overrides = seed_overrides(o_.seed);
    s.overrides.insert(s.overrides.end(), overrides.begin(), overrides.end());
    s.nodes = nodes;
    s.duration_s = seconds;
    s.out = dir_ + "/" + name + ".lcm";
    // the frames still reach vision; only the log leaves them out unless asked (400 MB per run)
    if (!o_.with_images) s.exclude = {channel::kCameraImage};
    if (o_.live)
      run_live(name, s);
    else
      run_simulation(s);
    return evaluate(name, s.out, window);
  }
  // The same run as processes on the live bus: the effective profile (overrides applied, every
  // default filled in, checked as the services check it) beside the log, then the launcher's
  // live-run: supervisord with only the run's nodes and lcm-logger, `seconds` of the scenario in
  // real time from sim_world's start, down.
  void run_live(const std::string& name, const SimOptions& s) {
    const std::string profile = dir_ + "/" + name + ".profile.yaml";
    std::ofstream(profile) << check_profile(s.config, s.overrides).effective() << "\n";
    char secs[32];
    std::snprintf(secs, sizeof secs, "%.3f", s.duration_s);
    const std::string cmd = std::string(o_.with_images ? "TANDEM_LOG_EXCLUDE='^$' " : "") + shell_quoted(o_.launcher) +
                            " live-run " + shell_quoted(profile) + " " + shell_quoted(s.nodes) + " " + secs + " " +
                            shell_quoted(s.out) + " >&2";
    const auto t0 = std::chrono::steady_clock::now();
    const int rc = std::system(cmd.c_str());
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (rc != 0 || !fs::exists(s.out))
      throw std::runtime_error("live run " + name + " failed (" + o_.launcher + " live-run, status " +
                               std::to_string(rc) + "); the services' logs are in " + dir_ + "/" + name + ".logs");
    live_wall_s_.push_back({name, wall});
  }
  // The same recorded sensors through the EKF again, with other settings.
  Run& replay(const std::string& name, const Run& from, std::vector<std::string> overrides,
              const EvalWindow& window = {}) {
    ReplayOptions r;
    r.in = from.log;
    r.out = dir_ + "/" + name + ".lcm";
    r.config = o_.config;
    r.overrides = seed_overrides(o_.seed);
    r.overrides.insert(r.overrides.end(), overrides.begin(), overrides.end());
    r.nodes = "ekf";
    replay_log(r);
    return evaluate(name, r.out, window);
  }
  // A log recorded elsewhere (live, hardware), evaluated as it is.
  Run& adopt(const std::string& name, const std::string& log) { return evaluate(name, log, {}); }
  const ChannelMetrics& metrics(const Run& r, const std::string& ch) const {
    const ChannelMetrics* m = r.report.find(ch);
    if (!m || m->count == 0) throw std::runtime_error(r.name + ": no " + ch + " to evaluate");
    return *m;
  }
  // A target of the issues: recorded in the report, and in failed_targets when missed.
  void target(const std::string& what, bool met) {
    targets_.push_back({what, met});
    if (!met) outcome_.failed_targets.push_back(what);
  }
  // gnuplot script -> PNG and SVG of the same picture.
  void plot(const std::string& stem, const std::string& body, int w = 1100, int h = 650) {
    for (const char* kind : {"png", "svg"}) {
      const std::string script = dir_ + "/" + stem + "." + kind + ".gp";
      std::ofstream gp(script);
      if (std::string(kind) == "png")
        gp << "set terminal pngcairo size " << w << "," << h << " font 'DejaVu Sans,11'\n";
      else
        gp << "set terminal svg size " << w << "," << h << " font 'DejaVu Sans,11' dynamic\n";
      gp << "set output '" << dir_ << "/" << stem << ".tmp." << kind << "'\n"
         << "set encoding utf8\nset termoption noenhanced\nset datafile separator ','\nset grid\n"
         << body << "\nunset output\n";
      gp.close();
      const std::string cmd = "gnuplot '" + script + "' 2> '" + dir_ + "/" + stem + ".gnuplot.log'";
      if (std::system(cmd.c_str()) != 0)
        throw std::runtime_error("gnuplot failed on " + script + " (see " + stem + ".gnuplot.log)");
      fs::rename(dir_ + "/" + stem + ".tmp." + kind, dir_ + "/" + stem + "." + kind);
      fs::remove(script);
      fs::remove(dir_ + "/" + stem + ".gnuplot.log");
    }
    outcome_.plots.push_back(dir_ + "/" + stem + ".png");
    md_ << "\n![" << stem << "](" << stem << ".png)\n";
  }
  std::ostringstream& md() { return md_; }
  std::ostringstream& json() { return json_; }
  std::string csv(const Run& r, const std::string& file) const { return r.csv_dir + "/" + file; }

  ExperimentOutcome finish(const std::string& title, const std::string& intro) {
    std::ofstream rep(dir_ + "/report.md");
    rep << "# " << title << "\n\n" << intro << "\n\n";
    if (!o_.config.empty()) rep << "Seed " << o_.seed << "; profile `" << o_.config << "`.\n\n";
    if (o_.live && !live_wall_s_.empty()) {
      rep << "Run on the **live bus, supervisord**: every service a process of its own on LCM, in real time, "
             "recorded by lcm-logger (each run's effective profile in `<run>.profile.yaml`, the services' logs "
             "in `<run>.logs/`). Wall time per run:";
      for (const auto& [run, s] : live_wall_s_) rep << " " << run << " " << f1(s) << " s;";
      rep << " the scenario's time is counted from sim_world's start. Live runs are not bit-deterministic: "
             "scheduling and the bus's delivery times differ from run to run, so the figures vary a little "
             "(replays of a recorded log are deterministic).\n\n";
    } else if (o_.live) {
      rep << "`--live` does not apply: this experiment runs its controller in-process, without services.\n\n";
    } else if (!o_.config.empty()) {
      rep << "Run in simulated time (no wall-clock sleeps): deterministic for a seed.\n\n";
    }
    if (!targets_.empty()) {
      rep << "## Targets\n\n| target | met |\n|---|---|\n";
      for (const auto& [what, met] : targets_) rep << "| " << what << " | " << (met ? "yes" : "**no**") << " |\n";
    }
    rep << md_.str();
    rep << "\n## Files\n\nLogs (lcm-logger format): ";
    for (const auto& r : runs_) rep << '`' << fs::path(r.log).filename().string() << "` ";
    if (!o_.with_images)
      rep << "(without `CAMERA_IMAGE`: the frames reached vision but were not logged; `--with-images` keeps them)";
    rep << "\nCSVs per run under `csv/<run>/` (t_s from the first GROUND_TRUTH); `metrics.json` holds every "
           "figure.\n";
    std::ofstream js(dir_ + "/metrics.json");
    js << "{\"experiment\": \"" << o_.name << "\", \"seed\": " << o_.seed << ", \"mode\": \""
       << (o_.live && !live_wall_s_.empty() ? "live" : "simulated") << "\"";
    if (!live_wall_s_.empty()) {
      js << ", \"live_wall_s\": {";
      for (size_t k = 0; k < live_wall_s_.size(); ++k)
        js << (k ? ", " : "") << '"' << live_wall_s_[k].first << "\": " << live_wall_s_[k].second;
      js << "}";
    }
    js << ", \"runs\": {";
    for (size_t k = 0; k < runs_.size(); ++k)
      js << (k ? ", " : "") << '"' << runs_[k].name << "\": " << to_json(runs_[k].report);
    js << "}, \"targets\": {";
    for (size_t k = 0; k < targets_.size(); ++k)
      js << (k ? ", " : "") << '"' << targets_[k].first << "\": " << (targets_[k].second ? "true" : "false");
    js << "}" << json_.str() << "}\n";
    outcome_.dir = dir_;
    outcome_.report = dir_ + "/report.md";
    return outcome_;
  }

 private:
  Run& evaluate(const std::string& name, const std::string& log, EvalWindow window) {
    Run r;
    r.name = name;
    r.log = log;
    r.csv_dir = dir_ + "/csv/" + name;
    fs::create_directories(r.csv_dir);
    window.csv_dir = r.csv_dir;
    r.report = evaluate_log(log, window);
    r.extras = write_extras(log, r.csv_dir);
    runs_.push_back(std::move(r));
    return runs_.back();
  }
  ExperimentOptions o_;
  std::string dir_;
  std::deque<Run> runs_;  // references handed out stay valid as runs are added
  std::vector<std::pair<std::string, bool>> targets_;
  std::vector<std::pair<std::string, double>> live_wall_s_;  // live runs: name, wall time
  std::ostringstream md_, json_;
  ExperimentOutcome outcome_;
};

// Error CDF lines of CSV files (their 6th column): gnuplot's smooth cnormal.
std::string cdf_plot(const std::vector<std::pair<std::string, std::string>>& files_titles, bool log_x) {
  std::ostringstream g;
  g << "set xlabel 'x-y error against ground truth [m]'\nset ylabel 'share of samples'\nset yrange [0:1]\n"
    << "set key bottom right\n";
  if (log_x) g << "set logscale x\nset format x '%g'\n";
  g << "plot ";
  for (size_t k = 0; k < files_titles.size(); ++k)
    g << (k ? ", " : "") << "'" << files_titles[k].first
      << "' using ($6 > 1e-5 ? $6 : 1e-5):(1.0) skip 1 smooth cnormal lw 2 title '" << files_titles[k].second << "'";
  return g.str();
}

// x against time with the active source of ROBOT_POSITION as bands (its CSV's 7th column), and
// the ground truth when there is one.
std::string source_bands_plot(const std::string& rp, const std::string& gt) {
  // the band itself is impulses (one per sample, no title); its key entry a filled box
  auto band = [&](int source, const char* color, const char* title) {
    return "'" + rp + "' using 1:($7==" + std::to_string(source) +
           " ? 1 : NaN) skip 1 axes x1y2 with impulses lw 1 lc rgb '" + color +
           "' notitle, NaN with boxes fs solid 1.0 "
           "fc rgb '" +
           color + "' title '" + title + "', ";
  };
  return "set title 'x against time; the bands show the active source'\nset xlabel 't [s]'\nset ylabel 'x [m]'\n"
         "set y2range [0:1]\nunset y2tics\nset key outside right\nplot " +
         band(1, "#ffd8b0", "source VISION") + band(2, "#e0d0f0", "source EKF") + band(0, "#d0d0d0", "source NONE") +
         (gt.empty() ? "" : "'" + gt + "' using 1:2 skip 1 with lines lw 2 lc rgb '#d62728' title 'ground truth', ") +
         "'" + rp + "' using 1:2 skip 1 with lines lw 1.5 lc rgb '#1f1f1f' title 'ROBOT_POSITION'";
}

// Max EKF error in the U-turn windows of the dynamic path (s after start).
double uturn_max(const Run& r) {
  double m = 0;
  for (auto w : {std::pair<double, double>{14, 23}, {32, 41}}) {
    EvalWindow win;
    win.from_s = w.first;
    win.to_s = w.second;
    const EvalReport e = evaluate_log(r.log, win);
    if (const ChannelMetrics* c = e.find(channel::kEkfState)) m = std::max(m, c->max);
  }
  return m;
}

// ---------------------------------------------------------------------------------------------

ExperimentOutcome static_points(const ExperimentOptions& o, const std::string& dir) {
  Experiment x(o, dir);
  struct Point {
    const char* name;
    const char* pose;
    double paper[6];  // EKF p50 p95 STD, ultrasonic p50 p95 STD (Table 1)
  };
  const Point points[] = {{"P1", "[0.009, -0.75, 0.0]", {0.037, 0.043, 0.0033, 0.036, 0.039, 0.0018}},
                          {"P2", "[0.775, -1.49, 0.0]", {0.024, 0.026, 0.0025, 0.027, 0.027, 0.0012}},
                          {"P3", "[1.55, -0.75, 0.0]", {0.017, 0.016, 0.0027, 0.020, 0.020, 0.0026}},
                          {"P4", "[0.92, -0.065, 0.0]", {0.03, 0.03, 0.0013, 0.033, 0.033, 0.0016}}};
  // the paper's calibration: 10 000 stationary IMU samples (50 s at 200 Hz), then the measurement
  const double calib_s = 50, measure_s = 30;
  EvalWindow w;
  w.from_s = calib_s + 5;
  auto& md = x.md();
  md << "\n## Table 1: static positioning at P1–P4\n\n"
     << "| point | estimator | p50 [m] | p95 [m] | STD [m] | paper p50 | paper p95 | paper STD | rate [Hz] |\n"
     << "|---|---|---|---|---|---|---|---|---|\n";
  std::vector<std::pair<std::string, std::string>> cdf;
  for (const Point& p : points) {
    const Run& r = x.simulate(std::string("static_") + p.name,
                              {"sim_world.script=static", std::string("sim_world.start_pose=") + p.pose,
                               "ekf.calibration.samples=10000", "ekf.calibration.timeout_s=60"},
                              calib_s + measure_s, kBackupNodes, w);
    const auto& e = x.metrics(r, channel::kEkfState);
    const auto& u = x.metrics(r, channel::kUltrasonic);
    md << "| " << p.name << " | EKF | " << m4(e.p50) << " | " << m4(e.p95) << " | " << m4(e.std) << " | " << p.paper[0]
       << " | " << p.paper[1] << " | " << p.paper[2] << " | " << f1(e.rate_hz) << " |\n";
    md << "| | ultrasonic | " << m4(u.p50) << " | " << m4(u.p95) << " | " << m4(u.std) << " | " << p.paper[3] << " | "
       << p.paper[4] << " | " << p.paper[5] << " | " << f1(u.rate_hz) << " |\n";
    x.target(std::string(p.name) + ": EKF STD <= ultrasonic STD", e.std <= u.std);
    x.target(std::string(p.name) + ": EKF p95 <= 0.043 m (the paper's worst)", e.p95 <= 0.043);
    cdf.push_back({x.csv(r, "EKF_STATE.csv"), std::string(p.name) + " EKF"});
    cdf.push_back({x.csv(r, "ULTRASONIC.csv"), std::string(p.name) + " ultrasonic"});
  }
  md << "\nThe paper's p50 of 17–37 mm is mostly the offset between its ultrasonic frame and OptiTrack's; "
        "the simulated beacons have millimetre biases, so tandem's p50 is smaller. The STD is what the "
        "filter changes. Output rates: the paper 181.9 Hz (EKF) vs 3.65 Hz (ultrasonic).\n";
  x.plot("static_cdf", "set title 'Fig. 10: position error CDF at P1-P4 (from " + f1(calib_s + 5) +
                           " s, after the 10 000-sample calibration)'\n" + cdf_plot(cdf, true));
  return x.finish("Static positioning (Sect. 5.2, Table 1, Fig. 10)",
                  "The robot stands at each of the paper's four points; the EKF calibrates on 10 000 stationary "
                  "IMU samples, then fuses IMU and ultrasonic for 30 s.");
}

ExperimentOutcome dynamic_path(const ExperimentOptions& o, const std::string& dir) {
  Experiment x(o, dir);
  const double seconds = 52;
  const Run& r = x.simulate("dynamic", {}, seconds, kBackupNodes);
  const Run& paper_gate = x.replay("dynamic_paper_gate", r, {"ekf.gate.kind=paper"});
  const Run& no_latency = x.replay("dynamic_no_latency_compensation", r, {"ekf.latency_compensation=false"});
  const auto& e = x.metrics(r, channel::kEkfState);
  const auto& u = x.metrics(r, channel::kUltrasonic);
  const auto& w = x.metrics(r, channel::kWheelOdometry);
  auto& md = x.md();
  md << "\n## Dynamic path: lines and U-turns at ~0.1 m/s (Figs. 13–16)\n\n"
     << "| estimator | RMSE [m] | p95 [m] | max [m] | rate [Hz] | paper RMSE [m] |\n|---|---|---|---|---|---|\n"
     << "| wheel encoder | " << m4(w.rmse) << " | " << m4(w.p95) << " | " << m4(w.max) << " | " << f1(w.rate_hz)
     << " | 0.0608 |\n"
     << "| ultrasonic | " << m4(u.rmse) << " | " << m4(u.p95) << " | " << m4(u.max) << " | " << f1(u.rate_hz)
     << " | 0.0095 |\n"
     << "| EKF | " << m4(e.rmse) << " | " << m4(e.p95) << " | " << m4(e.max) << " | " << f1(e.rate_hz)
     << " | 0.0057 |\n";
  const auto& eg = x.metrics(paper_gate, channel::kEkfState);
  const auto& el = x.metrics(no_latency, channel::kEkfState);
  const double u_on = uturn_max(r), u_off = uturn_max(no_latency), u_paper = uturn_max(paper_gate);
  md << "\n### Variants on the same recorded sensors\n\n| EKF variant | RMSE [m] | max at the U-turns [m] |\n"
     << "|---|---|---|\n"
     << "| Mahalanobis gate, latency compensation (tandem) | " << m4(e.rmse) << " | " << m4(u_on) << " |\n"
     << "| paper gate (eq. 18) | " << m4(eg.rmse) << " | " << m4(u_paper) << " |\n"
     << "| latency compensation off | " << m4(el.rmse) << " | " << m4(u_off) << " |\n"
     << "\nThe paper reports an EKF deviation of up to 0.05 m at the U-turn.\n";
  x.target("EKF RMSE <= 0.0057 m (the paper)", e.rmse <= 0.0057);
  x.target("EKF RMSE <= 0.6x raw ultrasonic", e.rmse <= 0.6 * u.rmse);
  x.target("wheel odometry RMSE >= 3x EKF", w.rmse >= 3 * e.rmse);
  x.target("EKF U-turn max < 0.05 m (the paper's deviation)", u_on < 0.05);
  x.target("latency compensation lowers the U-turn max", u_on < u_off);
  x.json() << ", \"uturn_max_m\": {\"tandem\": " << u_on << ", \"paper_gate\": " << u_paper
           << ", \"no_latency_compensation\": " << u_off << "}";
  const std::string gt = x.csv(r, "GROUND_TRUTH.csv"), ekf = x.csv(r, "EKF_STATE.csv"), us = x.csv(r, "ULTRASONIC.csv"),
                    odo = x.csv(r, "WHEEL_ODOMETRY.csv"), sig = x.csv(r, "EKF_SIGMA.csv");
  x.plot("dynamic_trajectory",
         "set title 'Fig. 13: trajectories in U'\nset xlabel 'x [m]'\nset ylabel 'y [m]'\nset size ratio -1\n"
         "set key outside right\nplot '" +
             gt + "' using 2:3 skip 1 with lines lw 3 lc rgb '#d62728' title 'ground truth', '" + us +
             "' using 2:3 skip 1 with points pt 7 ps 0.4 lc rgb '#2ca02c' title 'ultrasonic', '" + odo +
             "' using 2:3 skip 1 with lines dt 2 lw 2 lc rgb '#1f77b4' title 'wheel encoder', '" + ekf +
             "' using 2:3 skip 1 with lines lw 1.5 lc rgb '#9467bd' title 'EKF'",
         1000, 800);
  for (const auto& [axis, col, fig] : {std::tuple<const char*, int, const char*>{"x", 2, "14"}, {"y", 3, "15"}}) {
    const std::string c = std::to_string(col), s = std::to_string(col + 2);
    x.plot(std::string("dynamic_") + axis + "_time",
           std::string("set title 'Fig. ") + fig + ": " + axis + " against time, with the EKF 2-sigma band'\n" +
               "set xlabel 't [s]'\nset ylabel '" + axis + " [m]'\nset key outside right\nplot '" + sig +
               "' using 1:($" + c + "-2*$" + s + "):($" + c + "+2*$" + s +
               ") skip 1 with filledcurves fc rgb '#d8c8e8' title 'EKF ±2σ', '" + gt + "' using 1:" + c +
               " skip 1 with lines lw 2 lc rgb '#d62728' title 'ground truth', '" + us + "' using 1:" + c +
               " skip 1 with points pt 7 ps 0.4 lc rgb '#2ca02c' title 'ultrasonic', '" + odo + "' using 1:" + c +
               " skip 1 with lines dt 2 lc rgb '#1f77b4' title 'wheel encoder', '" + ekf + "' using 1:" + c +
               " skip 1 with lines lc rgb '#9467bd' title 'EKF'");
  }
  // running RMSE (Fig. 16): sqrt of the running mean of error^2
  auto running = [](const std::string& f, const std::string& title, const std::string& style) {
    return "'" + f + "' using 1:(s=s+$6**2, n=n+1, sqrt(s/n)) skip 1 with lines " + style + " title '" + title + "'";
  };
  x.plot("dynamic_rmse_time",
         "set title 'Fig. 16: RMSE against time (running)'\nset xlabel 't [s]'\n"
         "set ylabel 'RMSE [m]'\nset logscale y\nset key outside right\ns=0; n=0\nplot " +
             running(odo, "wheel encoder", "dt 2 lw 2 lc rgb '#1f77b4'") + ", s=0, n=0, " +
             running(us, "ultrasonic", "lw 2 lc rgb '#2ca02c'") + ", s=0, n=0, " +
             running(ekf, "EKF", "lw 2 lc rgb '#9467bd'"));
  x.plot("dynamic_cdf", "set title 'Fig. 10 (dynamic): error CDF per estimator'\n" +
                            cdf_plot({{odo, "wheel encoder"},
                                      {us, "ultrasonic"},
                                      {ekf, "EKF"},
                                      {x.csv(paper_gate, "EKF_STATE.csv"), "EKF, paper gate"},
                                      {x.csv(no_latency, "EKF_STATE.csv"), "EKF, no latency compensation"}},
                                     true));
  return x.finish("Dynamic path (Sect. 5.3, Figs. 13–16)",
                  "The robot drives the paper's lines and U-turns; wheel odometry, raw ultrasonic and the EKF "
                  "against ground truth, and the EKF's variants replayed over the same recorded sensors.");
}

ExperimentOutcome outliers(const ExperimentOptions& o, const std::string& dir) {
  Experiment x(o, dir);
  const std::vector<std::string> scene = {"ultrasonic.outlier_probability=0.1",
                                          "ultrasonic.outlier_min_m=0.2",
                                          "ultrasonic.outlier_max_m=0.6",
                                          "ultrasonic.stale_probability=0",
                                          "sim_world.script=figure_eight",
                                          "sim_world.start_pose=[0.8, -0.8, 0.0]",
                                          "sim_world.loop=true"};
  const Run& r = x.simulate("outliers", scene, 60, kBackupNodes);
  const Run& p = x.replay("outliers_paper_gate", r, {"ekf.gate.kind=paper"});
  auto& md = x.md();
  md << "\n## Outlier rejection (Fig. 12): 10 % of fixes 0.2–0.6 m off, figure-eight\n\n"
     << "| gate | outliers >= 0.1 m | rejected | good fixes (< 5 cm) | accepted | 5-10 cm off | rejected | EKF RMSE "
        "[m] "
        "|\n|---|---|---|---|---|---|---|---|\n";
  for (const Run* run : {&r, &p}) {
    // good: within ~7 sigma of the fixes' noise; 5-10 cm off are the simulated multipath's own
    // smaller outliers (one range 0.1-0.2 m long), listed apart: rejecting them is no fault
    int big = 0, big_rej = 0, good = 0, good_acc = 0, mid = 0, mid_rej = 0;
    for (const FixRow& f : run->extras.fixes) {
      if (f.verdict == Verdict::NotRunning || f.verdict == Verdict::Stale || f.verdict == Verdict::Late) continue;
      if (f.error >= 0.1) {
        ++big;
        big_rej += f.verdict == Verdict::Outlier;
      } else if (f.error >= 0.05) {
        ++mid;
        mid_rej += f.verdict == Verdict::Outlier;
      } else {
        ++good;
        good_acc += f.verdict == Verdict::Accepted;
      }
    }
    const bool mahal = run == &r;
    md << "| " << (mahal ? "Mahalanobis (tandem)" : "paper (eq. 18)") << " | " << big << " | " << big_rej << " | "
       << good << " | " << good_acc << " | " << mid << " | " << mid_rej << " | "
       << m4(x.metrics(*run, channel::kEkfState).rmse) << " |\n";
    const std::string g = mahal ? "Mahalanobis gate" : "paper gate";
    x.target(g + ": every outlier >= 0.1 m rejected", big > 0 && big_rej == big);
    x.target(g + ": >= 98 % of good fixes accepted", good > 0 && good_acc >= 0.98 * good);
  }
  const std::string f = x.csv(r, "FIX_VERDICTS.csv"), gt = x.csv(r, "GROUND_TRUTH.csv"),
                    ekf = x.csv(r, "EKF_STATE.csv");
  x.plot(
      "outliers_fixes",
      "set title 'Fig. 12: raw fixes, the outliers the EKF rejected, and the EKF'\nset xlabel 't [s]'\n"
      "set ylabel 'x [m]'\nset key outside right\nplot '" +
          gt + "' using 1:2 skip 1 with lines lw 2 lc rgb '#d62728' title 'ground truth', '" + f +
          "' using 1:($5==0 ? $2 : NaN) skip 1 with points pt 7 ps 0.5 lc rgb '#2ca02c' title 'fix accepted', '" + f +
          "' using 1:($5==1 ? $2 : NaN) skip 1 with points pt 2 ps 1.2 lw 2 lc rgb '#000000' title 'fix rejected', '" +
          ekf + "' using 1:2 skip 1 with lines lc rgb '#9467bd' title 'EKF'");
  x.plot("outliers_cdf",
         "set title 'error CDF with 10 % outliers'\n" + cdf_plot({{x.csv(r, "ULTRASONIC.csv"), "raw ultrasonic"},
                                                                  {ekf, "EKF, Mahalanobis gate"},
                                                                  {x.csv(p, "EKF_STATE.csv"), "EKF, paper gate"}},
                                                                 true));
  return x.finish("Outlier rejection (Sect. 4.1.2, Fig. 12)",
                  "Multipath-like outliers in 10 % of the ultrasonic fixes, on a figure-eight; both gates on the "
                  "same recorded fixes.");
}

// From t0 on: the largest EKF error; when, after the filter's first output, the error first
// fell below `below`; the error `probe_s` after that first output; and the p95 of the error from
// 1 s after the first fall below `below` on (the steady state).
struct Settling {
  double start_s = NAN, below_s = NAN, probe_m = NAN, peak_m = 0, steady_p95_m = NAN;
};
Settling settling_of(const std::string& ekf_csv, double t0, double below, double probe_s = 0.5) {
  std::ifstream in(ekf_csv);
  std::string line;
  std::getline(in, line);
  Settling s;
  std::vector<double> steady;
  while (std::getline(in, line)) {
    double t, xx, yy, gx, gy, err;
    if (std::sscanf(line.c_str(), "%lf,%lf,%lf,%lf,%lf,%lf", &t, &xx, &yy, &gx, &gy, &err) != 6 || t < t0) continue;
    if (std::isnan(s.start_s)) s.start_s = t;
    s.peak_m = std::max(s.peak_m, err);
    if (std::isnan(s.below_s) && err < below) s.below_s = t - s.start_s;
    if (std::isnan(s.probe_m) && t - s.start_s >= probe_s) s.probe_m = err;
    if (std::isfinite(s.below_s) && t - s.start_s >= s.below_s + 1) steady.push_back(err);
  }
  if (!steady.empty()) {
    std::sort(steady.begin(), steady.end());
    s.steady_p95_m = steady[static_cast<size_t>(0.95 * static_cast<double>(steady.size() - 1))];
  }
  return s;
}

ExperimentOutcome convergence(const ExperimentOptions& o, const std::string& dir) {
  Experiment x(o, dir);
  // Fig. 11 as in the paper's Matlab run: the filter starts 5 cm from the truth (a known start
  // given 5 cm off, sigma 5 cm) and the fixes pull it in. The restart confirmation is off so
  // that the estimate is visible from its first moment, as in the figure.
  const char* truth = "[0.8, -0.8, 0.0]";
  const Run& r =
      x.simulate("convergence",
                 {"sim_world.script=static", std::string("sim_world.start_pose=") + truth, "ekf.start.known=true",
                  "ekf.start.position=[0.85, -0.8]", "ekf.start.sigma_m=0.05", "ekf.confirm_fixes=0"},
                 12, kBackupNodes);
  // and a kidnap: the standing robot moved 5 cm at once at 8 s, with the real gate and its
  // re-acquisition (issue 2's figure: within 2 cm in <= 2 s)
  const double kidnap_s = 8;
  const Run& k = x.simulate("kidnap",
                            {"sim_world.script=static", std::string("sim_world.start_pose=") + truth,
                             "sim_world.kidnaps=[{time_s: 8.0, dx: 0.05, dy: 0.0}]"},
                            16, kBackupNodes);
  const Settling c = settling_of(x.csv(r, "EKF_STATE.csv"), 0, 0.01);
  const Settling kd = settling_of(x.csv(k, "EKF_STATE.csv"), kidnap_s, 0.02);
  auto s4 = [](double v) { return std::isfinite(v) ? m4(v) : std::string("never"); };
  x.md() << "\n## Convergence from a 5 cm initial error (Fig. 11)\n\n| | tandem | paper |\n|---|---|---|\n"
         << "| time from the filter's start until the error is < 1 cm [s] | " << s4(c.below_s) << " | ~0.5 |\n"
         << "| error 0.5 s after the start [m] | " << s4(c.probe_m) << " | < 0.01 (steady) |\n"
         << "| error at the start [m] | " << m4(c.peak_m) << " | 0.05 |\n"
         << "| steady state from then on: p95 error [m] | " << s4(c.steady_p95_m) << " | |\n"
         << "\nThe filter starts when its 2 s calibration ends (t = " << f1(c.start_s)
         << " s); the ultrasonic fixes come at 3.65 Hz with 0.1-0.2 s latency, so the first one lands 0.1-0.5 s "
            "after the start. A standing robot's steady state is below the fixes' own noise (their p95 "
         << s4(x.metrics(r, channel::kUltrasonic).p95)
         << " m here): it gets zero-velocity updates, so its position averages its fixes.\n"
         << "\n## A 5 cm kidnap of the standing robot\n\n| | tandem |\n|---|---|\n"
         << "| time from the kidnap until the error is < 2 cm [s] | " << s4(kd.below_s + (kd.start_s - kidnap_s))
         << " |\n"
         << "| largest error after the kidnap [m] | " << m4(kd.peak_m) << " |\n"
         << "| steady state from then on: p95 error [m] | " << s4(kd.steady_p95_m) << " |\n"
         << "\nA 5 cm jump is beyond the gate, so the first fixes after it are rejected until three agree on "
            "the new place (re-acquisition); the paper's Matlab run had no gate.\n";
  const double recovery = kd.below_s + (kd.start_s - kidnap_s);
  x.target("from a 5 cm initial error to < 1 cm within 0.5 s", c.below_s <= 0.5 && c.probe_m < 0.01);
  x.target("back within 2 cm within 2 s of a 5 cm kidnap", recovery <= 2.0);
  x.json() << ", \"convergence_s\": " << (std::isfinite(c.below_s) ? c.below_s : -1)
           << ", \"error_after_0_5_s_m\": " << (std::isfinite(c.probe_m) ? c.probe_m : -1)
           << ", \"kidnap_recovery_s\": " << (std::isfinite(recovery) ? recovery : -1)
           << ", \"kidnap_peak_error_m\": " << kd.peak_m;
  auto figure = [&](const Run& run, const std::string& stem, const std::string& title, double from, double to) {
    x.plot(stem, "set title '" + title + "'\nset xlabel 't [s]'\nset ylabel 'x [m]'\nset xrange [" + f1(from) + ":" +
                     f1(to) + "]\nset key outside right\nplot '" + x.csv(run, "EKF_SIGMA.csv") +
                     "' using 1:($2-2*$4):($2+2*$4) skip 1 with filledcurves fc rgb '#d8c8e8' title 'EKF ±2σ', '" +
                     x.csv(run, "GROUND_TRUTH.csv") +
                     "' using 1:2 skip 1 with lines lw 2 lc rgb '#d62728' title 'ground truth', '" +
                     x.csv(run, "FIX_VERDICTS.csv") +
                     "' using 1:2 skip 1 with points pt 7 ps 0.8 lc rgb '#2ca02c' title 'ultrasonic', '" +
                     x.csv(run, "EKF_STATE.csv") + "' using 1:2 skip 1 with lines lw 2 lc rgb '#9467bd' title 'EKF'");
  };
  const double cs = std::isfinite(c.start_s) ? c.start_s : 2;
  figure(r, "convergence", "Fig. 11: EKF from a 5 cm initial error", cs - 0.5, cs + 4);
  figure(k, "kidnap", "EKF after a 5 cm kidnap at t = 8 s", kidnap_s - 1, kidnap_s + 5);
  return x.finish("Convergence (Sect. 5.2, Fig. 11)",
                  "The EKF from a 5 cm initial error, as in the paper's simulation, and its way back after a 5 cm "
                  "kidnap.");
}

// The switching figures of a run with ROBOT_POSITION, beside the naive switch rebuilt on it.
const SwitchingMetrics& switching_of(const Run& r) {
  if (!r.report.switching) throw std::runtime_error(r.name + ": no ROBOT_POSITION to evaluate");
  return *r.report.switching;
}

ExperimentOutcome occlusion(const ExperimentOptions& o, const std::string& dir) {
  Experiment x(o, dir);
  // the profile's occlusions: the marker covered at 13 s (4 s) and 28 s (4.5 s), a one-frame
  // flicker at 20 s, the camera frozen at 37 s
  const Run& r = x.simulate("occlusion", {}, 45, kCellNodes);
  const SwitchingMetrics& sw = switching_of(r);
  auto& md = x.md();
  md << "\n## Occlusion: the marker covered in two phases, the switch to the EKF and back\n\n"
     << "| | tandem (ROBOT_POSITION) | naive switch (the paper's rule, rebuilt on the same log) |\n|---|---|---|\n";
  auto row = [&](const std::string& label, const std::function<std::string(const SwitchSeriesMetrics&)>& f) {
    md << "| " << label << " | " << f(sw.robot_position) << " | " << (sw.naive ? f(*sw.naive) : "–") << " |\n";
  };
  const char* names[] = {"NONE", "VISION", "EKF"};
  for (int k : {1, 2, 0})
    row(std::string(names[k]) + " share of time",
        [&](const SwitchSeriesMetrics& s) { return f1(100 * s.sources[k].share) + " %"; });
  for (int k : {1, 2})
    row(std::string(names[k]) + " RMSE [m]", [&](const SwitchSeriesMetrics& s) { return m4(s.sources[k].rmse); });
  row("RMSE, all but NONE [m]", [&](const SwitchSeriesMetrics& s) { return m4(s.rmse); });
  row("switches", [&](const SwitchSeriesMetrics& s) { return std::to_string(s.switches); });
  row("largest step at a switch [m]", [&](const SwitchSeriesMetrics& s) { return m4(s.at_switch.step_m); });
  row("largest step within 0.5 s after [m]", [&](const SwitchSeriesMetrics& s) { return m4(s.after_switch.step_m); });
  const auto& vis = x.metrics(r, channel::kMarkerDetection);
  md << "\nVision alone (MARKER_DETECTION while detected): RMSE " << m4(vis.rmse) << " m (the paper: 0.015 m).\n";
  const double step = sw.robot_position.at_switch.step_m;
  x.target("largest step at a switch < 2 mm", std::isfinite(step) && step < 0.002);
  if (sw.naive)
    x.target("jump-free switch beats the naive one at the handover",
             std::isfinite(step) && step <= sw.naive->at_switch.step_m);
  x.target("every phase switched (>= 4 source changes)", sw.robot_position.switches >= 4);
  const std::string rp = x.csv(r, "ROBOT_POSITION.csv"), gt = x.csv(r, "GROUND_TRUTH.csv"),
                    nv = x.csv(r, "NAIVE_SWITCH.csv");
  x.plot("occlusion_x_time", source_bands_plot(rp, gt));
  x.plot("occlusion_error",
         "set title 'position error: jump-free switch against the naive switch'\nset xlabel 't [s]'\n"
         "set ylabel 'x-y error [m] (below 10 µm drawn at 10 µm)'\nset logscale y\nset format y '%g'\nset key outside "
         "right\nplot '" +
             nv + "' using 1:($6 > 1e-5 ? $6 : 1e-5) skip 1 with lines lc rgb '#ff7f0e' title 'naive switch', '" + rp +
             "' using 1:($6 > 1e-5 ? $6 : 1e-5) skip 1 with lines lc rgb '#1f77b4' title 'ROBOT_POSITION'");
  return x.finish("Occlusion and switching (Sect. 4.2, 5.3)",
                  "The whole cell with the eye-in-hand camera; the marker is covered twice, flickers once and the "
                  "camera freezes. ROBOT_POSITION against the paper's naive switch rebuilt on the same log.");
}

ExperimentOutcome interaction(const ExperimentOptions& o, const std::string& dir) {
  Experiment x(o, dir);
  auto& md = x.md();
  md << "\n## The interaction mode past the two-link arm (Figs. 2–3)\n\n| direction | modes in order | first STOP at "
        "d_rel [m] |\n"
     << "|---|---|---|\n";
  for (const char* direction : {"vertical", "horizontal"}) {
    const InteractionRun r = run_interaction_figure(direction);
    const std::string csv = dir + "/interaction_" + direction + ".csv";
    write_csv(r, csv);
    std::string order;
    arm_control::Mode last = arm_control::Mode::Failsafe;
    bool first = true;
    double stop_d = std::nan("");
    for (const auto& smp : r.samples) {
      if (first || smp.mode != last) order += std::string(first ? "" : " → ") + arm_control::to_string(smp.mode);
      if (smp.mode == arm_control::Mode::Stop && std::isnan(stop_d)) stop_d = smp.d_rel;
      last = smp.mode;
      first = false;
    }
    md << "| " << direction << " | " << order << " | " << m4(stop_d) << " |\n";
    x.target(std::string(direction) + ": both stop at d_rel <= d_stop (" + m4(r.params.d_stop_m) + " m)",
             std::isfinite(stop_d) && stop_d <= r.params.d_stop_m + 1e-9);
    x.plot(std::string("interaction_") + direction,
           "set title 'Figs. 2-3, " + std::string(direction) +
               ": interaction mode and d_rel'\nset xlabel 't [s]'\nset ylabel 'd_rel [m]'\nset y2label 'mode'\n"
               "set y2range [-0.5:5.5]\nset y2tics ('OUT' 0, 'APPR' 1, 'STOP' 2, 'FAIL' 3, 'WDRAW' 4, 'FEED' 5)\n"
               "set key outside right\nplot '" +
               csv + "' using 1:7 skip 1 with lines lw 2 lc rgb '#1f77b4' title 'd_rel', '" + csv +
               "' using 1:6 skip 1 axes x1y2 with steps lw 2 lc rgb '#2ca02c' title 'mode', " + m4(r.params.d_stop_m) +
               " with lines dt 2 lc rgb '#7f7f7f' title 'd_stop'");
  }
  return x.finish("Interaction mode (Sect. 3.1, Figs. 2–3)",
                  "A point passes the planar two-link arm vertically and horizontally at 0.1 m/s; the same "
                  "InteractionController as the arm_control service decides the mode from d_rel (eq. 1).");
}

ExperimentOutcome feeding(const ExperimentOptions& o, const std::string& dir) {
  Experiment x(o, dir);
  const double seconds = 36;  // three grasp cycles of each kind
  const Run& stop = x.simulate("feeding_stop", {"arm_control.feeding=stop"}, seconds, kCellNodes);
  const Run& ride = x.simulate("feeding_non_stop", {"arm_control.feeding=non_stop"}, seconds, kCellNodes);
  const InteractionCycles cs = interaction_cycles(stop.log), cn = interaction_cycles(ride.log);
  auto& md = x.md();
  md << "\n## Grasp cycles in " << f1(seconds) << " s: stop (the paper) against non-stop feeding\n\n"
     << "| | stop | non-stop |\n|---|---|---|\n"
     << "| grasp cycles | " << cs.grasps << " | " << cn.grasps << " |\n"
     << "| robot path driven [m] | " << m4(cs.robot_path_m) << " | " << m4(cn.robot_path_m) << " |\n";
  const char* names[] = {"OUT_OF_SCOPE", "APPROACH", "STOP", "FAILSAFE", "WITHDRAW", "FEED"};
  for (int k = 0; k < 6; ++k)
    md << "| time in " << names[k] << " [s] | " << f1(cs.mode_s.count(k) ? cs.mode_s.at(k) : 0.0) << " | "
       << f1(cn.mode_s.count(k) ? cn.mode_s.at(k) : 0.0) << " |\n";
  x.target("stop feeding completes grasp cycles", cs.grasps >= 1);
  x.target("non-stop feeding completes grasp cycles", cn.grasps >= 1);
  x.target("non-stop feeding drives the robot further in the same time", cn.robot_path_m > cs.robot_path_m);
  x.json() << ", \"grasps\": {\"stop\": " << cs.grasps << ", \"non_stop\": " << cn.grasps
           << "}, \"robot_path_m\": {\"stop\": " << cs.robot_path_m << ", \"non_stop\": " << cn.robot_path_m << "}";
  x.plot("feeding_modes",
         "set title 'interaction mode and d_rel, stop against non-stop feeding'\nset xlabel 't [s]'\n"
         "set ylabel 'd_rel [m]'\nset y2label 'mode'\nset y2range [-0.5:5.5]\n"
         "set y2tics ('OUT' 0, 'APPR' 1, 'STOP' 2, 'FAIL' 3, 'WDRAW' 4, 'FEED' 5)\nset key outside right\nplot '" +
             x.csv(stop, "INTERACTION.csv") + "' using 1:3 skip 1 with lines lc rgb '#1f77b4' title 'd_rel, stop', '" +
             x.csv(ride, "INTERACTION.csv") +
             "' using 1:3 skip 1 with lines lc rgb '#ff7f0e' title 'd_rel, non-stop', '" +
             x.csv(stop, "INTERACTION.csv") +
             "' using 1:2 skip 1 axes x1y2 with steps lw 2 lc rgb '#1f77b4' title 'mode, stop', '" +
             x.csv(ride, "INTERACTION.csv") +
             "' using 1:2 skip 1 axes x1y2 with steps lw 2 dt 2 lc rgb '#ff7f0e' title 'mode, non-stop'");
  x.plot("feeding_trajectory",
         "set title 'robot and end-effector, stop feeding'\nset xlabel 'x [m]'\nset ylabel 'y [m]'\nset size ratio -1\n"
         "set key outside right\nplot '" +
             x.csv(stop, "GROUND_TRUTH.csv") + "' using 2:3 skip 1 with lines lw 2 lc rgb '#d62728' title 'robot', '" +
             x.csv(stop, "ARM_STATE.csv") + "' using 2:3 skip 1 with lines lc rgb '#bcbd22' title 'end-effector'",
         1000, 800);
  return x.finish("Feeding: the whole cell's grasp cycles (Sect. 3.1)",
                  "The whole cell with the arm following the robot; the paper's stop-for-the-grasp against "
                  "non-stop feeding, where the arm rides along and the robot drives on.");
}

// ---------------------------------------------------------------------------------------------
// Any log: what it holds, and every figure the log allows.

struct Agreement {
  int64_t pairs = 0;
  double median = std::nan(""), p95 = std::nan(""), max = std::nan("");
};

// EKF against vision while both are present: each detection beside the EKF sample nearest in
// time (within 10 ms), from the eval CSVs (t_s, x, y first).
Agreement ekf_vision_agreement(const std::string& ekf_csv, const std::string& vision_csv) {
  auto load = [](const std::string& f) {
    std::vector<std::array<double, 3>> v;
    std::ifstream in(f);
    std::string line;
    std::getline(in, line);
    while (std::getline(in, line)) {
      double t, x, y;
      if (std::sscanf(line.c_str(), "%lf,%lf,%lf", &t, &x, &y) == 3 && std::isfinite(x)) v.push_back({t, x, y});
    }
    return v;
  };
  const auto ekf = load(ekf_csv), vis = load(vision_csv);
  std::vector<double> d;
  for (const auto& m : vis) {
    auto it = std::lower_bound(ekf.begin(), ekf.end(), m[0],
                               [](const std::array<double, 3>& a, double t) { return a[0] < t; });
    const std::array<double, 3>* best = nullptr;
    for (auto c : {it, it == ekf.begin() ? it : it - 1})
      if (c != ekf.end() && (!best || std::fabs((*c)[0] - m[0]) < std::fabs((*best)[0] - m[0]))) best = &*c;
    if (best && std::fabs((*best)[0] - m[0]) <= 0.010) d.push_back(std::hypot((*best)[1] - m[1], (*best)[2] - m[2]));
  }
  Agreement a;
  a.pairs = static_cast<int64_t>(d.size());
  if (d.empty()) return a;
  std::sort(d.begin(), d.end());
  a.median = d[d.size() / 2];
  a.p95 = d[std::min(d.size() - 1, static_cast<size_t>(0.95 * static_cast<double>(d.size())))];
  a.max = d.back();
  return a;
}

ExperimentOutcome report_of_log(const std::string& log, const std::string& dir) {
  ExperimentOptions o;
  o.name = "report";
  Experiment x(o, dir);
  const LogInfo info = log_info(log);
  const Run& r = x.adopt(fs::path(log).stem().string(), log);
  auto& md = x.md();
  md << "\n## What the log holds\n\n```\n" << to_text(info) << "```\n";
  if (info.read.damaged())
    x.target("the log is complete (" + std::to_string(info.read.bytes_skipped) + " bytes skipped)", false);
  const bool gt = r.report.has_ground_truth;
  auto has = [&](const char* ch) {
    const ChannelMetrics* m = r.report.find(ch);
    return m && m->count > 0;
  };
  if (gt) {
    md << "\n## Errors against GROUND_TRUTH (x-y)\n\n```\n" << to_table(r.report) << "```\n";
    std::string traj =
        "'" + x.csv(r, "GROUND_TRUTH.csv") + "' using 2:3 skip 1 with lines lw 3 lc rgb '#d62728' title 'ground truth'";
    std::string err;
    std::vector<std::pair<std::string, std::string>> cdf;
    for (const auto& c : r.report.channels) {
      if (c.count == 0 || c.channel == "NAIVE_SWITCH") continue;
      const std::string f = x.csv(r, c.channel + ".csv");
      traj += ", '" + f + "' using 2:3 skip 1 with lines title '" + c.channel + "'";
      err += std::string(err.empty() ? "" : ", ") + "'" + f +
             "' using 1:($6 > 1e-5 ? $6 : 1e-5) skip 1 with lines title '" + c.channel + "'";
      cdf.push_back({f, c.channel});
    }
    x.plot("trajectory",
           "set title 'trajectories in U'\nset xlabel 'x [m]'\nset ylabel 'y [m]'\nset size ratio -1\n"
           "set key outside right\nplot " +
               traj,
           1000, 800);
    if (!err.empty()) {
      x.plot("errors",
             "set title 'x-y error against ground truth'\nset xlabel 't [s]'\nset ylabel 'error [m]'\n"
             "set logscale y\nset format y '%g'\nset key outside right\nplot " +
                 err);
      x.plot("error_cdf", "set title 'error CDF per estimate channel'\n" + cdf_plot(cdf, true));
    }
  } else {
    md << "\n## Without GROUND_TRUTH\n\nNo error figures (a live or hardware recording); counts and rates:\n\n```\n"
       << to_table(r.report) << "```\n";
  }
  if (has(channel::kEkfState) && has(channel::kMarkerDetection)) {
    const Agreement a = ekf_vision_agreement(x.csv(r, "EKF_STATE.csv"), x.csv(r, "MARKER_DETECTION.csv"));
    md << "\n## EKF against vision while both are present\n\n| pairs (within 10 ms) | median [m] | p95 [m] | max [m] "
          "|\n"
       << "|---|---|---|---|\n| " << a.pairs << " | " << m4(a.median) << " | " << m4(a.p95) << " | " << m4(a.max)
       << " |\n";
    x.json() << ", \"ekf_vision_agreement\": {\"pairs\": " << a.pairs
             << ", \"median_m\": " << (std::isfinite(a.median) ? a.median : -1) << "}";
  }
  if (r.report.switching) {
    const SwitchSeriesMetrics& s = r.report.switching->robot_position;
    md << "\n## Switching (ROBOT_POSITION)\n\n| source | share of time | RMSE [m] |\n|---|---|---|\n";
    const char* names[] = {"NONE", "VISION", "EKF"};
    for (int k : {1, 2, 0})
      md << "| " << names[k] << " | " << f1(100 * s.sources[k].share) << " % | " << m4(s.sources[k].rmse) << " |\n";
    md << "\n" << s.switches << " switches; largest step at a switch " << m4(s.at_switch.step_m) << " m. Events:\n\n";
    for (const auto& e : s.events)
      md << "- " << f1(e.at_s) << " s: " << names[e.from] << " → " << names[e.to] << " (step " << m4(e.step_m)
         << " m)\n";
    const std::string rp = x.csv(r, "ROBOT_POSITION.csv");
    x.plot("source_x_time", source_bands_plot(rp, gt ? x.csv(r, "GROUND_TRUTH.csv") : std::string()));
  }
  if (fs::exists(x.csv(r, "INTERACTION.csv"))) {
    const InteractionCycles c = interaction_cycles(r.log);
    md << "\n## Interaction\n\n" << c.grasps << " grasp cycles.\n\n| mode | time [s] |\n|---|---|\n";
    const char* names[] = {"OUT_OF_SCOPE", "APPROACH", "STOP", "FAILSAFE", "WITHDRAW", "FEED"};
    for (const auto& [k, t] : c.mode_s) md << "| " << (k >= 0 && k < 6 ? names[k] : "?") << " | " << f1(t) << " |\n";
    const std::string f = x.csv(r, "INTERACTION.csv");
    x.plot("interaction",
           "set title 'interaction mode and d_rel'\nset xlabel 't [s]'\nset ylabel 'd_rel [m]'\n"
           "set y2label 'mode'\nset y2range [-0.5:5.5]\n"
           "set y2tics ('OUT' 0, 'APPR' 1, 'STOP' 2, 'FAIL' 3, 'WDRAW' 4, 'FEED' 5)\n"
           "set key outside right\nplot '" +
               f + "' using 1:3 skip 1 with lines title 'd_rel', '" + f +
               "' using 1:2 skip 1 axes x1y2 with steps lw 2 title 'mode'");
  }
  return x.finish("Report of " + fs::path(log).filename().string(),
                  "`" + log +
                      "`, analysed by `tandem report` (times in s after the first GROUND_TRUTH, or the first "
                      "estimate without it).");
}

using Runner = std::function<ExperimentOutcome(const ExperimentOptions&, const std::string&)>;
const std::vector<std::tuple<std::string, std::string, Runner>>& table() {
  static const std::vector<std::tuple<std::string, std::string, Runner>> t = {
      {"static", "P1-P4 standing, 10 000-sample calibration: Table 1, Fig. 10", static_points},
      {"convergence", "from a 5 cm error: Fig. 11", convergence},
      {"outliers", "10 % outliers on a figure-eight, both gates: Fig. 12", outliers},
      {"dynamic", "lines and U-turns; gates and latency compensation compared: Figs. 13-16", dynamic_path},
      {"occlusion", "the marker covered in two phases: the switch to the EKF and back, beside the naive switch",
       occlusion},
      {"interaction", "the interaction mode past the two-link arm: Figs. 2-3", interaction},
      {"feeding", "the whole cell's grasp cycles, stop against non-stop feeding", feeding},
  };
  return t;
}

}  // namespace

const std::vector<std::string>& experiment_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> n;
    for (const auto& e : table()) n.push_back(std::get<0>(e));
    return n;
  }();
  return names;
}

std::string describe_experiments() {
  std::ostringstream o;
  for (const auto& e : table())
    o << "  " << std::get<0>(e) << std::string(14 - std::get<0>(e).size(), ' ') << std::get<1>(e) << "\n";
  return o.str();
}

ExperimentOutcome report_log(const std::string& log, const std::string& out_dir) {
  const std::string dir = out_dir;
  if (fs::exists(dir) && !fs::is_empty(dir))
    throw std::runtime_error(dir + " exists and is not empty: not overwritten (choose another --out)");
  fs::create_directories(dir);
  return report_of_log(log, dir);
}

InteractionCycles interaction_cycles(const std::string& log) {
  InteractionCycles c;
  Utime last_t = 0;
  int last_mode = -1;
  bool have_gt = false;
  double gx = 0, gy = 0;
  // time in each mode before the first GROUND_TRUTH (live, arm_control runs before sim_world
  // starts): counted only in a log without GROUND_TRUTH
  std::map<int, double> before_gt;
  read_log(log, [&](const LogEvent& e) {
    if (e.channel == channel::kInteraction) {
      interaction_t m{};
      if (!decode_bounded(m, e.data.data(), e.data.size())) return;
      ++c.messages;
      if (last_mode >= 0) (have_gt ? c.mode_s : before_gt)[last_mode] += to_seconds(m.utime - last_t);
      if (m.mode == static_cast<int>(arm_control::Mode::Stop) && std::isnan(c.first_stop_d_rel))
        c.first_stop_d_rel = m.relative_distance;
      last_t = m.utime;
      last_mode = m.mode;
      c.grasps = m.grasps;
    } else if (e.channel == channel::kGroundTruth) {
      pose_t g{};
      if (!decode_bounded(g, e.data.data(), e.data.size())) return;
      if (have_gt) c.robot_path_m += std::hypot(g.position[0] - gx, g.position[1] - gy);
      if (!have_gt && last_mode >= 0 && g.utime > last_t) {
        before_gt[last_mode] += to_seconds(g.utime - last_t);  // the mode's time until the scenario starts
        last_t = g.utime;
      }
      gx = g.position[0];
      gy = g.position[1];
      have_gt = true;
    }
  });
  if (!have_gt)
    for (const auto& [mode, s] : before_gt) c.mode_s[mode] += s;
  return c;
}

std::vector<std::string> seed_overrides(uint64_t seed) {
  if (seed == 1) return {};
  return {"imu.seed=" + std::to_string(seed * 1000 + 11), "ultrasonic.seed=" + std::to_string(seed * 1000 + 22),
          "camera.render.seed=" + std::to_string(seed * 1000 + 33)};
}

ExperimentOutcome run_experiment(const ExperimentOptions& o) {
  for (const auto& e : table()) {
    if (std::get<0>(e) != o.name) continue;
    const std::string dir = (fs::path(o.out_dir) / o.name).string();
    if (fs::exists(dir) && !fs::is_empty(dir))
      throw std::runtime_error(dir + " exists and is not empty: not overwritten (choose another --out)");
    fs::create_directories(dir);
    return std::get<2>(e)(o, dir);
  }
  std::string known;
  for (const auto& n : experiment_names()) known += " " + n;
  throw std::runtime_error("unknown experiment '" + o.name + "' (known:" + known + ")");
}

}  // namespace tandem
