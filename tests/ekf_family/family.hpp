#pragma once
// Runs the EKF core and the reference Kalman filter over a drawn scenario in delivery order and
// measures what the acceptance asks: RMSE on the nominal part beside raw inlier ultrasonic,
// outlier rejection, good-fix acceptance, recovery after kidnaps, and consistency (NEES against
// the truth, NIS of the fixes) with their 95 % chi^2 bounds.
#include "reference_kf.hpp"
#include "scenario.hpp"

#include <string>
#include <vector>

namespace tandem::ekf_family {

struct Bounds {
  double lo = 0, hi = 0;
  bool holds(double v) const { return v >= lo && v <= hi; }
};
// 95 % two-sided bounds of the mean of n independent chi^2(dof) values.
Bounds chi2_mean_bounds(int dof, int n);

struct ScenarioResult {
  ScenarioSpec spec;
  double ekf_rmse = 0, ref_rmse = 0, raw_rmse = 0;  // m, nominal part
  double coverage = 0;                              // share of nominal IMU instants with an EKF position
  int big_outliers = 0, big_outliers_rejected = 0;  // outliers >= 0.1 m reaching the running filter
  int good_fixes = 0, good_accepted = 0;            // inliers in the nominal part
  double kidnap_error_after_2s = 0;                 // m, worst error from 2 s after a kidnap on (0: none)
  double nees = 0, nis = 0;                         // averages
  int nees_n = 0, nis_n = 0;
  Bounds nees_bounds, nis_bounds;
  // sums for the autocorrelation of the whitened error w = L^-1 e (P = L L') between
  // consecutive NEES samples: sum w_k . w_k-1 and sum (|w_k|^2 + |w_k-1|^2) / 2
  double acf_num = 0, acf_den = 0;
  bool side_slip_verified = false;  // at the end: the no-side-slip constraint borne out by the fixes (and applied)
  double good_acceptance() const { return good_fixes ? static_cast<double>(good_accepted) / good_fixes : 1.0; }
  bool consistent() const { return nees_bounds.holds(nees) && nis_bounds.holds(nis); }
};

// Ends of the nominal part: after the stationary start, outside blackouts (+3 s) and kidnaps (+5 s).
bool nominal(const ScenarioSpec& s, double t);

// Diagnostics of the consistency check itself, not of the filter.
struct NeesOptions {
  // NEES against the filter's position covariance plus the scenario's drawn coloured-bias
  // variance (bias_sigma^2 per axis): what a filter told the size of the bias no fix shows would
  // report: how much of the NEES misses that bias accounts for. (The autocorrelation printed
  // beside stays that of the error whitened by the filter's own covariance.)
  bool oracle_colour_bias = false;
};

ScenarioResult run_scenario(const Scenario& sc, const ekf::EkfParams& ekf_params,
                            const ReferenceParams& ref_params = {}, const NeesOptions& nees_options = {});

struct FamilySummary {
  int scenarios = 0;
  double ratio_raw_median = 0, ratio_raw_worst_decile = 0;               // EKF RMSE / raw ultrasonic RMSE
  double ratio_ref_median = 0, ratio_ref_worst_decile = 0;               // EKF RMSE / reference KF RMSE
  double ekf_rmse_median = 0, raw_rmse_median = 0, ref_rmse_median = 0;  // m
  double acceptance_median = 0, acceptance_worst_decile = 0;
  int big_outliers = 0, big_outliers_rejected = 0;
  int kidnaps = 0;
  double kidnap_error_worst = 0;  // m
  double consistent_share = 0, nees_in_bounds = 0, nis_in_bounds = 0;
  double coverage_min = 1;
  double nees_autocorrelation = 0;  // pooled, between consecutive NEES samples (0: independent)
  std::string table() const;
};
FamilySummary summarise(const std::vector<ScenarioResult>& r);
// A restart in the middle of a scenario, as a crashed service's: the filter runs up to at_s, then a
// new one takes up the first one's calibration and starts from the fixes while the robot drives.
struct RestartResult {
  bool restarted = false;    // the first filter had a calibration to hand over by at_s
  double to_running_s = -1;  // s from the restart to RUNNING (-1: never)
  double worst_error = 0;    // m, nominal instants with a position from 2 s after RUNNING to 20 s after the restart
  bool fell_back = false;    // CALIBRATING again after it was RUNNING (a start given up)
};
RestartResult run_restart(const Scenario& sc, const ekf::EkfParams& ekf_params, double at_s);
// the usual instant: 40 % of the way through the motion
double restart_time(const ScenarioSpec& s);

struct RestartSummary {
  int restarts = 0, never_running = 0, fell_back = 0;
  double to_running_median = 0, to_running_p90 = 0, to_running_max = 0;  // s
  double worst_median = 0, worst_p90 = 0, worst_max = 0;                 // m
  std::string table() const;
};
RestartSummary summarise(const std::vector<RestartResult>& r);

// One line per scenario (CSV) with a header line.
std::string csv(const std::vector<ScenarioResult>& r);

}  // namespace tandem::ekf_family
