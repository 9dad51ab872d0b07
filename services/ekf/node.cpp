#include "node.hpp"

#include <tandem/channels.hpp>
#include <tandem/ekf_state_t.hpp>
#include <tandem/frames.hpp>
#include <tandem/input_checks.hpp>
#include <tandem/validate.hpp>

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstdio>
#include <deque>
#include <fstream>

namespace tandem::ekf {

const char* check_imu(const imu_t& m) {
  if (!all_finite(m.linear_accel) || !all_finite(m.angular_velocity) || !all_finite(m.orientation))
    return "IMU: non-finite value";
  if (!all_within(m.linear_accel, 160.0) || !all_within(m.angular_velocity, 35.0)) return "IMU: value out of range";
  if (m.has_orientation) {
    const double n = std::sqrt(m.orientation[0] * m.orientation[0] + m.orientation[1] * m.orientation[1] +
                               m.orientation[2] * m.orientation[2] + m.orientation[3] * m.orientation[3]);
    if (std::fabs(n - 1.0) > 0.1) return "IMU: orientation not a unit quaternion";
  }
  return nullptr;
}

const char* check_fix(const position_fix_t& m) {
  if (!all_finite(m.position)) return "ULTRASONIC: non-finite value";
  if (!all_within(m.position, 1000.0)) return "ULTRASONIC: position out of range";
  return nullptr;
}

EkfParams parse_ekf_params(const Config& c, CalibrationStore* store) {
  EkfParams p;
  Config cal = c.section("calibration", "Bias, Q and R from stationary samples at start (eq. 7-9).");
  p.calibration_samples = static_cast<int>(
      cal.integer("samples", 10, 1000000, {"samples", "IMU samples of the stationary window (eq. 7, 9)"}, 400));
  p.stationary_accel_std_max =
      cal.number("stationary_accel_std_max", 0.001, 10,
                 {"m/s^2", "largest accelerometer standard deviation of a window taken as stationary"}, 0.1);
  p.stationary_fix_sigma_max =
      cal.number("stationary_fix_sigma_max_m", 0.001, 100,
                 {"m", "largest robust spread of the window's ultrasonic fixes taken as stationary"}, 0.02);
  p.calibration_timeout_s =
      cal.number("timeout_s", 0.1, 3600, {"s", "no stationary window within this: start from the fallback values"}, 30);
  auto fb = cal.numbers("fallback_bias", 3, -5, 5, {"m/s^2", "accelerometer bias (body x, y, z) without a calibration"},
                        std::vector<double>{0, 0, 0});
  p.fallback_bias = Eigen::Vector3d(fb[0], fb[1], fb[2]);
  p.fallback_accel_sigma = cal.number("fallback_accel_sigma", 0.0001, 10,
                                      {"m/s^2", "accelerometer noise sigma without a calibration"}, 0.05);
  p.r_from_calibration = cal.choice("r_source", {"calibration", "config"},
                                    "where R comes from: the stationary fixes' spread (eq. 8) or r_sigma",
                                    std::string("calibration")) == "calibration";
  p.min_calibration_fixes = static_cast<int>(
      cal.integer("min_fixes", 2, 100000, {"fixes", "ultrasonic fixes the stationary window needs for R"}, 5));
  p.calibration_min_samples = static_cast<int>(cal.integer(
      "min_samples", 10, 1000000,
      {"samples", "the robot starting early: calibrate from this many still samples (at most samples)"}, 40));
  cal.check(p.calibration_min_samples <= p.calibration_samples, "min_samples",
            "must not exceed samples (" + std::to_string(p.calibration_samples) + ")");
  p.motion_lookback_s = cal.number(
      "motion_lookback_s", 0, 5,
      {"s", "a start of motion seen in the fixes began up to this long before: those samples are not still"}, 0.5);
  CalibrationStore s;
  s.path = cal.string("state_file", "file keeping the calibration for a restart (\"\": nowhere)", std::string());
  s.max_age_s = cal.number("state_max_age_s", 0, 1e9, {"s", "a stored calibration older than this is not used"}, 3600);
  if (store) *store = s;
  cal.finish();
  p.gravity = c.number("gravity", 9.7, 9.9, {"m/s^2", "local gravity, removed from the accelerometer's z"}, 9.80665);
  p.q_scale = c.number("q_scale", 0, 1000, {"1", "factor on the process noise Q from the calibration"}, 1.0);
  p.q_sigma_min = c.number("q_sigma_min", 0, 100, {"m/s^2", "floor of the acceleration noise sigma_a in Q"}, 0.01);
  p.r_sigma = c.number("r_sigma", 0.0001, 10,
                       {"m", "ultrasonic position noise sigma (R) before or without a calibration"}, 0.007);
  p.r_sigma_min = c.number("r_sigma_min", 0.0001, 10, {"m", "floor of the R sigma (at most r_sigma)"}, 0.0015);
  c.check(p.r_sigma_min <= p.r_sigma, "r_sigma_min", "must not exceed r_sigma (" + std::to_string(p.r_sigma) + ")");
  p.initial_velocity_sigma =
      c.number("initial_velocity_sigma", 0.0001, 10, {"m/s", "velocity sigma of the initial state"}, 0.05);
  p.still_velocity_sigma = c.number(
      "still_velocity_sigma", 0.0001, 10,
      {"m/s", "velocity sigma of the initial state when the calibration window ran up to the start (standing)"}, 0.01);
  Config st = c.section("start", "A known start (a dock, a taught pose) instead of the calibration fixes' median.");
  const bool known = st.boolean("known", "begin at position after the calibration (the fixes then correct it)", false);
  const auto sp = st.numbers("position", 2, -100, 100, {"m", "the start, x y in U"}, std::vector<double>{0, 0});
  if (known) p.start_position = Eigen::Vector2d(sp[0], sp[1]);
  p.start_sigma = st.number("sigma_m", 0.0001, 10, {"m", "position sigma of the known start"}, 0.05);
  st.finish();
  Config b = c.section("bias", "Accelerometer bias (body x, y) as filter states.");
  p.estimate_bias = b.boolean("estimate", "estimate the bias as states (false: the calibrated bias is fixed)", true);
  p.bias_walk = b.number("walk", 0, 1, {"m/s^2/sqrt(s)", "bias instability (random walk)"}, 0.0005);
  p.bias_sigma_min = b.number("sigma_min", 0, 1, {"m/s^2", "least bias uncertainty left by calibration"}, 0.003);
  p.bias_sigma_fallback =
      b.number("sigma_fallback", 0.0001, 10, {"m/s^2", "bias uncertainty without a calibration"}, 0.1);
  b.finish();
  Config y = c.section("yaw_error", "Error of the IMU's yaw reference, as a filter state.");
  p.estimate_yaw = y.boolean("estimate", "estimate the yaw error as a state", true);
  p.yaw_walk = y.number("walk", 0, 1, {"rad/sqrt(s)", "random walk of the yaw error"}, 0.003);
  p.yaw_sigma0 = y.number("sigma0", 0, 3.2, {"rad", "yaw error sigma at start"}, 0.02);
  y.finish();
  Config ra =
      c.section("r_adapt", "R from the innovations of good fixes, with the tail the gate turns away (bounded).");
  p.adapt_r = ra.boolean("enabled", "adapt R from the innovations", true);
  p.r_window = static_cast<int>(
      ra.integer("window", 2, 10000,
                 {"fixes", "the running estimate forgets at the rate of a window of this many accepted fixes"}, 40));
  p.r_prior_fixes = static_cast<int>(
      ra.integer("prior_fixes", 0, 10000,
                 {"fixes", "weight of the start-up R (and of r_sigma against the calibration fixes), in fixes"}, 8));
  p.r_sigma_max = ra.number("sigma_max", 0.0001, 10, {"m", "largest adapted R sigma (at least r_sigma_min)"}, 0.03);
  p.r_term_bound = ra.number("term_bound", 1, 1000, {"S", "one fix's term is at most this many S (per axis)"}, 16);
  p.r_rejected_nis_max = ra.number(
      "rejected_nis_max", 0, 1000,
      {"1", "fixes the gate rejected count too up to this NIS: the tail of good fixes (0: accepted only)"}, 27.6);
  ra.finish();
  ra.check(p.r_sigma_max >= p.r_sigma_min, "sigma_max", "must not be below r_sigma_min");
  Config inf = c.section("inflation", "Widen P when good fixes keep being rejected.");
  p.inflate_window = static_cast<int>(inf.integer("window", 1, 1000, {"fixes", "gated fixes looked back over"}, 6));
  p.inflate_after = static_cast<int>(inf.integer(
      "after_rejections", 1, 1000, {"fixes", "rejections within the window that widen P (at most window)"}, 3));
  p.inflate_max_sigma = inf.number("max_sigma_m", 0, 10, {"m", "never widen beyond this position sigma"}, 0.015);
  inf.finish();
  inf.check(p.inflate_after <= p.inflate_window, "after_rejections", "must not exceed window");
  p.stale_memory = static_cast<int>(
      c.integer("stale_memory", 1, 1000, {"fixes", "a fix repeating one of this many last coordinates is stale"}, 4));
  p.confirm_fixes = static_cast<int>(c.integer(
      "confirm_fixes", 0, 100,
      {"fixes",
       "a start not borne out yet (a line of fixes, start_position, < 3 still fixes) is RUNNING once this many in a "
       "row agree"},
      2));
  p.confirm_m = c.number("confirm_m", 0.001, 1, {"m", "how closely the confirming fixes agree"}, 0.02);
  Config g = c.section("gate", "Outlier rejection of fixes (eq. 16-17).");
  p.gate.kind = g.choice("kind", {"paper", "mahalanobis"},
                         "the paper's speed-scaled distance (eq. 16-17, mended) or a chi^2 test",
                         std::string("mahalanobis")) == "paper"
                    ? GateKind::Paper
                    : GateKind::Mahalanobis;
  p.gate.rho = g.number("rho", 0.01, 100, {"1", "paper gate: factor on the expected travel"}, 1.5);
  p.gate.speed_floor_mps =
      g.number("speed_floor_mps", 0, 10, {"m/s", "paper gate: least speed the expected travel assumes"}, 0.05);
  p.gate.min_threshold_m = g.number("min_threshold_m", 0, 10, {"m", "paper gate: least threshold"}, 0.045);
  p.gate.chi2_threshold =
      g.number("chi2_threshold", 0.1, 1000, {"1", "mahalanobis gate: chi^2 bound, 2 dof (18.42: p = 0.9999)"}, 18.42);
  p.gate.reacquire_after = static_cast<int>(g.integer(
      "reacquire_after", 2, 100, {"fixes", "rejected fixes in a row agreeing on one offset: move to them"}, 3));
  p.gate.consistency_m =
      g.number("consistency_m", 0.001, 10, {"m", "how far the innovations of such a run may differ"}, 0.03);
  p.gate.reacquire_max_drift_mps =
      g.number("reacquire_max_drift_mps", 0, 10, {"m/s", "plus this much change of the offset per second"}, 0.1);
  p.gate.reacquire_max_rate_mps = g.number(
      "reacquire_max_rate_mps", 0, 10,
      {"m/s", "or an offset growing steadily up to this fast: a wrong velocity, corrected too (0: offsets only)"}, 0.5);
  p.gate.reacquire_window_s =
      g.number("reacquire_window_s", 0.1, 60, {"s", "rejections older than this are not part of a run"}, 2.0);
  p.reacquire_velocity_sigma =
      g.number("reacquire_velocity_sigma_mps", 0, 10,
               {"m/s", "added to the velocity's uncertainty on an offset's reacquisition"}, 0.0);
  p.reacquire_reset_s = g.number(
      "reacquire_reset_s", 0, 600,
      {"s", "a second reacquisition within this: velocity and bias get their start-up uncertainty back (0: never)"},
      0.0);
  g.finish();
  Config ts = c.section("track_start",
                        "A start from fixes alone (a restart that took up the stored calibration while the robot "
                        "drives): once a few recent fixes agree on one constant-velocity line.");
  p.track_start.min_fixes =
      static_cast<int>(ts.integer("min_fixes", 2, 20, {"fixes", "members of the line, the newest fix among them"}, 3));
  p.track_start.window_s =
      ts.number("window_s", 0.1, 60, {"s", "fixes older than this before the newest take no part"}, 2.0);
  p.track_start.tolerance_m = ts.number(
      "tolerance_m", 0, 1, {"m", "a member's distance from the line, on top of 3 sigma of the fix noise"}, 0.02);
  p.track_start.max_speed_mps = ts.number("max_speed_mps", 0.01, 10, {"m/s", "a faster line is no robot's"}, 0.5);
  p.track_start.min_span_s =
      ts.number("min_span_s", 0, 60, {"s", "the members' stamps span at least this (a velocity needs time)"}, 0.2);
  ts.finish();
  ts.check(p.track_start.min_span_s < p.track_start.window_s, "min_span_s", "must be below window_s");
  Config zv = c.section("zero_velocity",
                        "While the robot stands (the filter's speed near zero, the IMU without acceleration or "
                        "rotation), a zero velocity is a measurement.");
  p.zupt = zv.boolean("enabled", "apply zero-velocity updates while standing", true);
  p.zupt_window =
      static_cast<int>(zv.integer("window", 2, 10000, {"samples", "IMU samples the stillness is judged over"}, 20));
  p.zupt_speed_max = zv.number("speed_max_mps", 0, 1,
                               {"m/s",
                                "the filter's speed plus twice its sigma must be below this (a cruising "
                                "robot has a quiet IMU too)"},
                               0.01);
  p.zupt_accel_max =
      zv.number("accel_max", 0, 10, {"m/s^2", "largest mean acceleration (in U, bias removed) over the window"}, 0.02);
  p.zupt_rate_max =
      zv.number("rate_max", 0, 10, {"rad/s", "largest mean yaw rate (gyro bias removed) over the window"}, 0.02);
  p.zupt_sigma = zv.number("sigma_mps", 0.0001, 1, {"m/s", "sigma of the zero-velocity measurement"}, 0.002);
  p.zupt_release_nis = zv.number(
      "release_nis", 0, 1e9,
      {"1", "a fix this far off (NIS, and not beyond r_adapt.rejected_nis_max) ends a stand: a start the IMU missed"},
      9.21);
  p.zupt_release_s =
      zv.number("release_s", 0, 60, {"s", "how soon after the last update such a fix ends the stand"}, 1.0);
  p.zupt_hold_s = zv.number("hold_s", 0, 600, {"s", "no zero-velocity update for this long after a release"}, 2.0);
  zv.finish();
  Config ls = c.section("no_side_slip",
                        "A wheeled robot does not slide sideways: once the fixes show that it moves so, and how the "
                        "IMU is mounted on it (turned, ahead of the wheels' axis), its lateral velocity is a "
                        "measurement.");
  p.lateral = ls.boolean("enabled", "apply the no-side-slip measurement once the fixes bear it out", false);
  p.lateral_every =
      static_cast<int>(ls.integer("every", 1, 10000, {"samples", "IMU samples between two such measurements"}, 20));
  p.side_slip.sigma =
      ls.number("sigma_mps", 0.0001, 1, {"m/s", "what the constraint leaves: wheel slip, a bumpy floor"}, 0.005);
  p.side_slip.windows = static_cast<int>(ls.integer(
      "check_pairs", 2, 1000, {"pairs", "fix pairs ~1 s apart whose lateral motion the check averages"}, 30));
  p.side_slip.on_nis =
      ls.number("on_nis", 0.1, 100, {"1", "their mean chi^2 (1 dof) at or below this: the constraint is applied"}, 2.0);
  p.side_slip.off_nis = ls.number("off_nis", 0.1, 100, {"1", "above this: the constraint is withdrawn"}, 4.0);
  p.lateral_guard = ls.boolean(
      "guard", "run the filter without the constraint beside it, and hand over to it when they part (twice the work)",
      true);
  p.lateral_guard_chi2 =
      ls.number("guard_chi2", 1, 1e6,
                {"1", "chi^2 (2 dof) of the two positions' difference that parts them (2 fixes in a row)"}, 13.8);
  ls.finish();
  ls.check(p.side_slip.on_nis < p.side_slip.off_nis, "on_nis", "must be below off_nis");
  p.latency_compensation =
      c.boolean("latency_compensation", "apply a late fix at its own time and re-predict to now", true);
  p.history_s = c.number("history_s", 0.01, 10, {"s", "IMU history kept for late fixes"}, 1.0);
  // below a few IMU periods every sample is a "gap"
  p.max_imu_gap_s =
      c.number("max_imu_gap_s", 0.02, 10, {"s", "a longer silence of the IMU is a gap, not one step"}, 0.1);
  p.fix_timeout_s = c.number("fix_timeout_s", 0.01, 3600, {"s", "no accepted fix for this long: DEAD_RECKONING"}, 2.0);
  p.yaw_offset = c.number("yaw_offset", -M_PI, M_PI, {"rad", "yaw of U in the IMU's yaw reference"}, 0.0);
  return p;
}

std::optional<Calibration> read_calibration(const std::string& path, std::string* error) {
  std::ifstream probe(path);
  if (!probe) {
    if (error) *error = "no stored calibration";
    return std::nullopt;
  }
  try {
    const YAML::Node n = YAML::LoadFile(path);
    auto vec = [&](const char* key, size_t len) {
      auto v = n[key].as<std::vector<double>>();
      if (v.size() != len) throw std::runtime_error(std::string(key) + " has the wrong length");
      for (double x : v)
        if (!std::isfinite(x)) throw std::runtime_error(std::string(key) + " is not finite");
      return v;
    };
    Calibration c;
    c.utime = n["utime"].as<int64_t>();
    auto b = vec("accel_bias", 3), g = vec("gyro_bias", 3), a = vec("accel_sigma", 2), f = vec("fix_sigma", 2);
    c.accel_bias = Eigen::Vector3d(b[0], b[1], b[2]);
    c.gyro_bias = Eigen::Vector3d(g[0], g[1], g[2]);
    c.accel_sigma = Eigen::Vector2d(a[0], a[1]);
    c.fix_sigma = Eigen::Vector2d(f[0], f[1]);
    if ((c.accel_sigma.array() <= 0).any() || (c.fix_sigma.array() <= 0).any())
      throw std::runtime_error("sigmas must be positive");
    return c;
  } catch (const std::exception& e) {
    if (error) *error = path + ": " + e.what();
    return std::nullopt;
  }
}

bool write_calibration(const std::string& path, const Calibration& c) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream f(tmp);
    if (!f) return false;
    f.precision(12);
    f << "# tandem ekf start-up calibration (written by the ekf service; read on restart)\n"
      << "utime: " << c.utime << "\n"
      << "accel_bias: [" << c.accel_bias.x() << ", " << c.accel_bias.y() << ", " << c.accel_bias.z() << "]\n"
      << "gyro_bias: [" << c.gyro_bias.x() << ", " << c.gyro_bias.y() << ", " << c.gyro_bias.z() << "]\n"
      << "accel_sigma: [" << c.accel_sigma.x() << ", " << c.accel_sigma.y() << "]\n"
      << "fix_sigma: [" << c.fix_sigma.x() << ", " << c.fix_sigma.y() << "]\n";
    if (!f) return false;
  }
  return std::rename(tmp.c_str(), path.c_str()) == 0;  // atomic: never a half-written file
}

