#include "family.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

namespace tandem::ekf_family {
namespace {

// Wilson-Hilferty: chi^2_k quantile for the standard normal quantile z
double chi2_quantile(double k, double z) {
  const double h = 2.0 / (9.0 * k);
  return k * std::pow(1 - h + z * std::sqrt(h), 3);
}

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const size_t i = static_cast<size_t>(pos);
  const double f = pos - static_cast<double>(i);
  return i + 1 < v.size() ? (1 - f) * v[i] + f * v[i + 1] : v[i];
}

double rms(const std::vector<double>& e) {
  if (e.empty()) return std::nan("");
  double s = 0;
  for (double x : e) s += x * x;
  return std::sqrt(s / static_cast<double>(e.size()));
}

}  // namespace

Bounds chi2_mean_bounds(int dof, int n) {
  if (n <= 0) return {0, 0};
  const double k = static_cast<double>(dof) * n;
  return {chi2_quantile(k, -1.959964) / n, chi2_quantile(k, 1.959964) / n};
}

// One NEES sample every 2 s. The mean's chi^2 bounds hold for independent samples, and a
// filter's errors are not independent from one instant to the next: over the family without the
// errors no filter can see (--white-only), the whitened error's autocorrelation is 0.60 at
// 0.5 s, 0.30 at 1 s and 0.00-0.03 at 2 s. The summary reports it at this spacing, every run.
constexpr double kNeesSpacing_s = 2.0;

bool nominal(const ScenarioSpec& s, double t) {
  if (t < s.stationary_s + 1.0) return false;
  for (const auto& b : s.blackouts)
    if (t >= b.start_s && t < b.start_s + b.duration_s + 3.0) return false;
  for (const auto& k : s.kidnaps)
    if (t >= k.time_s && t < k.time_s + 5.0) return false;
  return true;
}

