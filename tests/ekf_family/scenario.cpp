#include "scenario.hpp"

#include "ultrasonic/beacon_model.hpp"

#include <tandem/frames.hpp>
#include <tandem/rng.hpp>

#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <cmath>
#include <sstream>

namespace tandem::ekf_family {
namespace {

constexpr double kStep = 0.001;  // s, path integration grid
const Eigen::Vector2d kCentre(0.8, -0.8);
// the cell's beacons (as on the table corners of the paper's cell) and the mobile beacon height
const std::array<Eigen::Vector3d, 4> kBeacons{Eigen::Vector3d(0, 0, 0.35), Eigen::Vector3d(1.6, 0, 0.35),
                                              Eigen::Vector3d(1.6, -1.6, 0.35), Eigen::Vector3d(0, -1.6, 0.35)};
constexpr double kMobileZ = 0.19;

// 0 -> 1 over [t0, t0 + T] with a cosine profile (continuous first derivative)
double ramp(double t, double t0, double T) {
  if (t <= t0) return 0;
  if (t >= t0 + T) return 1;
  return 0.5 * (1 - std::cos(M_PI * (t - t0) / T));
}

// linear ramp of a curvature step of width w centred on the boundary b: 0 before, 1 after
double soft_step(double s, double b, double w) { return std::clamp((s - b) / w + 0.5, 0.0, 1.0); }

double speed_at(const ScenarioSpec& sp, double t) {
  const double T = M_PI * sp.speed_mps / (2 * sp.accel_mps2);  // peak acceleration = accel_mps2
  double v = sp.speed_mps * ramp(t, sp.stationary_s, T);
  if (sp.path == PathKind::RandomSmooth)
    v *= 1 + 0.25 * std::sin(2 * M_PI * t / 13.0 + static_cast<double>(sp.seed % 7));
  for (const auto& s : sp.stops) v *= (1 - ramp(t, s.start_s - T, T)) + ramp(t, s.start_s + s.duration_s, T);
  return std::min(v, 0.2);
}

struct PathState {
  Eigen::Vector2d p = Eigen::Vector2d::Zero();
  double psi = 0, s = 0;
};

class Curvature {
 public:
  Curvature(const ScenarioSpec& sp, Rng& rng) : sp_(sp) {
    for (int k = 0; k < 3; ++k) {
      amp_[k] = rng.uniform(0.5, 3.0) * (rng.chance(0.5) ? 1 : -1);
      wavelength_[k] = rng.uniform(0.3, 1.5);
      phase_[k] = rng.uniform(0, 2 * M_PI);
    }
  }
  double at(const PathState& st) const {
    const double w = 0.05;  // m, transition of the curvature (a real robot cannot step it)
    switch (sp_.path) {
      case PathKind::LinesUturns: {
        const double L = sp_.straight_m, r = sp_.size_m, lap = 2 * L + 2 * M_PI * r;
        const double s = std::fmod(st.s, lap);
        // straight [0, L), turn [L, L + pi r), straight, turn [2L + pi r, lap); the curvature ramps
        // linearly across each boundary (centred on it, so every turn still turns by pi)
        double on = soft_step(s, L, w) - soft_step(s, L + M_PI * r, w) + soft_step(s, 2 * L + M_PI * r, w) -
                    soft_step(s, lap, w);
        if (s < w / 2) on += 0.5 - s / w;  // the end of the previous lap's last ramp
        return on / r;
      }
      case PathKind::FigureEight: {
        const double R = sp_.size_m, lobe = 2 * M_PI * R;
        const double s = std::fmod(st.s, 2 * lobe);
        // +1/R on the first lobe, -1/R on the second, linear through each crossing
        double sign = 1 - 2 * soft_step(s, lobe, w) + 2 * soft_step(s, 2 * lobe, w);
        if (s < w / 2) sign -= 1 - 2 * s / w;
        return sign / R;
      }
      case PathKind::RandomSmooth: {
        double k = 0;
        for (int i = 0; i < 3; ++i) k += amp_[i] * std::sin(2 * M_PI * st.s / wavelength_[i] + phase_[i]);
        // steer back towards the cell centre when it wanders off
        const Eigen::Vector2d c = kCentre - st.p;
        const double out = std::clamp((c.norm() - sp_.size_m) / 0.1, 0.0, 1.0);
        // (continuous in the heading error: sin turns towards it, the cos^2 term turns left when
        // heading away, where sin alone would hesitate)
        const double e = std::atan2(c.y(), c.x()) - st.psi;
        const double away = std::max(0.0, -std::cos(e));
        k = (1 - out) * k + out * 6.0 * (std::sin(e) + away * away);
        return std::clamp(k, -1 / 0.12, 1 / 0.12);
      }
    }
    return 0;
  }