namespace {

int8_t status_of(Phase p) {
  switch (p) {
    case Phase::Calibrating:
      return ekf_state_t::CALIBRATING;
    case Phase::Running:
      return ekf_state_t::RUNNING;
    case Phase::DeadReckoning:
      return ekf_state_t::DEAD_RECKONING;
  }
  return ekf_state_t::CALIBRATING;
}

// The last kWindow gated fixes: mean NIS and the gate's acceptance rate, for STATUS.
class GateMonitor {
 public:
  static constexpr int kWindow = 50;
  void add(double nis, bool accepted) {
    window_.push_back({std::min(nis, 1000.0), accepted});  // one wild outlier must not swamp the mean
    if (static_cast<int>(window_.size()) > kWindow) window_.pop_front();
  }
  int count() const { return static_cast<int>(window_.size()); }
  double nis_mean() const {
    double s = 0;
    int n = 0;
    for (const auto& [nis, ok] : window_)
      if (ok) {  // accepted fixes: the rejected ones are outliers, whose NIS says nothing about P
        s += nis;
        ++n;
      }
    return n ? s / n : 0.0;
  }
  double accepted_share() const {
    int n = 0;
    for (const auto& e : window_) n += e.second;
    return window_.empty() ? 1.0 : static_cast<double>(n) / static_cast<double>(window_.size());
  }
  int64_t nis_mean_x1000() const { return std::lround(1000 * nis_mean()); }
  int64_t accepted_permille() const { return std::lround(1000 * accepted_share()); }