ScenarioResult run_scenario(const Scenario& sc, const ekf::EkfParams& ekf_params, const ReferenceParams& ref_params,
                            const NeesOptions& nees_options) {
  ScenarioResult r;
  r.spec = sc.spec;
  ekf::EkfFilter ekf(ekf_params);
  ReferenceKf ref(ref_params, sc.start + from_seconds(sc.spec.stationary_s));
  std::vector<double> e_ekf, e_ref, e_raw;
  int nominal_samples = 0;
  double nees_sum = 0, nis_sum = 0;
  double next_nees_t = 0;
  Eigen::Vector2d last_w = Eigen::Vector2d::Zero();
  bool have_w = false;
  std::vector<double> kidnap_worst(sc.spec.kidnaps.size(), 0.0);
  auto seconds = [&](Utime u) { return to_seconds(u - sc.start); };

  size_t fi = 0;
  for (size_t i = 0; i < sc.imu.size(); ++i) {
    const Utime now = sc.imu[i].utime;
    // fixes delivered up to this instant come first
    for (; fi < sc.fixes.size() && sc.fixes[fi].deliver <= now; ++fi) {
      const DeliveredFix& d = sc.fixes[fi];
      const bool running = ekf.phase() != ekf::Phase::Calibrating;
      const ekf::FixVerdict v = ekf.on_fix(d.fix);
      ref.on_fix(d.fix);
      if (!running) continue;
      const double ts = seconds(d.fix.utime);
      const bool accepted = v == ekf::FixVerdict::Accepted || v == ekf::FixVerdict::Reacquired;
      if (d.kind == FixKind::Outlier && d.error_m >= 0.1) {
        ++r.big_outliers;
        if (!accepted) ++r.big_outliers_rejected;
      }
      if (d.kind == FixKind::Good && nominal(sc.spec, ts)) {
        ++r.good_fixes;
        if (accepted) ++r.good_accepted;
        if (const auto& in = ekf.last_innovation()) {
          nis_sum += in->nis;
          ++r.nis_n;
        }
        e_raw.push_back(d.error_m);
      }
    }
    ekf.on_imu(sc.imu[i]);
    ref.on_imu(sc.imu[i]);
    const double t = seconds(now);
    const TruthSample& gt = sc.truth[i];
    const bool has = ekf.phase() != ekf::Phase::Calibrating;
    const Eigen::Vector2d err = has ? Eigen::Vector2d(ekf.state().head<2>() - gt.p) : Eigen::Vector2d::Zero();
    for (size_t k = 0; k < sc.spec.kidnaps.size(); ++k) {
      // from 2 s after the kidnap for 13 s, or until a blackout starts (its drift is not the kidnap's)
      const double tk = sc.spec.kidnaps[k].time_s;
      double end = tk + 15.0;
      for (const auto& b : sc.spec.blackouts)
        if (b.start_s > tk) end = std::min(end, b.start_s);
      if (t >= tk + 2.0 && t < end && has) kidnap_worst[k] = std::max(kidnap_worst[k], err.norm());
    }
    if (!nominal(sc.spec, t)) {
      have_w = false;  // pairs only of consecutive samples
      continue;
    }
    ++nominal_samples;
    if (!has) have_w = false;
    if (has) {
      e_ekf.push_back(err.norm());
      if (t >= next_nees_t) {
        const Eigen::Matrix2d P = ekf.covariance().topLeftCorner<2, 2>();
        const double known = nees_options.oracle_colour_bias ? sc.spec.bias_sigma : 0.0;
        const Eigen::Matrix2d P_nees = P + known * known * Eigen::Matrix2d::Identity();
        nees_sum += err.dot(P_nees.ldlt().solve(err));
        ++r.nees_n;
        // the error whitened by the filter's own covariance, for its autocorrelation at the spacing
        const Eigen::Vector2d w = Eigen::Matrix2d(P.llt().matrixL()).triangularView<Eigen::Lower>().solve(err);
        if (have_w) {
          r.acf_num += w.dot(last_w);
          r.acf_den += 0.5 * (w.squaredNorm() + last_w.squaredNorm());
        }
        last_w = w;
        have_w = true;
        next_nees_t = t + kNeesSpacing_s;
      }
    }
    if (ref.running()) e_ref.push_back((ref.state().head<2>() - gt.p).norm());
  }
  r.ekf_rmse = rms(e_ekf);
  r.ref_rmse = rms(e_ref);
  r.raw_rmse = rms(e_raw);
  r.coverage = nominal_samples ? static_cast<double>(e_ekf.size()) / nominal_samples : 0;
  for (double w : kidnap_worst) r.kidnap_error_after_2s = std::max(r.kidnap_error_after_2s, w);
  r.nees = r.nees_n ? nees_sum / r.nees_n : std::nan("");
  r.nis = r.nis_n ? nis_sum / r.nis_n : std::nan("");
  r.nees_bounds = chi2_mean_bounds(2, r.nees_n);
  r.nis_bounds = chi2_mean_bounds(2, r.nis_n);
  r.side_slip_verified = ekf.side_slip_verified();
  return r;
}

double restart_time(const ScenarioSpec& s) { return s.stationary_s + 0.4 * (s.duration_s - s.stationary_s); }

RestartResult run_restart(const Scenario& sc, const ekf::EkfParams& ekf_params, double at_s) {
  RestartResult r;
  const Utime at = sc.start + from_seconds(at_s);
  ekf::EkfFilter first(ekf_params);
  size_t i = 0, fi = 0;
  auto feed = [&](ekf::EkfFilter& f) {
    for (; fi < sc.fixes.size() && sc.fixes[fi].deliver <= sc.imu[i].utime; ++fi) f.on_fix(sc.fixes[fi].fix);
    f.on_imu(sc.imu[i]);
  };
  for (; i < sc.imu.size() && sc.imu[i].utime < at; ++i) feed(first);
  const auto cal = first.calibration();
  if (!cal) return r;
  r.restarted = true;
  ekf::EkfFilter f(ekf_params);
  f.preset_calibration(*cal);
  for (; i < sc.imu.size(); ++i) {
    feed(f);
    const ekf::Phase phase = f.phase();
    const double since = to_seconds(sc.imu[i].utime - at), t = to_seconds(sc.imu[i].utime - sc.start);
    if (r.to_running_s < 0) {
      if (phase != ekf::Phase::Running) continue;
      r.to_running_s = since;
    }
    if (phase == ekf::Phase::Calibrating) {
      r.fell_back = true;
      continue;
    }
    // RUNNING or dead reckoning: the position a reader takes
    if (since >= r.to_running_s + 2.0 && since < 20.0 && nominal(sc.spec, t))
      r.worst_error = std::max(r.worst_error, (f.state().head<2>() - sc.truth[i].p).norm());
  }
  return r;
}