 private:
  const ScenarioSpec& sp_;
  std::array<double, 3> amp_{}, wavelength_{}, phase_{};
};

// a Gauss-Markov process: stationary sigma, correlation time tau
struct GaussMarkov {
  double sigma, tau, x = 0;
  GaussMarkov(double s, double t, Rng& rng) : sigma(s), tau(t) { x = rng.normal(s); }
  double step(double dt, Rng& rng) {
    if (sigma <= 0) return 0;
    const double a = std::exp(-dt / tau);
    x = a * x + sigma * std::sqrt(1 - a * a) * rng.normal(1.0);
    return x;
  }
};

bool overlaps(const std::vector<Interval>& v, double a, double b, double margin) {
  for (const auto& i : v)
    if (a < i.start_s + i.duration_s + margin && b + margin > i.start_s) return true;
  return false;
}

}  // namespace

const char* path_name(PathKind k) {
  switch (k) {
    case PathKind::LinesUturns:
      return "lines_uturns";
    case PathKind::FigureEight:
      return "figure_eight";
    case PathKind::RandomSmooth:
      return "random_smooth";
  }
  return "?";
}

std::string ScenarioSpec::describe() const {
  std::ostringstream o;
  o.precision(3);
  o << "seed " << seed << ": " << path_name(path) << " " << speed_mps << " m/s, still " << stationary_s << " s, "
    << stops.size() << " stops; imu " << imu_rate_hz << " Hz noise " << accel_noise << " walk " << accel_bias_walk
    << (has_orientation ? "" : " no-orientation") << "; fixes " << fix_rate_hz << " Hz range noise " << range_noise
    << " colour " << bias_sigma << "/" << bias_tau_s << " s, outliers " << outlier_rate << ", stale " << stale_rate
    << " (fresh " << stale_fresh_share << "), latency " << latency_s << "±" << latency_jitter_s << ", "
    << blackouts.size() << " blackouts, " << kidnaps.size() << " kidnaps";
  return o.str();
}

ScenarioSpec draw_spec(uint64_t seed) {
  Rng r(seed * 0x9E3779B97F4A7C15ull + 12345);
  ScenarioSpec s;
  s.seed = seed;
  s.path = static_cast<PathKind>(r.index(3));
  s.speed_mps = r.uniform(0.05, 0.2);
  s.accel_mps2 = r.uniform(0.1, 0.4);
  s.stationary_s = r.chance(0.5) ? r.uniform(0.5, 2.5) : r.uniform(3.0, 10.0);
  s.heading0 = r.uniform(-M_PI, M_PI);
  switch (s.path) {
    case PathKind::LinesUturns:
      s.size_m = r.uniform(0.1, 0.3);
      s.straight_m = r.uniform(0.3, 0.8);
      break;
    case PathKind::FigureEight:
      s.size_m = r.uniform(0.18, 0.32);
      break;
    case PathKind::RandomSmooth:
      s.size_m = r.uniform(0.25, 0.5);
      break;
  }
  std::vector<Interval> events;  // stops, blackouts and kidnaps kept apart
  auto place = [&](double dur, double margin) -> std::optional<double> {
    for (int tries = 0; tries < 20; ++tries) {
      const double t = r.uniform(s.stationary_s + 4, s.duration_s - dur - 6);
      if (!overlaps(events, t, t + dur, margin)) {
        events.push_back({t, dur});
        return t;
      }
    }
    return std::nullopt;
  };
  for (int i = r.index(3); i > 0; --i)
    if (auto t = place(r.uniform(1.0, 4.0), 1.0)) s.stops.push_back({*t, events.back().duration_s});
  // IMU
  const double rates[] = {100, 200, 200};
  s.imu_rate_hz = rates[r.index(3)];
  s.accel_bias = Eigen::Vector3d(r.uniform(-0.15, 0.15), r.uniform(-0.15, 0.15), r.uniform(-0.15, 0.15));
  // white noise density 0.3-3 mg/sqrt(Hz), log-uniform (from a good MEMS part to a cheap one)
  s.accel_noise = 0.003 * std::pow(10.0, r.uniform(-1, 0)) * std::sqrt(s.imu_rate_hz);
  s.accel_bias_walk = r.chance(0.5) ? 0.0 : r.uniform(0.0001, 0.0008);  // MEMS-class bias instability
  s.tilt_rad = r.uniform(0, 0.005);
  s.tilt_axis = r.uniform(-M_PI, M_PI);
  s.gyro_bias = r.uniform(-0.005, 0.005);
  s.gyro_noise = r.uniform(0.001, 0.005);
  r.chance(0.85);  // (was: IMUs without orientation; the filter needs the fused yaw)
  s.has_orientation = true;
  s.yaw_noise = r.uniform(0, 0.004);
  s.yaw_drift = r.uniform(-0.001, 0.001);
  // ultrasonic
  s.fix_rate_hz = r.uniform(2.0, 8.0);
  s.range_noise = r.uniform(0.002, 0.010);
  for (int i = 0; i < 4; ++i) s.range_bias[i] = r.uniform(-0.0015, 0.0015);
  s.scale_sigma = r.uniform(0, 0.0003);
  s.scale_tau_s = r.uniform(20, 120);
  if (r.chance(0.4)) {
    s.bias_sigma = r.uniform(0.0005, 0.0025);
    s.bias_tau_s = r.uniform(5, 40);
  }
  s.outlier_rate = r.uniform(0, 0.10);
  s.stale_rate = r.uniform(0, 0.08);
  s.stale_fresh_share = r.uniform(0, 1);
  s.latency_s = r.uniform(0, 0.3);
  s.latency_jitter_s = r.uniform(0, 0.03);
  for (int i = r.index(3); i > 0; --i)
    if (auto t = place(r.uniform(1.0, 8.0), 4.0)) s.blackouts.push_back({*t, events.back().duration_s});
  if (r.chance(0.35))
    if (auto t = place(0.0, 8.0)) {
      const double a = r.uniform(-M_PI, M_PI), d = r.uniform(0.1, 0.5);
      s.kidnaps.push_back({*t, d * Eigen::Vector2d(std::cos(a), std::sin(a))});
    }
  return s;
}

Scenario generate(const ScenarioSpec& sp) {
  Rng rng(sp.seed * 0xD1B54A32D192ED03ull + 777);
  Scenario sc;
  sc.spec = sp;
  sc.start = 1'700'000'000'000'000;
  sc.motion_start_s = sp.stationary_s;
  const Curvature curvature(sp, rng);

  // -- the path on a 1 kHz grid: a unicycle following the curvature at the scheduled speed
  PathState st;
  const Eigen::Vector2d t0(std::cos(sp.heading0), std::sin(sp.heading0)), n0(-t0.y(), t0.x());
  switch (sp.path) {
    case PathKind::LinesUturns:  // mid-way along the first straight
      st.p = kCentre - sp.size_m * n0;
      st.s = 0.5 * sp.straight_m;
      break;
    case PathKind::FigureEight:
      st.p = kCentre;
      break;
    case PathKind::RandomSmooth:
      st.p = kCentre + Eigen::Vector2d(rng.uniform(-0.15, 0.15), rng.uniform(-0.15, 0.15));
      break;
  }
  st.psi = sp.heading0;
  const int steps = static_cast<int>(std::round(sp.duration_s / kStep));
  struct Grid {
    Eigen::Vector2d p, v, a;
    double psi, rate;
  };
  std::vector<Grid> g(static_cast<size_t>(steps) + 1);
  size_t next_kidnap = 0;
  for (int i = 0; i <= steps; ++i) {
    const double t = i * kStep;
    const double v = speed_at(sp, t);
    const double dv = (speed_at(sp, t + 1e-4) - speed_at(sp, t - 1e-4)) / 2e-4;
    const double k = curvature.at(st);
    const Eigen::Vector2d tan(std::cos(st.psi), std::sin(st.psi)), nor(-tan.y(), tan.x());
    g[static_cast<size_t>(i)] = {st.p, v * tan, dv * tan + v * v * k * nor, st.psi, v * k};
    if (sp.lever_m != 0) {  // the tracked point ahead of the axis: it slides sideways in a turn
      Grid& x = g[static_cast<size_t>(i)];
      x.p += sp.lever_m * tan;
      x.v += sp.lever_m * x.rate * nor;
    }
    // exact arc over the step at constant speed and curvature
    const double dpsi = v * k * kStep, mid = st.psi + 0.5 * dpsi;
    st.p += v * kStep * Eigen::Vector2d(std::cos(mid), std::sin(mid));
    st.psi = wrap_angle(st.psi + dpsi);
    st.s += v * kStep;
    if (next_kidnap < sp.kidnaps.size() && t + kStep > sp.kidnaps[next_kidnap].time_s)
      st.p += sp.kidnaps[next_kidnap++].jump;  // picked up and put down elsewhere
  }
  if (sp.lever_m != 0)  // the point's acceleration, from its velocity (centripetal and turn-rate terms)
    for (int i = 1; i < steps; ++i) {
      auto& x = g[static_cast<size_t>(i)];
      const double v = speed_at(sp, i * kStep),
                   dv = (speed_at(sp, i * kStep + 1e-4) - speed_at(sp, i * kStep - 1e-4)) / 2e-4;
      const Eigen::Vector2d tan(std::cos(x.psi), std::sin(x.psi)), nor(-tan.y(), tan.x());
      const double alpha = (g[static_cast<size_t>(i) + 1].rate - g[static_cast<size_t>(i) - 1].rate) / (2 * kStep);
      x.a = dv * tan + v * x.rate * nor + sp.lever_m * (alpha * nor - x.rate * x.rate * tan);
    }
  auto truth_at = [&](double t) {  // linear between grid points
    const double u = std::clamp(t / kStep, 0.0, static_cast<double>(steps));
    const size_t i = std::min(static_cast<size_t>(u), static_cast<size_t>(steps - 1));
    const double f = u - static_cast<double>(i);
    // a kidnap happens between two grid points: take the side the instant is on
    if ((g[i + 1].p - g[i].p).norm() > 0.01) return f < 0.5 ? g[i].p : g[i + 1].p;
    return Eigen::Vector2d((1 - f) * g[i].p + f * g[i + 1].p);
  };

  // -- IMU
  const Eigen::Matrix3d tilt =
      Eigen::AngleAxisd(sp.tilt_rad, Eigen::Vector3d(std::cos(sp.tilt_axis), std::sin(sp.tilt_axis), 0))
          .toRotationMatrix();
  const double gravity = 9.80665;
  Eigen::Vector3d bias = sp.accel_bias;
  const double dt_imu = 1.0 / sp.imu_rate_hz;
  const int per = static_cast<int>(std::lround(dt_imu / kStep));
  for (int i = 0; i <= steps; i += per) {
    const Grid& x = g[static_cast<size_t>(i)];
    const double t = i * kStep;
    const double mount = sp.remount_s >= 0 && t >= sp.remount_s ? sp.remount_yaw : sp.mount_yaw;
    const Eigen::Matrix3d Rz = Eigen::AngleAxisd(x.psi + mount, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    const Eigen::Vector3d f_body =
        tilt.transpose() * (Rz.transpose() * Eigen::Vector3d(x.a.x(), x.a.y(), 0) + Eigen::Vector3d(0, 0, gravity));
    for (int k = 0; k < 3; ++k) bias[k] += sp.accel_bias_walk * std::sqrt(dt_imu) * rng.normal(1.0);
    ekf::ImuSample s;
    s.utime = sc.start + from_seconds(t);
    s.accel_body = f_body + bias +
                   Eigen::Vector3d(rng.normal(sp.accel_noise), rng.normal(sp.accel_noise), rng.normal(sp.accel_noise));
    s.gyro_body = Eigen::Vector3d(rng.normal(sp.gyro_noise), rng.normal(sp.gyro_noise),
                                  x.rate + sp.gyro_bias + rng.normal(sp.gyro_noise));
    if (sp.has_orientation) s.orientation = quat_from_yaw(x.psi + mount + sp.yaw_drift * t + rng.normal(sp.yaw_noise));
    sc.imu.push_back(s);
    sc.truth.push_back({s.utime, x.p, x.v});
  }

  // -- ultrasonic fixes
  GaussMarkov scale(sp.scale_sigma, sp.scale_tau_s, rng), bx(sp.bias_sigma, sp.bias_tau_s, rng),
      by(sp.bias_sigma, sp.bias_tau_s, rng);
  const double period = 1.0 / sp.fix_rate_hz;
  std::optional<DeliveredFix> last;
  for (double t = 0.2 + rng.uniform(0, period); t < sp.duration_s - 0.5; t += period * (1 + rng.uniform(-0.05, 0.05))) {
    scale.step(period, rng);
    bx.step(period, rng);
    by.step(period, rng);
    bool dark = false;
    for (const auto& b : sp.blackouts) dark = dark || b.contains(t);
    if (dark) continue;
    const Eigen::Vector2d p = truth_at(t);
    const Eigen::Vector3d m(p.x(), p.y(), kMobileZ);
    std::array<double, 4> ranges{};
    for (int i = 0; i < 4; ++i)
      ranges[i] = (m - kBeacons[i]).norm() * (1 + scale.x) + sp.range_bias[i] + rng.normal(sp.range_noise);
    Eigen::Vector2d xy = p;
    if (!ultrasonic::trilaterate(kBeacons, ranges, kMobileZ, xy)) continue;
    xy += Eigen::Vector2d(bx.x, by.x);
    DeliveredFix d;
    d.fix.utime = sc.start + from_seconds(t);
    d.deliver = d.fix.utime +
                from_seconds(std::max(0.0, sp.latency_s + rng.uniform(-sp.latency_jitter_s, sp.latency_jitter_s)));
    if (last && rng.chance(sp.stale_rate)) {
      // the system hands out its previous reading again
      const bool fresh = rng.chance(sp.stale_fresh_share);
      d.kind = fresh ? FixKind::StaleFreshStamp : FixKind::StaleOldStamp;
      d.fix.z = last->fix.z;
      if (!fresh) d.fix.utime = last->fix.utime;
    } else if (rng.chance(sp.outlier_rate)) {
      const double a = rng.uniform(-M_PI, M_PI);
      d.kind = FixKind::Outlier;
      d.fix.z = xy + rng.uniform(sp.outlier_min_m, sp.outlier_max_m) * Eigen::Vector2d(std::cos(a), std::sin(a));
    } else {
      d.fix.z = xy;
    }
    d.error_m = (d.fix.z - truth_at(to_seconds(d.fix.utime - sc.start))).norm();
    if (d.kind == FixKind::Good || d.kind == FixKind::Outlier) last = d;
    sc.fixes.push_back(d);
  }
  std::stable_sort(sc.fixes.begin(), sc.fixes.end(),
                   [](const DeliveredFix& a, const DeliveredFix& b) { return a.deliver < b.deliver; });
  return sc;
}

}  // namespace tandem::ekf_family
