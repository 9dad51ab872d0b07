// tandem_bus_latency: live-bus latency from publishing an EKF_STATE to receiving its answer
// (ROBOT_POSITION from the switcher, same utime), beside the same hop through tandem_bus_relay,
// with the camera's 30 fps raw frames on the same bus. Default: alternating rounds, one process at
// a time. --paired runs both at once with EKF_STATE ticks alternating between them, so the
// machine's drift (seconds long on a shared VM) hits both alike; --stand-in (the relay in the
// switcher's place) shows the noise floor. --chain measures IMU -> ARM_COMMAND through ekf,
// switcher and arm_control instead (chain_latency.cpp). A benchmark: it prints figures and fails
// only when the process under test cannot be run or never answers.
#include "bus_latency.hpp"

#include <tandem/channels.hpp>
#include <tandem/ekf_state_t.hpp>
#include <tandem/marker_detection_t.hpp>
#include <tandem/robot_position_t.hpp>
#include <tandem/time.hpp>

#include <lcm/lcm-cpp.hpp>

#include <tandem/cli.hpp>

#include <CLI/CLI.hpp>

#include <sched.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace {

using namespace tandem::bench;
using tandem::Utime;
using tandem::wall_utime;

// A process under test: argv, the channels it listens and answers on, how to read the answer's utime.
using UtimeReader = bool (*)(const lcm::ReceiveBuffer*, Utime&);
template <class T>
bool read_utime(const lcm::ReceiveBuffer* rbuf, Utime& utime) {
  T msg;
  if (msg.decode(rbuf->data, 0, rbuf->data_size) < 0) return false;
  utime = msg.utime;
  return true;
}
struct Mode {
  std::string name;
  std::vector<std::string> argv;
  std::string input_channel, answer_channel;
  UtimeReader reader;
};

// Every EKF_STATE sent, in utime order (utimes strictly increase), and its first answer.
struct Sample {
  Utime utime;
  Clock::time_point sent, answered;
  bool measured, has_answer = false;
};
class Ledger {
 public:
  void sent(Utime utime, Clock::time_point t, bool measured) {
    std::lock_guard<std::mutex> lock(m_);
    samples_.push_back({utime, t, {}, measured});
  }
  void answered(Utime utime, Clock::time_point t) {
    std::lock_guard<std::mutex> lock(m_);
    auto it =
        std::lower_bound(samples_.begin(), samples_.end(), utime, [](const Sample& s, Utime u) { return s.utime < u; });
    if (it == samples_.end() || it->utime != utime) {
      ++unmatched_;
    } else if (it->has_answer) {
      ++duplicates_;
    } else {
      it->answered = t;
      it->has_answer = true;
      ++answers_;
    }
  }
  size_t answers() const { return answers_; }
  size_t unmatched() const { return unmatched_; }
  size_t duplicates() const { return duplicates_; }
  std::vector<Sample> samples() {
    std::lock_guard<std::mutex> lock(m_);
    return samples_;
  }

 private:
  std::mutex m_;
  std::vector<Sample> samples_;
  std::atomic<size_t> answers_{0}, unmatched_{0}, duplicates_{0};
};

// The answers of one process: the receive instant, taken first, into its ledger.
struct Route {
  UtimeReader reader;
  Ledger& ledger;
  std::atomic<size_t> undecodable{0};
  void on_message(const lcm::ReceiveBuffer* rbuf, const std::string&) {
    const auto t = Clock::now();
    Utime utime = 0;
    if (reader(rbuf, utime)) {
      ledger.answered(utime, t);
    } else {
      ++undecodable;
    }
  }
};