RestartSummary summarise(const std::vector<RestartResult>& rs) {
  RestartSummary s;
  std::vector<double> to_running, worst;
  for (const auto& r : rs) {
    if (!r.restarted) continue;
    ++s.restarts;
    if (r.to_running_s < 0) {
      ++s.never_running;
      continue;
    }
    s.fell_back += r.fell_back;
    to_running.push_back(r.to_running_s);
    worst.push_back(r.worst_error);
  }
  if (to_running.empty()) return s;
  s.to_running_median = quantile(to_running, 0.5);
  s.to_running_p90 = quantile(to_running, 0.9);
  s.to_running_max = *std::max_element(to_running.begin(), to_running.end());
  s.worst_median = quantile(worst, 0.5);
  s.worst_p90 = quantile(worst, 0.9);
  s.worst_max = *std::max_element(worst.begin(), worst.end());
  return s;
}

std::string RestartSummary::table() const {
  char b[512];
  std::snprintf(b, sizeof b,
                "restarts mid-run (stored calibration, robot driving) %d, never RUNNING %d, CALIBRATING again %d\n"
                "  to RUNNING                median %.2f s  p90 %.2f s  max %.2f s\n"
                "  worst error from 2 s on   median %.1f mm  p90 %.1f mm  max %.1f mm\n",
                restarts, never_running, fell_back, to_running_median, to_running_p90, to_running_max,
                1e3 * worst_median, 1e3 * worst_p90, 1e3 * worst_max);
  return b;
}

FamilySummary summarise(const std::vector<ScenarioResult>& rs) {
  FamilySummary s;
  s.scenarios = static_cast<int>(rs.size());
  std::vector<double> raw, ref, acc, ekf_rmse, raw_rmse, ref_rmse;
  int consistent = 0, nees_ok = 0, nis_ok = 0;
  double acf_num = 0, acf_den = 0;
  for (const auto& r : rs) {
    raw.push_back(r.ekf_rmse / r.raw_rmse);
    ref.push_back(r.ekf_rmse / r.ref_rmse);
    acc.push_back(r.good_acceptance());
    ekf_rmse.push_back(r.ekf_rmse);
    raw_rmse.push_back(r.raw_rmse);
    ref_rmse.push_back(r.ref_rmse);
    s.big_outliers += r.big_outliers;
    s.big_outliers_rejected += r.big_outliers_rejected;
    s.kidnaps += static_cast<int>(r.spec.kidnaps.size());
    s.kidnap_error_worst = std::max(s.kidnap_error_worst, r.kidnap_error_after_2s);
    consistent += r.consistent();
    nees_ok += r.nees_bounds.holds(r.nees);
    nis_ok += r.nis_bounds.holds(r.nis);
    s.coverage_min = std::min(s.coverage_min, r.coverage);
    acf_num += r.acf_num;
    acf_den += r.acf_den;
  }
  s.nees_autocorrelation = acf_den > 0 ? acf_num / acf_den : 0;
  s.ratio_raw_median = quantile(raw, 0.5);
  s.ratio_raw_worst_decile = quantile(raw, 0.9);
  s.ratio_ref_median = quantile(ref, 0.5);
  s.ratio_ref_worst_decile = quantile(ref, 0.9);
  s.ekf_rmse_median = quantile(ekf_rmse, 0.5);
  s.raw_rmse_median = quantile(raw_rmse, 0.5);
  s.ref_rmse_median = quantile(ref_rmse, 0.5);
  s.acceptance_median = quantile(acc, 0.5);
  s.acceptance_worst_decile = quantile(acc, 0.1);
  const double n = std::max(1, s.scenarios);
  s.consistent_share = consistent / n;
  s.nees_in_bounds = nees_ok / n;
  s.nis_in_bounds = nis_ok / n;
  return s;
}

