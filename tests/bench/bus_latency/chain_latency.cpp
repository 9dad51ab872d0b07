// tandem_bus_latency --chain: latency from an IMU sample the harness publishes to the ARM_COMMAND
// that follows from it, through the real chain IMU -> tandem_ekf -> EKF_STATE -> tandem_switcher
// -> ROBOT_POSITION -> tandem_arm_control -> ARM_COMMAND, beside three do-nothing relays with the
// same hops: IMU -> RELAY_X1 -> RELAY_X2 -> RELAY_ARM_COMMAND. The camera's 30 fps frames, ULTRASONIC
// fixes, MARKER_DETECTION and ARM_STATE are on the bus in both (the EKF needs the fixes to
// calibrate and run, arm_control the ARM_STATE to command).
//
// arm_control commands on its own 125 Hz timer, not per input, so the figures are split:
//   (a) IMU -> ROBOT_POSITION: two event-driven hops, beside IMU -> RELAY_X2 (two relays);
//   (b) IMU -> ARM_COMMAND end to end: (a) plus the wait for arm_control's next cycle (uniform
//       over 0-8 ms) and the last hop, beside a third relay that is timer-driven too: it
//       republishes the newest input every cycle period (tandem_bus_relay --period-ms).
// The ARM_COMMAND that follows from a sample is the first one from a cycle that began after
// arm_control had the sample's ROBOT_POSITION. ARM_COMMAND's utime is the cycle's instant (wall
// clock). LCM stamps each datagram on arrival (SO_TIMESTAMP, ReceiveBuffer::recv_utime, the same
// clock); on loopback multicast that stamp is the same in every subscriber's socket, arm_control's
// and the harness's alike, so the harness's own scheduling does not enter: a command answers every
// sample whose ROBOT_POSITION arrived before the command's cycle began. It errs only when the
// cycle ran between a position's arrival and arm_control dispatching it (its LCM thread still
// passing it on); the relays' lane measures how often that rule errs, since there the exact answer
// is known (the timed relay passes on the newest sample's own utime): "rule check".
#include "bus_latency.hpp"

#include <tandem/arm_command_t.hpp>
#include <tandem/arm_kinematics.hpp>
#include <tandem/arm_state_t.hpp>
#include <tandem/config.hpp>
#include <tandem/ekf_state_t.hpp>
#include <tandem/imu_t.hpp>
#include <tandem/marker_detection_t.hpp>
#include <tandem/position_fix_t.hpp>
#include <tandem/robot_position_t.hpp>

#include <Eigen/Geometry>

#include <array>
#include <cstdio>
#include <deque>
#include <memory>
#include <mutex>
#include <random>
#include <string>
#include <utility>
#include <vector>