 private:
  std::deque<std::pair<double, bool>> window_;
};

class EkfNode : public Node {
 public:
  explicit EkfNode(const Config& c) : filter_(parse_ekf_params(c, &store_)) {}

  void start(NodeContext& ctx) override {
    ctx.advertise(channel::kEkfState);
    ctx.status().on_report([this](StatusCounters& st) { report_status(st); });
    ctx.subscribe<imu_t>(channel::kImu, [this, &ctx](const imu_t& m) {
      if (const char* why = check_imu(m)) return ctx.status().drop_bad_input(why);
      const bool first = !imu_gate_.last();
      if (!imu_gate_.admit(m.utime, ctx.now(), ctx.status())) return;
      if (first) restore(ctx, m.utime);
      imu_lost_.see(m.seq, ctx.status());
      ImuSample s;
      s.utime = m.utime;
      s.accel_body = vec3(m.linear_accel);
      s.gyro_body = vec3(m.angular_velocity);
      if (m.has_orientation) s.orientation = quat_from_wxyz(m.orientation);
      filter_.on_imu(s);
      if (!store_.path.empty() && !stored_) {
        if (auto cal = filter_.calibration()) {
          stored_ = true;
          if (!write_calibration(store_.path, *cal)) ctx.status().count("calibration_store_failed");
        }
      }
      publish(ctx);
    });
    ctx.subscribe<position_fix_t>(channel::kUltrasonic, [this, &ctx](const position_fix_t& m) {
      if (const char* why = check_fix(m)) return ctx.status().drop_bad_input(why);
      if (!fix_gate_.admit(m.utime, ctx.now(), ctx.status())) return;
      fix_lost_.see(m.seq, ctx.status());
      if (m.flags & position_fix_t::FLAG_NOT_AVAILABLE) return ctx.status().count("fix_not_available");
      filter_.on_fix(Fix{m.utime, Eigen::Vector2d(m.position[0], m.position[1])});
      // summarised at the 1 Hz report (report_status), from the window as the last fix left it
      if (const auto& in = filter_.last_innovation()) consistency_.add(in->nis, in->accepted);
    });
  }

