#include "node.hpp"

#include <tandem/channels.hpp>
#include <tandem/ekf_state_t.hpp>
#include <tandem/frames.hpp>
#include <tandem/validate.hpp>

namespace tandem::ekf {

std::string check_imu(const imu_t& m, Utime last_utime) {
  if (!all_finite(m.linear_accel) || !all_finite(m.angular_velocity) || !all_finite(m.orientation))
    return "IMU: non-finite value";
  if (!all_within(m.linear_accel, 160.0) || !all_within(m.angular_velocity, 35.0)) return "IMU: value out of range";
  if (m.has_orientation) {
    const double n = std::sqrt(m.orientation[0] * m.orientation[0] + m.orientation[1] * m.orientation[1] +
                               m.orientation[2] * m.orientation[2] + m.orientation[3] * m.orientation[3]);
    if (std::fabs(n - 1.0) > 0.1) return "IMU: orientation not a unit quaternion";
  }
  if (m.utime <= last_utime) return "IMU: utime not increasing";
  return "";
}

std::string check_fix(const position_fix_t& m, Utime last_utime) {
  if (!all_finite(m.position)) return "ULTRASONIC: non-finite value";
  if (!all_within(m.position, 1000.0)) return "ULTRASONIC: position out of range";
  if (m.utime < last_utime) return "ULTRASONIC: utime going backwards";
  return "";
}

EkfParams parse_ekf_params(const Config& c) {
  EkfParams p;
  Config cal = c.section("calibration");
  p.calibration_samples = static_cast<int>(cal.integer("samples", 10, 1000000));
  p.stationary_accel_std_max = cal.number("stationary_accel_std_max", 0.001, 10);
  p.calibration_timeout_s = cal.number("timeout_s", 0.1, 3600);
  auto fb = cal.numbers("fallback_bias", 3, -5, 5);
  p.fallback_bias = Eigen::Vector3d(fb[0], fb[1], fb[2]);
  p.fallback_accel_sigma = cal.number("fallback_accel_sigma", 0.0001, 10);
  p.r_from_calibration = cal.choice("r_source", {"calibration", "config"}) == "calibration";
  p.min_calibration_fixes = static_cast<int>(cal.integer("min_fixes", 2, 100000));
  cal.finish();
  p.gravity = c.number("gravity", 9.7, 9.9);
  p.q_scale = c.number("q_scale", 0, 1000);
  p.q_sigma_min = c.number("q_sigma_min", 0, 100);
  p.r_sigma = c.number("r_sigma", 0.0001, 10);
  p.r_sigma_min = c.number("r_sigma_min", 0.0001, 10);
  p.initial_velocity_sigma = c.number("initial_velocity_sigma", 0.0001, 10);
  Config g = c.section("gate");
  p.gate.kind = g.choice("kind", {"paper", "mahalanobis"}) == "paper" ? GateKind::Paper : GateKind::Mahalanobis;
  p.gate.rho = g.number("rho", 0.01, 100);
  p.gate.speed_floor_mps = g.number("speed_floor_mps", 0, 10);
  p.gate.min_threshold_m = g.number("min_threshold_m", 0, 10);
  p.gate.chi2_threshold = g.number("chi2_threshold", 0.1, 1000);
  p.gate.reacquire_after = static_cast<int>(g.integer("reacquire_after", 2, 100));
  p.gate.consistency_m = g.number("consistency_m", 0.001, 10);
  p.gate.reacquire_max_speed_mps = g.number("reacquire_max_speed_mps", 0, 10);
  g.finish();
  p.latency_compensation = c.boolean("latency_compensation");
  p.history_s = c.number("history_s", 0.01, 10);
  p.max_imu_gap_s = c.number("max_imu_gap_s", 0.001, 10);
  p.fix_timeout_s = c.number("fix_timeout_s", 0.01, 3600);
  p.yaw_offset = c.number("yaw_offset", -M_PI, M_PI);
  return p;
}

namespace {

int8_t status_of(Phase p) {
  switch (p) {
    case Phase::Calibrating: return ekf_state_t::CALIBRATING;
    case Phase::Running: return ekf_state_t::RUNNING;
    case Phase::DeadReckoning: return ekf_state_t::DEAD_RECKONING;
  }
  return ekf_state_t::CALIBRATING;
}

class EkfNode : public Node {
 public:
  explicit EkfNode(const Config& c) : filter_(parse_ekf_params(c)) {}

  void start(NodeContext& ctx) override {
    ctx.advertise(channel::kEkfState);
    ctx.subscribe<imu_t>(channel::kImu, [this, &ctx](const imu_t& m) {
      if (auto why = check_imu(m, last_imu_); !why.empty()) return ctx.status().drop_bad_input(why);
      last_imu_ = m.utime;
      ImuSample s;
      s.utime = m.utime;
      s.accel_body = vec3(m.linear_accel);
      s.gyro_body = vec3(m.angular_velocity);
      if (m.has_orientation) s.orientation = quat_from_wxyz(m.orientation);
      filter_.on_imu(s);
      publish(ctx);
    });
    ctx.subscribe<position_fix_t>(channel::kUltrasonic, [this, &ctx](const position_fix_t& m) {
      if (auto why = check_fix(m, last_fix_); !why.empty()) return ctx.status().drop_bad_input(why);
      if (m.flags & position_fix_t::FLAG_NOT_AVAILABLE) return ctx.status().count("fix_not_available");
      last_fix_ = m.utime;
      filter_.on_fix(Fix{m.utime, Eigen::Vector2d(m.position[0], m.position[1])});
    });
  }

 private:
  void publish(NodeContext& ctx) {
    ekf_state_t out{};
    out.utime = filter_.time();
    out.status = status_of(filter_.phase());
    Eigen::Map<Eigen::Matrix<double, 4, 1>>(out.state) = filter_.state();
    Eigen::Map<Eigen::Matrix<double, 4, 4, Eigen::RowMajor>>(out.covariance) = filter_.covariance();
    out.last_fix_utime = filter_.last_fix_utime();
    const Counters& c = filter_.counters();
    out.fixes_accepted = c.accepted;
    out.fixes_rejected_outlier = c.rejected_outlier;
    out.fixes_rejected_stale = c.rejected_stale;
    out.fixes_rejected_late = c.rejected_late;
    out.reacquisitions = c.reacquisitions;
    to_array(filter_.bias(), out.bias_body);
    ctx.publish(channel::kEkfState, out);

    StatusCounters& st = ctx.status();
    st.set("fixes_accepted", c.accepted);
    st.set("fixes_rejected_outlier", c.rejected_outlier);
    st.set("fixes_rejected_stale", c.rejected_stale);
    st.set("fixes_rejected_late", c.rejected_late);
    st.set("reacquisitions", c.reacquisitions);
    st.set("imu_gaps", c.imu_gaps);
    switch (filter_.phase()) {
      case Phase::Calibrating: st.set_state(status_t::DEGRADED, "calibrating"); break;
      case Phase::DeadReckoning: st.set_state(status_t::DEGRADED, "no accepted fix: dead reckoning"); break;
      case Phase::Running:
        st.set_state(status_t::OK, c.calibration_fallback ? "running (calibration fell back to config)" : "running");
        break;
    }
  }

  EkfFilter filter_;
  Utime last_imu_ = 0, last_fix_ = 0;
};

}  // namespace

NodeSpec ekf_spec() {
  return {"ekf", [](const Config& c, const Config&) { return std::make_unique<EkfNode>(c); }};
}

}  // namespace tandem::ekf