namespace tandem::bench {
namespace {

constexpr double kFixHz = 3.65;          // ULTRASONIC, as the simulated Marvelmind system
constexpr Utime kFixLatencyUs = 100000;  // fix delivered 0.1 s after its measurement (latency compensation runs)
constexpr double kRobotX = 0.8, kRobotY = -0.5;  // the robot stands here: in arm_control's scope

// What a tap reads from a message: the utime it carries, whether its stage is in steady operation
// (the EKF RUNNING, not calibrating; a ROBOT_POSITION with a source) and ROBOT_POSITION's source.
struct Reading {
  Utime utime = 0;
  bool running = true;
  int source = -1;
};
using Reader = bool (*)(const lcm::ReceiveBuffer*, Reading&);
template <class T>
bool read_utime(const lcm::ReceiveBuffer* rbuf, Reading& r) {
  T msg;
  if (msg.decode(rbuf->data, 0, rbuf->data_size) < 0) return false;
  r.utime = msg.utime;
  return true;
}
bool read_ekf(const lcm::ReceiveBuffer* rbuf, Reading& r) {
  ekf_state_t msg;
  if (msg.decode(rbuf->data, 0, rbuf->data_size) < 0) return false;
  r.utime = msg.utime;
  r.running = msg.status == ekf_state_t::RUNNING;
  return true;
}
bool read_position(const lcm::ReceiveBuffer* rbuf, Reading& r) {
  robot_position_t msg;
  if (msg.decode(rbuf->data, 0, rbuf->data_size) < 0) return false;
  r.utime = msg.utime;
  r.source = msg.source;
  r.running = msg.source != robot_position_t::NONE;
  return true;
}

// kRule: the end answer by the cycle rule, beside the exact one (relays' lane: the rule check)
enum Tap { kHop1, kHop2, kEnd, kRule, kTaps };

// A chain under test: its processes, the channel its samples go in on, and what the harness taps
// after one hop, after two ((a)) and at the end ((b)).
struct Stage {
  std::string name;
  std::vector<std::string> argv;
};
struct ChainMode {
  std::string name;
  std::vector<Stage> stages;
  std::string input;
  std::array<std::string, 3> taps;  // hop 1, hop 2, end
  std::array<Reader, 3> readers;
  // true: the end message's utime is its publisher's cycle instant (ARM_COMMAND), matched through
  // the hop-2 arrivals; false: it carries the newest sample's own utime (the timed relay)
  bool end_is_cycle = false;
};

// Every IMU sample sent, in utime order (strictly increasing), and when each tap answered it.
struct ChainSample {
  Utime utime;
  Clock::time_point sent;
  bool measured;
  std::array<Clock::time_point, kTaps> at{};
  std::array<bool, kTaps> has{};
  int source = -1;  // ROBOT_POSITION's source
};
class ChainLedger {
 public:
  void sent(Utime utime, Clock::time_point t, bool measured) {
    std::lock_guard<std::mutex> lock(m_);
    samples_.push_back({utime, t, measured});
  }
  // Hops 1 and 2 answer with the sample's own utime. False: no such sample, or answered already.
  bool hop(Tap k, const Reading& r, Clock::time_point t) {
    std::lock_guard<std::mutex> lock(m_);
    auto it = std::lower_bound(samples_.begin(), samples_.end(), r.utime,
                               [](const ChainSample& s, Utime u) { return s.utime < u; });
    if (it == samples_.end() || it->utime != r.utime) {
      // newer than every sample: no answer to one (the switcher's heartbeat once the IMU stops)
      if (it != samples_.end()) ++unmatched_;
      return false;
    }
    if (it->has[k]) {
      ++duplicates_;
      return false;
    }
    it->at[k] = t;
    it->has[k] = true;
    if (k == kHop2) it->source = r.source;
    return true;
  }
  // The end reflects the newest sample up to `utime`: that one and every older one not answered
  // yet (a timer-driven stage passes on only the newest input it has; skipped ones follow from it).
  void cover(Tap k, Utime utime, Clock::time_point t) {
    std::lock_guard<std::mutex> lock(m_);
    size_t& next = k == kEnd ? next_end_ : next_rule_;
    for (; next < samples_.size() && samples_[next].utime <= utime; ++next) {
      samples_[next].at[k] = t;
      samples_[next].has[k] = true;
      if (k == kEnd) ++covered_;
    }
  }
  size_t covered() const { return covered_; }
  size_t unmatched() const { return unmatched_; }
  size_t duplicates() const { return duplicates_; }
  std::vector<ChainSample> samples() {
    std::lock_guard<std::mutex> lock(m_);
    return samples_;
  }