 private:
  void publish(NodeContext& ctx) {
    // one message kept and filled anew (every field is set below): zeroing 216 bytes for each of
    // 200 messages a second was half of this node's own time in a replay (perf)
    ekf_state_t& out = out_;
    const Phase phase = filter_.phase();
    out.utime = filter_.time();
    out.status = status_of(phase);
    Eigen::Map<Eigen::Matrix<double, 4, 1>>(out.state) = filter_.state();
    Eigen::Map<Eigen::Matrix<double, 4, 4, Eigen::RowMajor>>(out.covariance) = filter_.covariance();
    if (phase == Phase::Calibrating) {
      // not usable yet, and the covariance says so too (σ 100 m, 100 m/s) for a reader that only looks at it
      Eigen::Map<Eigen::Matrix<double, 4, 4, Eigen::RowMajor>>(out.covariance) = Eigen::Matrix4d::Identity() * 1e4;
    }
    out.last_fix_utime = filter_.last_fix_utime();
    const Counters& c = filter_.counters();
    out.fixes_accepted = c.accepted;
    out.fixes_rejected_outlier = c.rejected_outlier;
    out.fixes_rejected_stale = c.rejected_stale;
    out.fixes_rejected_late = c.rejected_late;
    out.reacquisitions = c.reacquisitions;
    to_array(filter_.bias(), out.bias_body);
    ctx.publish(channel::kEkfState, out);
  }