// A RUNNING EKF state on a slow circle; MARKER_DETECTION agrees with it within millimetres.
tandem::ekf_state_t ekf_state(Utime utime, double t) {
  tandem::ekf_state_t m{};
  const double w = 0.3, r = 0.3;
  m.utime = utime;
  m.status = tandem::ekf_state_t::RUNNING;
  m.state[0] = 0.8 + r * std::cos(w * t);
  m.state[1] = -0.8 + r * std::sin(w * t);
  m.state[2] = -r * w * std::sin(w * t);
  m.state[3] = r * w * std::cos(w * t);
  for (size_t i = 0; i < 4; ++i) m.covariance[i * 5] = 1e-4;
  m.last_fix_utime = utime - 100000;  // a fix 0.1 s ago: recent, as at ~3.65 Hz
  m.fixes_accepted = static_cast<int32_t>(t * 3.65);
  return m;
}
tandem::marker_detection_t marker(Utime utime, const tandem::ekf_state_t& ekf) {
  tandem::marker_detection_t m{};
  m.utime = utime;
  m.detected = true;
  m.marker_id = 1;
  const double c[4][2] = {{300, 220}, {340, 220}, {340, 260}, {300, 260}};
  for (int i = 0; i < 4; ++i) m.corners[i][0] = c[i][0], m.corners[i][1] = c[i][1];
  m.position_camera[2] = 1.81;
  m.orientation_camera[1] = 1.0;
  m.position[0] = ekf.state[0] + 0.002;
  m.position[1] = ekf.state[1] - 0.001;
  m.reprojection_error_px = 0.2;
  return m;
}

struct Stats {
  size_t sent = 0, delivered = 0;
  double p50 = NAN, p90 = NAN, p99 = NAN, max = NAN;
  std::vector<double> us;  // sorted, for the pooled figures
};
Stats stats(const std::vector<Sample>& samples) {
  Stats s;
  auto& us = s.us;
  for (const auto& x : samples) {
    if (!x.measured) continue;
    ++s.sent;
    if (x.has_answer) us.push_back(std::chrono::duration<double, std::micro>(x.answered - x.sent).count());
  }
  s.delivered = us.size();
  if (us.empty()) return s;
  std::sort(us.begin(), us.end());
  s.p50 = percentile(us, 0.50);
  s.p90 = percentile(us, 0.90);
  s.p99 = percentile(us, 0.99);
  s.max = us.back();
  return s;
}

struct Round {
  std::string mode;
  int index;
  Stats stats;
  size_t unmatched, duplicates, undecodable, frames;
  int exit_status;
};