 private:
  std::mutex m_;
  std::vector<ChainSample> samples_;
  size_t next_end_ = 0, next_rule_ = 0;
  std::atomic<size_t> covered_{0}, unmatched_{0}, duplicates_{0};
};

// A lane's three taps, on the receiver thread: the receive instant first, then into the ledger.
class ChainRoute {
 public:
  ChainRoute(const ChainMode& m, ChainLedger& l) : mode_(m), ledger_(l) {}
  void on_hop1(const lcm::ReceiveBuffer* rbuf, const std::string&) { on_hop(kHop1, rbuf); }
  void on_hop2(const lcm::ReceiveBuffer* rbuf, const std::string&) { on_hop(kHop2, rbuf); }
  void on_end(const lcm::ReceiveBuffer* rbuf, const std::string&) {
    const auto t = Clock::now();
    Reading r;
    if (!mode_.readers[2](rbuf, r)) {
      ++undecodable_;
      return;
    }
    // The cycle rule: the cycle that began at c reflects the newest hop-2 message that arrived
    // before c. c: ARM_COMMAND's utime; for the relay, the arrival stamp of its output, which on
    // loopback is its publish instant (its cycle does nothing but publish).
    const Utime cycle = mode_.end_is_cycle ? r.utime : rbuf->recv_utime;
    while (!arrivals_.empty() && arrivals_.front().first < cycle) {
      by_rule_ = arrivals_.front().second;
      arrivals_.pop_front();
    }
    if (by_rule_) ledger_.cover(kRule, by_rule_, t);
    if (mode_.end_is_cycle) {
      if (by_rule_) ledger_.cover(kEnd, by_rule_, t);
    } else {
      ledger_.cover(kEnd, r.utime, t);  // exact: the sample's own utime
    }
  }
  // measuring starts once both hops run steadily (the EKF calibrates for 2 s; vision alone can give
  // the switcher a source before that) and the end answers
  bool ready() const { return running_[kHop1] && running_[kHop2] && ledger_.covered() > 0; }
  size_t undecodable() const { return undecodable_; }

 private:
  void on_hop(Tap k, const lcm::ReceiveBuffer* rbuf) {
    const auto t = Clock::now();
    Reading r;
    if (!mode_.readers[k](rbuf, r)) {
      ++undecodable_;
      return;
    }
    // only answers to samples: the switcher's own outputs while the EKF is silent carry other times
    if (!ledger_.hop(k, r, t)) return;
    if (r.running) running_[k] = true;
    if (k == kHop2) arrivals_.emplace_back(rbuf->recv_utime, r.utime);
  }