  // STATUS's counters and state, at its 1 Hz report (not on every 200 Hz EKF_STATE)
  void report_status(StatusCounters& st) {
    // consistency in operation: mean NIS of the last gated fixes (2 for a filter whose
    // covariance describes its error) and the share the gate accepted, once a fix was gated
    if (consistency_.count() > 0) {
      st.set("nis_mean_x1000", consistency_.nis_mean_x1000());
      st.set("gate_accepted_permille", consistency_.accepted_permille());
    }
    if (!imu_gate_.last()) return;  // nothing to say before the first IMU sample
    const Counters& c = filter_.counters();
    st.set("fixes_accepted", c.accepted);
    st.set("fixes_rejected_outlier", c.rejected_outlier);
    st.set("fixes_rejected_stale", c.rejected_stale);
    st.set("fixes_rejected_late", c.rejected_late);
    st.set("reacquisitions", c.reacquisitions);
    st.set("imu_gaps", c.imu_gaps);
    st.set("covariance_inflations", c.inflations);
    st.set("zero_velocity_updates", c.still_updates);
    st.set("zero_velocity_releases", c.still_releases);
    st.set("side_slip_updates", c.side_slip_updates);
    st.set("side_slip_withdrawals", c.side_slip_withdrawals);
    st.set("side_slip_suspensions", c.side_slip_suspensions);
    st.set("side_slip_takeovers", c.side_slip_adoptions);
    st.set("side_slip_verified", filter_.side_slip_verified() ? 1 : 0);
    const Eigen::Vector3d b = filter_.bias();
    st.set("bias_x_um_s2", std::lround(b.x() * 1e6));
    st.set("bias_y_um_s2", std::lround(b.y() * 1e6));
    st.set("yaw_correction_mrad", std::lround(filter_.yaw_correction() * 1e3));
    switch (filter_.phase()) {
      case Phase::Calibrating:
        // which wait it is: the IMU's calibration, a line of fixes to start from, fixes that agree
        st.set_state(status_t::DEGRADED, !filter_.calibrated()     ? "calibrating"
                                         : !filter_.has_position() ? "calibrated; waiting for fixes on one line"
                                                                   : "started; waiting for fixes that agree");
        break;
      case Phase::DeadReckoning:
        st.set_state(status_t::DEGRADED, "no accepted fix: dead reckoning");
        break;
      case Phase::Running: {
        std::string consistency;  // ", NIS …, … % of fixes accepted" once the window is half full
        if (consistency_.count() >= GateMonitor::kWindow / 2) {
          char b[96];
          std::snprintf(b, sizeof b, ", NIS %.2f, %.0f %% of fixes accepted", consistency_.nis_mean(),
                        100 * consistency_.accepted_share());
          consistency = b;
        }
        st.set_state(status_t::OK,
                     (c.calibration_fallback ? "running (calibration fell back to config)" : "running") + consistency);
        break;
      }
    }
  }