std::string FamilySummary::table() const {
  char b[2048];
  std::snprintf(b, sizeof b,
                "scenarios                              %d\n"
                "median RMSE  EKF / raw ultrasonic / reference KF   %.2f / %.2f / %.2f mm\n"
                "EKF / raw ultrasonic      median %.3f   worst decile %.3f\n"
                "EKF / reference KF        median %.3f   worst decile %.3f\n"
                "good fixes accepted       median %.1f %%  worst decile %.1f %%\n"
                "outliers >= 0.1 m rejected  %d of %d (%.2f %%)\n"
                "kidnaps %d, worst error from 2 s after   %.1f mm\n"
                "NEES in 95 %% bounds %.0f %%, NIS %.0f %%, both %.0f %% of scenarios\n"
                "NEES samples %.0f s apart, autocorrelation of the whitened error between them %.3f\n"
                "lowest coverage of the nominal part   %.1f %%\n",
                scenarios, 1e3 * ekf_rmse_median, 1e3 * raw_rmse_median, 1e3 * ref_rmse_median, ratio_raw_median,
                ratio_raw_worst_decile, ratio_ref_median, ratio_ref_worst_decile, 100 * acceptance_median,
                100 * acceptance_worst_decile, big_outliers_rejected, big_outliers,
                big_outliers ? 100.0 * big_outliers_rejected / big_outliers : 100.0, kidnaps, 1e3 * kidnap_error_worst,
                100 * nees_in_bounds, 100 * nis_in_bounds, 100 * consistent_share, kNeesSpacing_s, nees_autocorrelation,
                100 * coverage_min);
  return b;
}

std::string csv(const std::vector<ScenarioResult>& rs) {
  std::ostringstream o;
  o << "seed,path,speed_mps,stationary_s,ekf_rmse_m,raw_rmse_m,ref_rmse_m,coverage,good_fixes,good_accepted,"
       "big_outliers,big_rejected,kidnaps,kidnap_err_m,nees,nees_lo,nees_hi,nis,nis_lo,nis_hi,fix_rate_hz,range_noise_"
       "m,"
       "colour_sigma_m,colour_tau_s,accel_noise,accel_bias_walk,latency_s,outlier_rate,stale_rate\n";
  for (const auto& r : rs)
    o << r.spec.seed << ',' << path_name(r.spec.path) << ',' << r.spec.speed_mps << ',' << r.spec.stationary_s << ','
      << r.ekf_rmse << ',' << r.raw_rmse << ',' << r.ref_rmse << ',' << r.coverage << ',' << r.good_fixes << ','
      << r.good_accepted << ',' << r.big_outliers << ',' << r.big_outliers_rejected << ',' << r.spec.kidnaps.size()
      << ',' << r.kidnap_error_after_2s << ',' << r.nees << ',' << r.nees_bounds.lo << ',' << r.nees_bounds.hi << ','
      << r.nis << ',' << r.nis_bounds.lo << ',' << r.nis_bounds.hi << ',' << r.spec.fix_rate_hz << ','
      << r.spec.range_noise << ',' << r.spec.bias_sigma << ',' << r.spec.bias_tau_s << ',' << r.spec.accel_noise << ','
      << r.spec.accel_bias_walk << ',' << r.spec.latency_s << ',' << r.spec.outlier_rate << ',' << r.spec.stale_rate
      << '\n';
  return o.str();
}

}  // namespace tandem::ekf_family