  const ChainMode& mode_;
  ChainLedger& ledger_;
  std::deque<std::pair<Utime, Utime>> arrivals_;  // (arrival stamp, utime) of hop-2 answers not reflected yet
  Utime by_rule_ = 0;
  std::array<std::atomic<bool>, 2> running_{};
  std::atomic<size_t> undecodable_{0};
};

// ARM_STATE at the arm's rate from its own thread and socket: arm_control commands only with it.
// The inputs of a robot standing still: the EKF's start-up calibration wants exactly that.
imu_t still_imu(Utime utime, int32_t seq, std::mt19937& rng) {
  std::normal_distribution<double> accel(0.0, 0.01), gyro(0.0, 0.001);
  imu_t m{};
  m.utime = utime;
  for (int i = 0; i < 3; ++i) m.linear_accel[i] = accel(rng), m.angular_velocity[i] = gyro(rng);
  m.linear_accel[2] += 9.80665;
  m.orientation[0] = 1;
  m.has_orientation = true;
  m.seq = seq;
  return m;
}
position_fix_t still_fix(Utime measured, Utime delivered, int32_t seq, std::mt19937& rng) {
  std::normal_distribution<double> noise(0.0, 0.003);
  position_fix_t m{};
  m.utime = measured;
  m.receive_utime = delivered;
  m.position[0] = kRobotX + noise(rng);
  m.position[1] = kRobotY + noise(rng);
  m.position[2] = 0.19 + noise(rng);
  m.address = 9;
  m.seq = seq;
  return m;
}
marker_detection_t still_marker(Utime utime) {  // agrees with the fixes within millimetres
  marker_detection_t m{};
  m.utime = utime;
  m.detected = true;
  m.marker_id = 1;
  const double c[4][2] = {{300, 220}, {340, 220}, {340, 260}, {300, 260}};
  for (int i = 0; i < 4; ++i) m.corners[i][0] = c[i][0], m.corners[i][1] = c[i][1];
  m.position_camera[2] = 0.45;
  m.orientation_camera[1] = 1.0;
  m.position[0] = kRobotX + 0.002;
  m.position[1] = kRobotY - 0.001;
  m.reprojection_error_px = 0.2;
  return m;
}

// Per lane and round: each tap's latencies from the sample's publish, and (b)-(a) per sample.
enum Series { kS1, kSa, kSb, kSwait, kSeries };
struct ChainStats {
  size_t sent = 0;
  std::array<std::vector<double>, kSeries> us;  // sorted
  std::array<double, kSeries> p50{NAN, NAN, NAN, NAN}, p99{NAN, NAN, NAN, NAN};
  std::array<size_t, 3> sources{};          // NONE, VISION, EKF of the measured samples' ROBOT_POSITION
  size_t rule_checked = 0, rule_wrong = 0;  // samples the cycle rule answered by another message than kEnd
};
ChainStats chain_stats(const std::vector<ChainSample>& samples) {
  const auto us = [](Clock::duration d) { return std::chrono::duration<double, std::micro>(d).count(); };
  ChainStats s;
  for (const auto& x : samples) {
    if (!x.measured) continue;
    ++s.sent;
    for (int k = kHop1; k <= kEnd; ++k)
      if (x.has[k]) s.us[k].push_back(us(x.at[k] - x.sent));
    if (x.has[kHop2] && x.has[kEnd]) s.us[kSwait].push_back(us(x.at[kEnd] - x.at[kHop2]));
    if (x.source >= 0 && x.source < 3) ++s.sources[x.source];
    if (x.has[kEnd] && x.has[kRule]) {
      ++s.rule_checked;
      if (x.at[kRule] != x.at[kEnd]) ++s.rule_wrong;  // same receive instant: same message
    }
  }
  for (int k = 0; k < kSeries; ++k) {
    auto& v = s.us[k];
    if (v.empty()) continue;
    std::sort(v.begin(), v.end());
    s.p50[k] = percentile(v, 0.50);
    s.p99[k] = percentile(v, 0.99);
  }
  return s;
}

struct ChainRound {
  std::string mode;
  int index;
  ChainStats stats;
  size_t unmatched, duplicates, undecodable, frames;
  std::string exits;  // "0", or stage=status for each that did not exit 0
  bool end_is_cycle;
};

struct ChainLane {
  const ChainMode& mode;
  ChainLedger ledger;  // before route, which refers to it
  ChainRoute route{mode, ledger};
  std::vector<std::string> logs;
  std::vector<std::unique_ptr<Child>> children;
  int32_t seq = 0;
  ChainLane(const ChainMode& m, const Options& o) : mode(m) {
    for (const auto& st : m.stages) {
      logs.push_back(o.log_dir + "/tandem_bus_latency_" + m.name + "_" + st.name + ".log");
      children.push_back(std::make_unique<Child>(pinned(st.argv, o.pin_target), logs.back()));
    }
  }
  std::string exited() {  // the first stage that is gone, or ""
    for (size_t i = 0; i < children.size(); ++i)
      if (children[i]->exited()) return mode.stages[i].name;
    return "";
  }
  std::string stop() {
    std::string out;
    for (size_t i = 0; i < children.size(); ++i)
      if (const int rc = children[i]->stop(); rc != 0)
        out += (out.empty() ? "" : ",") + mode.stages[i].name + "=" + std::to_string(rc);
    return out.empty() ? "0" : out;
  }
};

// One round: start the chains, feed them until each answers end to end (the EKF calibrates for
// 2 s first), warm up, measure, stop. With two lanes (--paired) IMU tick k goes to lane k % 2.
std::vector<ChainRound> run_chain_round(const std::vector<const ChainMode*>& modes, int index, const Options& o,
                                        lcm::LCM& pub, const arm_state_t& arm_state, double arm_hz) {
  CameraLoad camera(o.url, o.no_images ? 0.0 : o.camera_hz);
  PeriodicPublisher<arm_state_t> arm(o.url, channel::kArmState, arm_hz, arm_state);
  std::vector<std::unique_ptr<ChainLane>> lanes;
  lanes.reserve(modes.size());
  for (const ChainMode* m : modes) lanes.push_back(std::make_unique<ChainLane>(*m, o));
  auto receiver = std::make_unique<Receiver>(o.url, [&lanes](lcm::LCM& lcm) {
    for (auto& l : lanes) {
      lcm.subscribe(l->mode.taps[kHop1], &ChainRoute::on_hop1, &l->route);
      lcm.subscribe(l->mode.taps[kHop2], &ChainRoute::on_hop2, &l->route);
      lcm.subscribe(l->mode.taps[kEnd], &ChainRoute::on_end, &l->route);
    }
  });

  std::mt19937 rng(static_cast<unsigned>(1000 + index));
  // Each IMU sample up to 1 ms late, at random: 200 Hz samples against 125 Hz cycles would
  // otherwise sit at 8 fixed phases set by the round's start, the wait for the next cycle taking
  // those 8 values (the round's p50 moving by up to 1 ms) instead of spreading evenly over 0-8 ms.
  std::uniform_int_distribution<int> dither_us(0, 999);
  const auto period = seconds(1.0 / (o.ekf_hz * static_cast<double>(lanes.size())));
  const auto marker_period = seconds(1.0 / o.marker_hz), fix_period = seconds(1.0 / kFixHz);
  const auto startup_timeout = seconds(o.startup_timeout_s + 5.0);  // + the EKF's calibration
  const auto t0 = Clock::now();
  auto next = t0, next_marker = t0, next_fix = t0 + seconds(0.15);  // first fix measured after the first IMU
  Clock::time_point measure_from = Clock::time_point::max(), measure_until = Clock::time_point::max();
  Utime last_utime = 0, last_fix = 0;
  int32_t fix_seq = 0;
  for (size_t tick = 0; !g_stop; ++tick) {
    next += period;
    std::this_thread::sleep_until(next + std::chrono::microseconds(dither_us(rng)));
    const auto now = Clock::now();
    if (now - next > period) next = now;  // late (CPU busy): resume the rate, no burst
    if (measure_from == Clock::time_point::max()) {
      if (std::all_of(lanes.begin(), lanes.end(), [](const auto& l) { return l->route.ready(); })) {
        measure_from = now + seconds(o.warmup_s);
        measure_until = measure_from + seconds(o.seconds);
      } else {
        const bool late = now - t0 > startup_timeout;
        for (auto& l : lanes) {
          if (l->route.ready()) continue;
          const std::string gone = l->exited();
          if (!late && gone.empty()) continue;
          std::string why = l->mode.name + ": no " + l->mode.taps[kEnd] + " following from an IMU sample (";
          why += gone.empty() ? "timeout" : gone + " exited";
          why += "); see";
          for (const auto& log : l->logs) (why += ' ') += log;
          throw std::runtime_error(why);
        }
      }
    }
    if (now >= measure_until) break;

    ChainLane& lane = *lanes[tick % lanes.size()];
    const Utime utime = std::max(wall_utime(), last_utime + 1);  // strictly increasing: the match key
    last_utime = utime;
    const imu_t imu = still_imu(utime, lane.seq++, rng);
    const auto sent = Clock::now();
    lane.ledger.sent(utime, sent, sent >= measure_from);
    pub.publish(lane.mode.input, &imu);
    if (now >= next_fix) {
      next_fix += fix_period;
      const Utime delivered = wall_utime();
      last_fix = std::max(delivered - kFixLatencyUs, last_fix + 1);
      const position_fix_t fix = still_fix(last_fix, delivered, fix_seq++, rng);
      pub.publish(channel::kUltrasonic, &fix);
    }
    if (!o.no_markers && now >= next_marker) {
      next_marker += marker_period;
      const marker_detection_t m = still_marker(wall_utime());
      pub.publish(channel::kMarkerDetection, &m);
    }
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // late answers still count
  receiver.reset();                                             // the routes are still from here on
  std::vector<ChainRound> rounds;
  rounds.reserve(lanes.size());
  for (auto& l : lanes)
    rounds.push_back({l->mode.name, index, chain_stats(l->ledger.samples()), l->ledger.unmatched(),
                      l->ledger.duplicates(), l->route.undecodable(), camera.frames(), l->stop(),
                      l->mode.end_is_cycle});
  return rounds;
}

// ARM_STATE of the simulated arm at rest in its start pose (arm.sim.initial_joints), the
// end-effector from the profile's kinematics: what tandem_arm publishes before any command.
arm_state_t rest_arm_state(const Config& profile) {
  const ArmModel model = parse_arm_model(profile.section("arm_model"));
  const int dof = model.kinematics->dof();
  const auto q0 = profile.section("arm").section("sim").numbers("initial_joints", static_cast<size_t>(dof), -20, 20,
                                                                {"rad", "joint positions at start"});
  const Eigen::VectorXd q = Eigen::Map<const Eigen::VectorXd>(q0.data(), dof);
  const Eigen::Isometry3d T_U_E = model.T_U_B * model.kinematics->forward(q);
  const Eigen::Quaterniond r(T_U_E.linear());
  arm_state_t s{};
  s.num_joints = dof;
  s.joint_position = q0;
  s.joint_velocity.assign(static_cast<size_t>(dof), 0.0);
  for (int i = 0; i < 3; ++i) s.ee_position[i] = T_U_E.translation()[i];
  s.ee_orientation[0] = r.w(), s.ee_orientation[1] = r.x(), s.ee_orientation[2] = r.y(), s.ee_orientation[3] = r.z();
  return s;
}

}  // namespace

int run_chain(const Options& o) {
  if (!o.stand_in) {
    for (const std::string* exe : {&o.ekf, &o.switcher, &o.arm_control}) {
      if (access(exe->c_str(), X_OK) == 0) continue;
      std::fprintf(
          stderr,
          "tandem_bus_latency: %s not found (build targets tandem_ekf tandem_switcher tandem_arm_control, or pass "
          "--ekf/--switcher/--arm-control PATH; --stand-in checks the harness with relays in their place)\n",
          exe->c_str());
      return 2;
    }
  }
  // the profile gives arm_control's cycle (the timed relay's period) and the arm's ARM_STATE
  arm_state_t arm_state;
  double cycle_hz = 0, arm_hz = 0;
  try {
    const Config profile = Config::load_file(o.config);
    cycle_hz = profile.section("arm_control").number("rate_hz", 1, 1000, {"Hz", "ARM_COMMAND rate"}, 125);
    arm_hz = profile.section("arm").number("rate_hz", 1, 1000, {"Hz", "ARM_STATE rate"}, 125);
    arm_state = rest_arm_state(profile);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tandem_bus_latency: %s\n", e.what());
    return 2;
  }
  const double period_ms = 1000.0 / cycle_hz;
  char period_arg[32];
  std::snprintf(period_arg, sizeof period_arg, "%.3f", period_ms);

  // paired: ekf owns IMU, so the relays take their samples on RELAY_IN (same bytes)
  const std::string relay_in = o.paired ? "RELAY_IN" : channel::kImu;
  const auto relay = [&](const std::string& name, const std::string& in, const std::string& out, bool timed) {
    Stage s{name, {o.relay, "--lcm-url", o.url, "--in", in, "--out", out}};
    if (timed) s.argv.insert(s.argv.end(), {"--period-ms", period_arg});
    return s;
  };
  const Reader imu_reader = read_utime<imu_t>;
  ChainMode relays{"relays",
                   {relay("r1", relay_in, "RELAY_X1", false), relay("r2", "RELAY_X1", "RELAY_X2", false),
                    relay("r3", "RELAY_X2", "RELAY_ARM_COMMAND", true)},
                   relay_in,
                   {"RELAY_X1", "RELAY_X2", "RELAY_ARM_COMMAND"},
                   {imu_reader, imu_reader, imu_reader}};
  const auto service = [&](const std::string& name, const std::string& exe) {
    return Stage{name, {exe, "--config", o.config, "--lcm-url", o.url}};
  };
  ChainMode chain{"chain",
                  {service("ekf", o.ekf), service("switcher", o.switcher), service("arm_control", o.arm_control)},
                  channel::kImu,
                  {channel::kEkfState, channel::kRobotPosition, channel::kArmCommand},
                  {read_ekf, read_position, read_utime<arm_command_t>},
                  true};
  if (o.stand_in) {  // the relays on the services' channels: both lanes alike, the noise floor
    chain = {"stand-in",
             {relay("r1", channel::kImu, channel::kEkfState, false),
              relay("r2", channel::kEkfState, channel::kRobotPosition, false),
              relay("r3", channel::kRobotPosition, channel::kArmCommand, true)},
             channel::kImu,
             {channel::kEkfState, channel::kRobotPosition, channel::kArmCommand},
             {imu_reader, imu_reader, imu_reader}};
  }

  lcm::LCM pub(o.url);
  if (!pub.good()) {
    std::fprintf(stderr, "tandem_bus_latency: cannot open LCM at %s\n", o.url.c_str());
    return 1;
  }
  std::printf(
      "IMU -> EKF_STATE -> ROBOT_POSITION -> ARM_COMMAND (%s) vs IMU -> RELAY_X1 -> RELAY_X2 -> RELAY_ARM_COMMAND\n"
      "(three relays, the third republishing the newest every %.1f ms: arm_control's cycle)\n"
      "IMU %.0f Hz (+0-1 ms dither), ULTRASONIC %.2f Hz, MARKER_DETECTION %.0f Hz, ARM_STATE %.0f Hz, CAMERA_IMAGE "
      "%.0f Hz "
      "640x480 GRAY8\nbus %s; %d rounds x %.1f s per mode, %s; %s\n\n",
      o.stand_in ? "stand-in: three relays" : "tandem_ekf, tandem_switcher, tandem_arm_control", period_ms, o.ekf_hz,
      kFixHz, o.no_markers ? 0.0 : o.marker_hz, arm_hz, o.no_images ? 0.0 : o.camera_hz, o.url.c_str(), o.rounds,
      o.seconds, o.paired ? "paired (both at once, ticks alternating)" : "alternating rounds",
      o.pin_harness < 0
          ? "not pinned"
          : ("harness on CPU " + std::to_string(o.pin_harness) + ", processes on CPU " + std::to_string(o.pin_target))
                .c_str());
  std::printf(
      "latencies in us from the IMU publish; hop1: EKF_STATE | RELAY_X1; (a): ROBOT_POSITION | RELAY_X2; "
      "(b): ARM_COMMAND | RELAY_ARM_COMMAND; wait: (b)-(a) per sample\n");
  std::printf("%-8s %5s %6s %8s %8s %8s %8s %8s %8s %8s %8s %6s %6s\n", "mode", "round", "sent", "hop1_p50", "hop1_p99",
              "a_p50", "a_p99", "b_p50", "b_p99", "wait_p50", "b_deliv", "frames", "exit");
  const auto print = [](const ChainRound& r) {
    const ChainStats& s = r.stats;
    std::printf("%-8s %5d %6zu %8.0f %8.0f %8.0f %8.0f %8.0f %8.0f %8.0f %8zu %6zu %6s", r.mode.c_str(), r.index,
                s.sent, s.p50[kS1], s.p99[kS1], s.p50[kSa], s.p99[kSa], s.p50[kSb], s.p99[kSb], s.p50[kSwait],
                s.us[kSb].size(), r.frames, r.exits.c_str());
    if (s.sources[1] || s.sources[2] || s.sources[0])
      std::printf("  source VISION/EKF/NONE %zu/%zu/%zu", s.sources[robot_position_t::VISION],
                  s.sources[robot_position_t::EKF], s.sources[robot_position_t::NONE]);
    if (!r.end_is_cycle && s.rule_checked) std::printf("  rule check: %zu/%zu wrong", s.rule_wrong, s.rule_checked);
    if (r.unmatched || r.duplicates || r.undecodable)
      std::printf("  unmatched=%zu duplicates=%zu undecodable=%zu", r.unmatched, r.duplicates, r.undecodable);
    std::printf("\n");
    std::fflush(stdout);
  };
  std::vector<ChainRound> rounds;
  std::vector<std::vector<const ChainMode*>> groups = {{&relays}, {&chain}};
  if (o.paired) groups = {{&relays, &chain}};
  try {
    for (int i = 1; i <= o.rounds && !g_stop; ++i) {
      for (const auto& group : groups) {
        if (g_stop) break;
        for (const ChainRound& r : run_chain_round(group, i, o, pub, arm_state, arm_hz)) {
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

  // Per lane and series: the median of the round figures (one disturbed round does not decide)
  // and the percentiles of all rounds' samples pooled.
  struct Summary {
    std::array<double, kSeries> p50, p99, pool50, pool99;
    size_t sent = 0, delivered = 0;
  };
  const auto summarize = [&rounds](const std::string& name) {
    Summary s;
    for (int k = 0; k < kSeries; ++k) {
      std::vector<double> a, b, all;
      for (const auto& r : rounds) {
        if (r.mode != name) continue;
        a.push_back(r.stats.p50[k]);
        b.push_back(r.stats.p99[k]);
        all.insert(all.end(), r.stats.us[k].begin(), r.stats.us[k].end());
        if (k == kSb) s.sent += r.stats.sent, s.delivered += r.stats.us[k].size();
      }
      std::sort(all.begin(), all.end());
      s.p50[k] = median(a), s.p99[k] = median(b);
      s.pool50[k] = all.empty() ? NAN : percentile(all, 0.50);
      s.pool99[k] = all.empty() ? NAN : percentile(all, 0.99);
    }
    return s;
  };
  const Summary base = summarize(relays.name), test = summarize(chain.name);
  std::printf(
      "\nmedian of the %d rounds' figures, us; pool: percentiles of all their samples together\n"
      "%-44s %8s %8s %8s %8s %7s %7s %9s %9s\n",
      o.rounds, "stage (chain | relays)", "rel_p50", "rel_p99", "p50", "p99", "x_p50", "x_p99", "pool_x50", "pool_x99");
  const char* label[kSeries] = {"hop1 IMU->EKF_STATE | ->RELAY_X1", "(a) IMU->ROBOT_POSITION | ->RELAY_X2",
                                "(b) IMU->ARM_COMMAND | ->RELAY_ARM_COMMAND", "wait (b)-(a): next cycle + last hop"};
  for (int k = 0; k < kSeries; ++k)
    std::printf("%-44s %8.0f %8.0f %8.0f %8.0f %6.2fx %6.2fx %8.2fx %8.2fx\n", label[k], base.p50[k], base.p99[k],
                test.p50[k], test.p99[k], test.p50[k] / base.p50[k], test.p99[k] / base.p99[k],
                test.pool50[k] / base.pool50[k], test.pool99[k] / base.pool99[k]);
  std::printf("(b) delivered/sent: %s %zu/%zu, %s %zu/%zu\n", relays.name.c_str(), base.delivered, base.sent,
              chain.name.c_str(), test.delivered, test.sent);
  size_t checked = 0, wrong = 0;
  for (const auto& r : rounds)
    if (!r.end_is_cycle) checked += r.stats.rule_checked, wrong += r.stats.rule_wrong;
  std::printf(
      "cycle rule (ARM_COMMAND's cycle instant vs ROBOT_POSITION's arrival) checked on the relays, where the exact "
      "answer is known: %zu of %zu samples (%.2f %%) given another command\n",
      wrong, checked, checked ? 100.0 * static_cast<double>(wrong) / static_cast<double>(checked) : 0.0);
  const auto verdict = [](double r50, double r99) { return r50 <= 1.10 && r99 <= 1.10 ? "met" : "NOT met"; };
  std::printf("\n(a) %s/relays, the two event-driven hops: p50 %.2fx, p99 %.2fx (target <= 1.10x: %s)\n",
              chain.name.c_str(), test.p50[kSa] / base.p50[kSa], test.p99[kSa] / base.p99[kSa],
              verdict(test.p50[kSa] / base.p50[kSa], test.p99[kSa] / base.p99[kSa]));
  std::printf(
      "(b) %s/relays, end to end: p50 %.2fx, p99 %.2fx (%s within 1.10x; the same 0-%.0f ms cycle wait in both "
      "dilutes this ratio, so the target is (a))\n",
      chain.name.c_str(), test.p50[kSb] / base.p50[kSb], test.p99[kSb] / base.p99[kSb],
      verdict(test.p50[kSb] / base.p50[kSb], test.p99[kSb] / base.p99[kSb]), period_ms);
  if (o.stand_in)
    std::printf(
        "(stand-in: three relays on IMU -> EKF_STATE -> ROBOT_POSITION -> ARM_COMMAND in place of the services)\n");
  return 0;
}

}  // namespace tandem::bench