  // A restarted service takes up the calibration it made before, if it is recent: the robot may
  // be moving now, and a new stationary window may be far off.
  void restore(NodeContext& ctx, Utime first_imu) {
    if (store_.path.empty()) return;
    std::string why;
    const auto cal = read_calibration(store_.path, &why);
    if (!cal) return ctx.status().count("calibration_not_restored");
    if (std::fabs(to_seconds(first_imu - cal->utime)) > store_.max_age_s)
      return ctx.status().count("calibration_too_old");
    filter_.preset_calibration(*cal);
    stored_ = true;  // it is already on disk
    ctx.status().count("calibration_restored");
  }

  CalibrationStore store_;  // before filter_: the constructor fills it while building filter_
  EkfFilter filter_;
  bool stored_ = false;
  // IMU gaps past 2 s are restarts; fixes may pause for a long blackout, and repeat (stale)
  UtimeGate imu_gate_{channel::kImu, {2.0, 2.0, 10, false}};
  UtimeGate fix_gate_{channel::kUltrasonic, {120.0, 2.0, 5, true}};
  SeqGapCounter imu_lost_{channel::kImu}, fix_lost_{channel::kUltrasonic};
  GateMonitor consistency_;
  ekf_state_t out_{};  // the EKF_STATE being published (publish sets every field)
};

}  // namespace

NodeSpec ekf_spec() {
  return {"ekf", [](const Config& c, const Config&) { return std::make_unique<EkfNode>(c); }};
}

}  // namespace tandem::ekf
