#include "regression.hpp"

#include "evaluation.hpp"
#include "experiments.hpp"
#include "offline.hpp"

#include <tandem/channels.hpp>

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace tandem {
namespace {

namespace fs = std::filesystem;

std::string trim(const std::string& s) {
  const auto a = s.find_first_not_of(" \t\r");
  if (a == std::string::npos) return "";
  const auto b = s.find_last_not_of(" \t\r");
  return s.substr(a, b - a + 1);
}

// "# replay: x" -> "x" when the line starts with "# replay:"
bool header_field(const std::string& line, const std::string& name, std::string* value) {
  const std::string prefix = "# " + name + ":";
  if (line.compare(0, prefix.size(), prefix) != 0) return false;
  *value = trim(line.substr(prefix.size()));
  return true;
}

bool parse_number(const std::string& s, double* v) {
  if (s == "nan") {
    *v = std::nan("");
    return true;
  }
  char* end = nullptr;
  *v = std::strtod(s.c_str(), &end);
  return end && *end == '\0' && !s.empty() && std::isfinite(*v);
}

void add_series(std::map<std::string, double>& m, const std::string& prefix, const SwitchSeriesMetrics& s) {
  m[prefix + ".switches"] = static_cast<double>(s.switches);
  m[prefix + ".step_at_switch"] = s.at_switch.step_m;
  m[prefix + ".step_after_switch"] = s.after_switch.step_m;
  const char* names[] = {"none", "vision", "ekf"};
  for (int k = 0; k < 3; ++k) {
    m[prefix + "." + names[k] + "_share"] = s.sources[static_cast<size_t>(k)].share;
    if (k > 0) m[prefix + "." + names[k] + "_rmse"] = s.sources[static_cast<size_t>(k)].rmse;
  }
}

bool within(double got, const ExpectedMetric& e) {
  if (std::isnan(e.expected)) return std::isnan(got);
  if (!std::isfinite(got)) return false;
  // plus what writing the expected value with 6 significant digits may have rounded off
  return std::fabs(got - e.expected) <= e.tolerance + 5e-6 * std::fabs(e.expected) + 1e-12;
}

}  // namespace

int LogCheck::failed() const {
  return static_cast<int>(std::count_if(checks.begin(), checks.end(), [](const MetricCheck& c) { return !c.ok; }));
}

std::string format_metric(double v) {
  if (std::isnan(v)) return "nan";
  char b[40];
  if (std::fabs(v) < 1e15 && v == std::floor(v))
    std::snprintf(b, sizeof b, "%lld", static_cast<long long>(v));
  else
    std::snprintf(b, sizeof b, "%.6g", v);
  return b;
}

ExpectedFile read_expected(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw std::runtime_error("cannot read " + path);
  ExpectedFile x;
  x.path = path;
  std::string line;
  bool have_nodes = false;
  while (std::getline(f, line)) {
    x.lines.push_back(line);
    const std::string where = path + ":" + std::to_string(x.lines.size());
    std::string value;
    if (header_field(line, "replay", &value)) {
      if (value.empty()) throw std::runtime_error(where + ": '# replay:' names no nodes");
      x.nodes = value;
      have_nodes = true;
      continue;
    }
    if (header_field(line, "set", &value)) {
      if (value.find('=') == std::string::npos) throw std::runtime_error(where + ": '# set:' needs section.key=value");
      x.overrides.push_back(value);
      continue;
    }
    if (trim(line).empty() || trim(line)[0] == '#') continue;
    std::istringstream ss(line);
    ExpectedMetric m;
    std::string expected, rest;
    if (!(ss >> m.key >> expected >> m.tolerance_text) || (ss >> rest) || m.key.find('.') == std::string::npos ||
        !parse_number(expected, &m.expected) || !parse_number(m.tolerance_text, &m.tolerance) ||
        !(m.tolerance >= 0))  // NaN is no tolerance
      throw std::runtime_error(where + ": not 'CHANNEL.metric expected tolerance': " + line);
    x.metric_line.push_back(static_cast<int>(x.lines.size()) - 1);
    x.metrics.push_back(m);
  }
  if (!have_nodes) throw std::runtime_error(path + ": no '# replay: NODES' line (the nodes to replay the log through)");
  if (x.metrics.empty()) throw std::runtime_error(path + ": no metric lines");
  return x;
}

std::map<std::string, double> regression_metrics(const std::string& log) {
  const EvalReport r = evaluate_log(log);
  std::map<std::string, double> m;
  for (const ChannelMetrics& c : r.channels) {
    if (c.count == 0) continue;
    const std::string p = c.channel + ".";
    m[p + "count"] = static_cast<double>(c.count);
    m[p + "rate_hz"] = c.rate_hz;
    for (const auto& [name, v] : {std::pair<const char*, double>{"rmse", c.rmse},
                                  {"p50", c.p50},
                                  {"p95", c.p95},
                                  {"std", c.std},
                                  {"max", c.max}})
      m[p + name] = r.has_ground_truth ? v : std::nan("");
    for (const auto& [name, v] : c.extra) m[p + name] = static_cast<double>(v);
  }
  if (r.switching) {
    add_series(m, channel::kRobotPosition, r.switching->robot_position);
    m[std::string(channel::kRobotPosition) + ".switches_reported"] =
        static_cast<double>(r.switching->switches_reported);
    if (r.switching->naive) add_series(m, "NAIVE_SWITCH", *r.switching->naive);
  }
  const InteractionCycles c = interaction_cycles(log);
  if (c.messages > 0) {
    const std::string p = std::string(channel::kInteraction) + ".";
    m[p + "count"] = static_cast<double>(c.messages);
    m[p + "grasps"] = c.grasps;
    m[p + "first_stop_d_rel"] = c.first_stop_d_rel;
    const char* modes[] = {"out_of_scope", "approach", "stop", "failsafe", "withdraw", "feed"};
    for (int k = 0; k < 6; ++k) m[p + modes[k] + "_s"] = c.mode_s.count(k) ? c.mode_s.at(k) : 0.0;
  }
  return m;
}

LogCheck check_log(const std::string& log, const std::string& config, const std::vector<std::string>& extra_overrides) {
  LogCheck out;
  out.log = log;
  out.expected_path = (fs::path(log).parent_path() / fs::path(log).stem()).string() + ".expected";
  if (!fs::exists(out.expected_path))
    throw std::runtime_error(log + " has no " + out.expected_path + " (every log in logs/ needs its expected metrics)");
  const ExpectedFile x = read_expected(out.expected_path);
  out.nodes = x.nodes;
  const auto t0 = std::chrono::steady_clock::now();
  ReplayOptions o;
  o.in = log;
  o.out = (fs::temp_directory_path() /
           ("tandem_regress_" + std::to_string(::getpid()) + "_" + fs::path(log).stem().string() + ".lcm"))
              .string();
  o.config = config;
  o.overrides = x.overrides;
  o.overrides.insert(o.overrides.end(), extra_overrides.begin(), extra_overrides.end());
  o.nodes = x.nodes;
  std::map<std::string, double> got;
  try {
    const ReplaySummary s = replay_log(o);
    if (s.events_in == 0) throw std::runtime_error(log + " holds no events");
    if (s.read.damaged())
      throw std::runtime_error(log + " is damaged (" + std::to_string(s.read.bytes_skipped) +
                               " bytes skipped): re-record it");
    got = regression_metrics(o.out);
  } catch (const ConfigError& e) {
    // the settings come from the .expected's "# set:" lines and --set: say where to look
    fs::remove(o.out);
    throw ConfigError(out.expected_path + " (its '# set:' lines) or --set: " + e.what());
  } catch (...) {
    fs::remove(o.out);
    throw;
  }
  fs::remove(o.out);
  out.replay_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  for (const ExpectedMetric& e : x.metrics) {
    MetricCheck c;
    c.metric = e;
    const auto it = got.find(e.key);
    c.present = it != got.end();
    c.got = c.present ? it->second : std::nan("");
    c.ok = c.present && within(c.got, e);
    out.checks.push_back(c);
  }
  return out;
}

int update_expected(const LogCheck& check) {
  ExpectedFile x = read_expected(check.expected_path);
  int changed = 0;
  for (size_t k = 0; k < x.metrics.size() && k < check.checks.size(); ++k) {
    const ExpectedMetric& e = x.metrics[k];
    if (!check.checks[k].present)
      throw std::runtime_error(x.path + ": the replay gives no " + e.key + ": not updated (a misspelt metric?)");
    const std::string v = format_metric(check.checks[k].got);
    if (v != format_metric(e.expected)) ++changed;
    x.lines[static_cast<size_t>(x.metric_line[k])] = e.key + " " + v + " " + e.tolerance_text;
  }
  const std::string tmp = x.path + ".partial";
  {
    std::ofstream f(tmp);
    for (const auto& l : x.lines) f << l << "\n";
    if (!f) throw std::runtime_error("cannot write " + tmp);
  }
  fs::rename(tmp, x.path);
  return changed;
}

std::string to_table(const LogCheck& check) {
  std::ostringstream o;
  char b[256];
  std::snprintf(b, sizeof b, "%s: replayed through %s (%.2f s), %d of %zu metrics outside tolerance\n",
                check.log.c_str(), check.nodes.c_str(), check.replay_s, check.failed(), check.checks.size());
  o << b;
  std::snprintf(b, sizeof b, "  %-36s %14s %14s %12s  %s\n", "metric", "expected", "got", "tolerance", "");
  o << b;
  for (const MetricCheck& c : check.checks) {
    std::snprintf(b, sizeof b, "  %-36s %14s %14s %12s  %s\n", c.metric.key.c_str(),
                  format_metric(c.metric.expected).c_str(), c.present ? format_metric(c.got).c_str() : "missing",
                  c.metric.tolerance_text.c_str(), c.ok ? "ok" : "FAIL");
    o << b;
  }
  return o.str();
}

}  // namespace tandem