// One round: start the processes, warm up until each answers, measure, stop them. With two
// modes (--paired) tick k goes to mode k % 2, so both see the same moment's load.
struct Lane {
  const Mode& mode;
  std::string log;
  Ledger ledger;
  Route route{mode.reader, ledger};
  Child child;
  Lane(const Mode& m, const Options& o)
      : mode(m), log(o.log_dir + "/tandem_bus_latency_" + m.name + ".log"), child(pinned(m.argv, o.pin_target), log) {}
};
std::vector<Round> run_round(const std::vector<const Mode*>& modes, int index, const Options& o, lcm::LCM& pub) {
  CameraLoad camera(o.url, o.no_images ? 0.0 : o.camera_hz);
  std::vector<std::unique_ptr<Lane>> lanes;
  std::vector<std::pair<std::string, Route*>> routes;
  for (const Mode* m : modes) {
    lanes.push_back(std::make_unique<Lane>(*m, o));
    routes.emplace_back(m->answer_channel, &lanes.back()->route);
  }
  Receiver receiver(o.url, [&routes](lcm::LCM& lcm) {  // declared after lanes: stops before their routes go
    for (const auto& [channel, route] : routes) lcm.subscribe(channel, &Route::on_message, route);
  });

  const auto period = seconds(1.0 / (o.ekf_hz * static_cast<double>(lanes.size())));
  const auto marker_period = seconds(1.0 / o.marker_hz);
  const auto t0 = Clock::now();
  auto next = t0, next_marker = t0;
  Clock::time_point measure_from = Clock::time_point::max(), measure_until = Clock::time_point::max();
  Utime last_utime = 0;
  for (size_t tick = 0; !g_stop; ++tick) {
    next += period;
    std::this_thread::sleep_until(next);
    const auto now = Clock::now();
    if (now - next > period) next = now;  // late (CPU busy): resume the rate, no burst
    if (measure_from == Clock::time_point::max()) {
      if (std::all_of(lanes.begin(), lanes.end(), [](const auto& l) { return l->ledger.answers() > 0; })) {
        measure_from = now + seconds(o.warmup_s);
        measure_until = measure_from + seconds(o.seconds);
      } else {
        const bool late = now - t0 > seconds(o.startup_timeout_s);
        for (auto& l : lanes)
          if (l->ledger.answers() == 0 && (late || l->child.exited()))
            throw std::runtime_error(l->mode.name + ": no " + l->mode.answer_channel + " answer (" +
                                     (l->child.exited() ? "process exited" : "timeout") + "); see " + l->log);
      }
    }
    if (now >= measure_until) break;

    Lane& lane = *lanes[tick % lanes.size()];
    const Utime utime = std::max(wall_utime(), last_utime + 1);  // strictly increasing: the match key
    last_utime = utime;
    const auto ekf = ekf_state(utime, std::chrono::duration<double>(now - t0).count());
    const auto sent = Clock::now();
    lane.ledger.sent(utime, sent, sent >= measure_from);
    pub.publish(lane.mode.input_channel, &ekf);
    if (now >= next_marker) {
      next_marker += marker_period;
      const auto m = marker(wall_utime(), ekf);
      pub.publish(tandem::channel::kMarkerDetection, &m);
    }
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // late answers still count
  std::vector<Round> rounds;
  rounds.reserve(lanes.size());
  for (auto& l : lanes)
    rounds.push_back({l->mode.name, index, stats(l->ledger.samples()), l->ledger.unmatched(), l->ledger.duplicates(),
                      l->route.undecodable, camera.frames(), l->child.stop()});
  return rounds;
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  const std::string bin_dir = std::filesystem::canonical("/proc/self/exe").parent_path().string();
  o.config = std::string(TANDEM_SOURCE_DIR) + "/deploy/profiles/sim.yaml";
  o.switcher = bin_dir + "/tandem_switcher";
  o.relay = bin_dir + "/tandem_bus_relay";
  o.ekf = bin_dir + "/tandem_ekf";
  o.arm_control = bin_dir + "/tandem_arm_control";
  CLI::App app{
      "live-bus latency: EKF_STATE -> ROBOT_POSITION through the switcher, beside a do-nothing relay; "
      "--chain: IMU -> ekf -> switcher -> arm_control -> ARM_COMMAND, beside three relays"};
  app.add_option("--lcm-url", o.url, "LCM URL");
  app.add_option("--switcher", o.switcher, "tandem_switcher executable");
  app.add_option("--config", o.config, "profile for the services under test");
  app.add_option("--relay", o.relay, "tandem_bus_relay executable");
  app.add_flag("--chain", o.chain,
               "measure IMU -> EKF_STATE -> ROBOT_POSITION -> ARM_COMMAND through tandem_ekf, tandem_switcher and "
               "tandem_arm_control, beside three relays (the third on arm_control's timer)");
  app.add_option("--ekf", o.ekf, "tandem_ekf executable (--chain)");
  app.add_option("--arm-control", o.arm_control, "tandem_arm_control executable (--chain)");
  app.add_flag("--no-markers", o.no_markers,
               "(--chain) no MARKER_DETECTION: ROBOT_POSITION from the EKF (source 2) instead of vision (source 1)");
  app.add_option("--rounds", o.rounds, "rounds per mode, alternating")->check(CLI::Range(1, 100));
  app.add_option("--seconds", o.seconds, "measured seconds per round")->check(CLI::Range(0.5, 3600.0));
  app.add_option("--ekf-hz", o.ekf_hz, "EKF_STATE rate (--chain: the IMU rate)")->check(CLI::Range(1.0, 2000.0));
  app.add_option("--camera-hz", o.camera_hz, "CAMERA_IMAGE rate")->check(CLI::Range(1.0, 120.0));
  app.add_flag("--no-images", o.no_images, "no CAMERA_IMAGE load on the bus");
  app.add_option("--log-dir", o.log_dir, "where the processes under test write stdout/stderr");
  app.add_flag(
      "--paired", o.paired,
      "run both at once, EKF_STATE (--chain: IMU) ticks alternating (relay on RELAY_IN): cancels the machine's drift");
  std::string pin;
  app.add_option("--pin", pin,
                 "H:T: harness on CPU H, processes under test on CPU T (placement decides the latency on a VM)")
      ->check([&o](const std::string& v) {
        char end = 0;
        const bool ok = std::sscanf(v.c_str(), "%d:%d%c", &o.pin_harness, &o.pin_target, &end) == 2 &&
                        o.pin_harness >= 0 && o.pin_target >= 0;
        return ok ? std::string() : std::string("expected H:T with CPU numbers, e.g. 0:1");
      });
  app.add_flag("--stand-in", o.stand_in,
               "the relay plays the switcher (EKF_STATE -> ROBOT_POSITION; --chain: three relays play the services): "
               "checks the harness");
  tandem::cli::parse(app, argc, argv);

  if (o.pin_harness >= 0) {  // before any thread: they inherit it
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(o.pin_harness, &set);
    if (sched_setaffinity(0, sizeof set, &set) != 0) {
      std::perror("tandem_bus_latency: --pin");
      return 2;
    }
  }
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigaction(SIGTERM, &sa, nullptr);
  sigaction(SIGINT, &sa, nullptr);

  if (access(o.relay.c_str(), X_OK) != 0) {
    std::fprintf(stderr, "tandem_bus_latency: relay not found at %s (build target tandem_bus_relay)\n",
                 o.relay.c_str());
    return 2;
  }
  if (o.chain) return run_chain(o);
  // paired: the switcher owns EKF_STATE, so the relay listens on RELAY_IN (same bytes)
  const std::string relay_in = o.paired ? "RELAY_IN" : tandem::channel::kEkfState;
  Mode relay{"relay",
             {o.relay, "--lcm-url", o.url, "--in", relay_in, "--out", "RELAY_OUT"},
             relay_in,
             "RELAY_OUT",
             read_utime<tandem::ekf_state_t>};
  Mode switcher{"switcher",
                {o.switcher, "--config", o.config, "--lcm-url", o.url},
                tandem::channel::kEkfState,
                tandem::channel::kRobotPosition,
                read_utime<tandem::robot_position_t>};
  if (o.stand_in) {
    switcher = {
        "stand-in",
        {o.relay, "--lcm-url", o.url, "--in", tandem::channel::kEkfState, "--out", tandem::channel::kRobotPosition},
        tandem::channel::kEkfState,
        tandem::channel::kRobotPosition,
        read_utime<tandem::ekf_state_t>};
  } else if (access(o.switcher.c_str(), X_OK) != 0) {
    std::fprintf(
        stderr,
        "tandem_bus_latency: switcher not found at %s (not built yet?). Pass --switcher PATH, or --stand-in to "
        "check the harness with the relay in its place.\n",
        o.switcher.c_str());
    return 2;
  }

  lcm::LCM pub(o.url);
  if (!pub.good()) {
    std::fprintf(stderr, "tandem_bus_latency: cannot open LCM at %s\n", o.url.c_str());
    return 1;
  }
  std::printf(
      "EKF_STATE -> %s vs RELAY_OUT; EKF_STATE %.0f Hz, MARKER_DETECTION %.0f Hz, CAMERA_IMAGE %.0f Hz 640x480 GRAY8 "
      "(307200 B)\nbus %s; %d rounds x %.1f s per mode, %s; %s\n\n",
      switcher.answer_channel.c_str(), o.ekf_hz, o.marker_hz, o.no_images ? 0.0 : o.camera_hz, o.url.c_str(), o.rounds,
      o.seconds, o.paired ? "paired (both at once, ticks alternating)" : "alternating rounds",
      o.pin_harness < 0
          ? "not pinned"
          : ("harness on CPU " + std::to_string(o.pin_harness) + ", processes on CPU " + std::to_string(o.pin_target))
                .c_str());
  std::printf("%-9s %5s %6s %9s %8s %8s %8s %8s %6s %6s\n", "mode", "round", "sent", "delivered", "p50_us", "p90_us",
              "p99_us", "max_us", "frames", "exit");
  std::vector<Round> rounds;
  const auto print = [](const Round& r) {
    std::printf("%-9s %5d %6zu %9zu %8.0f %8.0f %8.0f %8.0f %6zu %6d", r.mode.c_str(), r.index, r.stats.sent,
                r.stats.delivered, r.stats.p50, r.stats.p90, r.stats.p99, r.stats.max, r.frames, r.exit_status);
    if (r.unmatched || r.duplicates || r.undecodable)
      std::printf("  unmatched=%zu duplicates=%zu undecodable=%zu", r.unmatched, r.duplicates, r.undecodable);
    std::printf("\n");
    std::fflush(stdout);
  };
  std::vector<std::vector<const Mode*>> groups = {{&relay}, {&switcher}};
  if (o.paired) groups = {{&relay, &switcher}};
  try {
    for (int i = 1; i <= o.rounds && !g_stop; ++i) {
      for (const auto& group : groups) {
        if (g_stop) break;
        for (const Round& r : run_round(group, i, o, pub)) {
          if (g_stop) break;  // an interrupted round is not a figure
          print(r);
          rounds.push_back(r);
        }
      }
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tandem_bus_latency: %s\n", e.what());
    return 1;
  }
  if (g_stop) return 130;

  // Per mode: the median of the round figures, so one disturbed round does not decide.
  std::printf(
      "\nmedian of the %d rounds' figures; pool_*: percentiles of all their samples together\n"
      "%-9s %17s %8s %8s %8s %8s %8s %8s\n",
      o.rounds, "mode", "delivered/sent", "p50_us", "p90_us", "p99_us", "max_us", "pool_p50", "pool_p99");
  double p50[2], p99[2], pooled50[2], pooled99[2];
  int k = 0;
  for (const Mode* m : {&relay, &switcher}) {
    size_t sent = 0, delivered = 0;
    std::vector<double> a, b, c, d, all;
    for (const auto& r : rounds) {
      if (r.mode != m->name) continue;
      sent += r.stats.sent;
      delivered += r.stats.delivered;
      a.push_back(r.stats.p50), b.push_back(r.stats.p90), c.push_back(r.stats.p99), d.push_back(r.stats.max);
      all.insert(all.end(), r.stats.us.begin(), r.stats.us.end());
    }
    std::sort(all.begin(), all.end());
    p50[k] = median(a), p99[k] = median(c);
    pooled50[k] = all.empty() ? NAN : percentile(all, 0.50), pooled99[k] = all.empty() ? NAN : percentile(all, 0.99);
    std::printf("%-9s %8zu/%-8zu %8.0f %8.0f %8.0f %8.0f %8.0f %8.0f\n", m->name.c_str(), delivered, sent, median(a),
                median(b), median(c), median(d), pooled50[k], pooled99[k]);
    ++k;
  }
  const double r50 = p50[1] / p50[0], r99 = p99[1] / p99[0];
  std::printf("\n%s/relay: p50 %.2fx, p99 %.2fx (target <= 1.10x: %s); pooled: p50 %.2fx, p99 %.2fx\n",
              switcher.name.c_str(), r50, r99, r50 <= 1.10 && r99 <= 1.10 ? "met" : "NOT met",
              pooled50[1] / pooled50[0], pooled99[1] / pooled99[0]);
  if (o.stand_in) std::printf("(stand-in: the relay answered on ROBOT_POSITION in place of the switcher)\n");
  return 0;
}
