// tandem_bench: EKF core throughput and replay speed, each with a baseline measured in the
// same run: `tools/tandem bench`. Figures, not assertions, except that the EKF figures come only
// from passes that tracked their scenario (else the benchmark reports an error).
#include "offline.hpp"
#include "scenario.hpp"

#include "ekf/filter.hpp"
#include "ekf/node.hpp"

#include <tandem/config.hpp>
#include <tandem/log_io.hpp>
#include <tandem/process_memory.hpp>

#include <benchmark/benchmark.h>

#include <Eigen/Dense>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

using namespace tandem;

namespace {

const std::string kLog = TANDEM_SOURCE_DIR "/logs/dynamic_live.lcm";
const std::string kProfile = TANDEM_SOURCE_DIR "/deploy/profiles/sim.yaml";

// ---- EKF core against a plain Eigen Kalman filter -------------------------------------------
// What is compared: one scenario of the EKF family (tests/ekf_family: a moving robot, a biased
// and noisy IMU, ultrasonic fixes with noise, outliers, repeats and latency), fed in delivery
// order as tests/ekf_family/family.cpp's run_scenario does, through
//  - BM_EkfCore:            tandem::ekf::EkfFilter with the sim profile's parameters (latency
//                           compensation on: late fixes re-propagate the IMU history);
//  - BM_EkfCore_NoHistory:  the same with latency_compensation = false (fixes applied when
//                           delivered, no history kept);
//  - BM_PlainEigenKf:       the same 7-state maths written plainly with fixed-size Eigen
//                           matrices (no history, no adaptive R, no inflation, no re-acquisition):
//                           the baseline for what the filter's bookkeeping costs.
// Every pass checks its own result against the truth (RMSE over the last 20 s, accepted fixes)
// and fails the benchmark if the filter did not track, so a figure always belongs to a filter
// that worked. Times are wall clock (UseRealTime); compare the "samples_per_s" counters (main
// prints the ratio EKF / plain after the run).

namespace ef = tandem::ekf_family;

constexpr double kScoreWindowS = 20;  // s: the RMSE check covers the scenario's last 20 s

// The first seed of the family whose scenario has late fixes (latency > 0.1 s), no kidnap (one in
// the scored window fails even BM_EkfCore's check) and no blackout within the scored window (that
// would score dead reckoning), and a lag at cruise speed (latency x speed) of at most 2 cm: a filter without latency
// compensation trails the robot by about that much, and BM_EkfCore_NoHistory is held to the same
// 3 cm check. (Seed 3, 0.245 s at 0.185 m/s, shows the difference compensation makes: under 1 cm
// RMSE with it, 40 mm without.) TANDEM_BENCH_EKF_SEED=N takes seed N instead.
uint64_t pick_seed() {
  if (const char* s = std::getenv("TANDEM_BENCH_EKF_SEED")) return std::strtoull(s, nullptr, 10);
  for (uint64_t seed = 1; seed <= 50; ++seed) {
    const ef::ScenarioSpec sp = ef::draw_spec(seed);
    bool dark_late = false;
    for (const auto& b : sp.blackouts)
      dark_late = dark_late || b.start_s + b.duration_s + 3 > sp.duration_s - kScoreWindowS;
    if (sp.latency_s > 0.1 && sp.latency_s * sp.speed_mps <= 0.02 && sp.kidnaps.empty() && !dark_late) return seed;
  }
  return 1;
}

std::string short_label(const ef::ScenarioSpec& sp) {
  char b[160];
  std::snprintf(b, sizeof b, "seed %llu: %s %.3f m/s, latency %.3f s, %.0f s", static_cast<unsigned long long>(sp.seed),
                ef::path_name(sp.path), sp.speed_mps, sp.latency_s, sp.duration_s);
  return b;
}

const ef::Scenario& bench_scenario() {
  static const ef::Scenario sc = ef::generate(ef::draw_spec(pick_seed()));
  return sc;
}

const ekf::EkfParams& sim_params() {
  static const ekf::EkfParams p = ekf::parse_ekf_params(Config::load_file(kProfile).section("ekf"));
  return p;
}

// samples/s of each EKF benchmark's last run, from its passes' own wall clock (for the ratio)
std::map<std::string, double>& rates() {
  static std::map<std::string, double> r;
  return r;
}

// Accumulates the position error over the scored window of one pass.
struct Score {
  Utime from = 0;
  double sum2 = 0;
  int64_t n = 0, missing = 0;  // samples scored, and those without a position estimate
  explicit Score(const ef::Scenario& sc) : from(sc.imu.back().utime - from_seconds(kScoreWindowS)) {}
  void add(Utime t, bool has, const Eigen::Vector2d& p, const ef::TruthSample& truth) {
    if (t < from) return;
    if (!has) {
      ++missing;
      return;
    }
    sum2 += (p - truth.p).squaredNorm();
    ++n;
  }
  double rmse() const { return n && !missing ? std::sqrt(sum2 / static_cast<double>(n)) : INFINITY; }
};

// Feeds the scenario through a filter in delivery order: the fixes delivered up to an IMU
// sample's time go first, then the sample (as run_scenario does).
template <class Filter, class HasPosition, class Position>
void feed(const ef::Scenario& sc, Filter& f, Score& score, HasPosition has, Position pos) {
  size_t fi = 0;
  for (size_t i = 0; i < sc.imu.size(); ++i) {
    const Utime now = sc.imu[i].utime;
    for (; fi < sc.fixes.size() && sc.fixes[fi].deliver <= now; ++fi) f.on_fix(sc.fixes[fi].fix);
    f.on_imu(sc.imu[i]);
    score.add(now, has(f), pos(f), sc.truth[i]);
  }
}

// Runs the passes, times them, checks each pass and reports the counters (of the last pass).
template <class Pass>
void run_passes(benchmark::State& state, const std::string& name, double max_rmse, Pass pass) {
  const ef::Scenario& sc = bench_scenario();
  int64_t samples = 0;
  double wall_s = 0;
  int accepted = 0;
  double rmse = INFINITY;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    Score score(sc);
    accepted = pass(sc, score);
    wall_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    samples += static_cast<int64_t>(sc.imu.size());
    rmse = score.rmse();
    if (accepted == 0 || !(rmse <= max_rmse)) {
      char why[200];
      std::snprintf(why, sizeof why,
                    "%s did not track seed %llu: RMSE over the last %.0f s %.1f mm (limit %.0f mm), "
                    "%d fixes accepted",
                    name.c_str(), static_cast<unsigned long long>(sc.spec.seed), kScoreWindowS, 1e3 * rmse,
                    1e3 * max_rmse, accepted);
      state.SkipWithError(why);
      return;
    }
  }
  state.SetLabel(short_label(sc.spec));
  state.counters["samples_per_s"] = benchmark::Counter(static_cast<double>(samples), benchmark::Counter::kIsRate);
  state.counters["fixes_accepted"] = accepted;
  state.counters["fixes_delivered"] = static_cast<double>(sc.fixes.size());
  state.counters["rmse_last20s_mm"] = 1e3 * rmse;
  if (wall_s > 0) rates()[name] = static_cast<double>(samples) / wall_s;
}

void run_ekf(benchmark::State& state, const std::string& name, bool latency_compensation) {
  ekf::EkfParams p = sim_params();
  p.latency_compensation = latency_compensation;
  // the same maths as the plain filter: without the no-side-slip constraint (the sim profile's
  // default), whose unconstrained filter beside it would double the work compared; the replay
  // benchmark below runs the profile as it is
  p.lateral = false;
  run_passes(state, name, 0.03, [&](const ef::Scenario& sc, Score& score) {
    ekf::EkfFilter f(p);
    feed(
        sc, f, score, [](const ekf::EkfFilter& e) { return e.phase() != ekf::Phase::Calibrating; },
        [](const ekf::EkfFilter& e) { return Eigen::Vector2d(e.state().head<2>()); });
    benchmark::DoNotOptimize(f.state());
    return static_cast<int>(f.counters().accepted);
  });
}
void BM_EkfCore(benchmark::State& s) { run_ekf(s, "BM_EkfCore", true); }
void BM_EkfCore_NoHistory(benchmark::State& s) { run_ekf(s, "BM_EkfCore_NoHistory", false); }

// the median of a non-empty set (the plain filter's start-up, the replay's repetitions)
double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t m = v.size() / 2;
  return v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
}

// The plain baseline: state [x, y, vx, vy, bx, by, dpsi] (position, velocity in U; horizontal
// accelerometer bias, body; yaw error of the IMU's orientation). Per IMU sample
// a = Rz(dpsi) (c - M b) with c = (R(q) (f - (0, 0, bz)))_xy and M = R(q)_xy,xy; P = F P F' +
// G Q G' + random walks of bias and yaw error; fixes corrected with H = [I 0] (Joseph form) when
// delivered, behind a chi^2 gate. Bias, bz and Q (floored at 0.05 m/s^2) from the IMU samples of
// the stationary start, R and the start position (median, 1.4826 MAD) from its fixes; a fix
// with the coordinates of one of the last 4 is a repeat and dropped.
class PlainEigenKf {
 public:
  using Vec7 = Eigen::Matrix<double, 7, 1>;
  using Mat7 = Eigen::Matrix<double, 7, 7>;
  using Mat72 = Eigen::Matrix<double, 7, 2>;
  using Mat27 = Eigen::Matrix<double, 2, 7>;

  // calibrates from what is measured before `calibration_end`, then runs
  explicit PlainEigenKf(Utime calibration_end) : calibration_end_(calibration_end) {
    H_.setZero();
    H_(0, 0) = H_(1, 1) = 1;
    recent_.fill(Eigen::Vector2d::Constant(std::nan("")));  // matches no fix
  }

  void on_imu(const ekf::ImuSample& s) {
    const Eigen::Matrix3d Rq = s.orientation.value_or(Eigen::Quaterniond::Identity()).toRotationMatrix();
    const double dt = t_ ? to_seconds(s.utime - t_) : 0.0;
    t_ = s.utime;
    if (!running_) {
      if (s.utime < calibration_end_) {
        const Eigen::Vector3d fg = s.accel_body - Rq.transpose() * Eigen::Vector3d(0, 0, kGravity);
        sum_f_ += fg;
        sum_f2_ += fg.cwiseAbs2();
        ++n_;
        return;
      }
      start();
      if (!running_) return;
    }
    predict(dt, (Rq * (s.accel_body - Eigen::Vector3d(0, 0, bz_))).head<2>(), Rq.topLeftCorner<2, 2>());
  }

  void on_fix(const ekf::Fix& f) {
    for (const auto& z : recent_)
      if (z == f.z) return;  // a repeat
    recent_[next_recent_++ % recent_.size()] = f.z;
    if (!running_) {
      // (the first fix after it when the stationary start had none)
      if (f.utime < calibration_end_ || still_.empty()) still_.push_back(f.z);
      return;
    }
    const Eigen::Vector2d y = f.z - H_ * x_;
    const Eigen::Matrix2d S = H_ * P_ * H_.transpose() + R_;
    const Eigen::Matrix2d Si = S.inverse();
    if (y.dot(Si * y) > kChi2) return;
    const Mat72 K = P_ * H_.transpose() * Si;
    x_ += K * y;
    const Mat7 IKH = Mat7::Identity() - K * H_;
    P_ = IKH * P_ * IKH.transpose() + K * R_ * K.transpose();
    ++accepted_;
  }

  bool running() const { return running_; }
  Eigen::Vector2d position() const { return x_.head<2>(); }
  int accepted() const { return accepted_; }

 private:
  static constexpr double kGravity = 9.80665, kChi2 = 13.82;
  static constexpr double kBiasWalk = 0.001, kYawWalk = 0.003;       // /sqrt(s)
  static constexpr double kSigmaAMin = 0.05, kBiasSigmaMin = 0.003;  // m/s^2
  static constexpr double kRSigma = 0.007, kRSigmaMin = 0.003;       // m

  void start() {
    if (still_.empty() || n_ == 0) return;  // nothing to start from yet
    const Eigen::Vector3d mean = sum_f_ / n_;
    const Eigen::Vector3d var = (sum_f2_ / n_ - mean.cwiseAbs2()).cwiseMax(0.0);
    b_ = mean;
    bz_ = mean.z();
    const Eigen::Vector2d sa = var.head<2>().cwiseSqrt();
    Q_ = sa.cwiseMax(kSigmaAMin).cwiseAbs2().asDiagonal();
    Eigen::Vector2d centre, sigma = Eigen::Vector2d::Constant(kRSigma);
    for (int k = 0; k < 2; ++k) {
      std::vector<double> c, d;
      for (const auto& z : still_) c.push_back(z[k]);
      centre[k] = median(c);
      for (double v : c) d.push_back(std::abs(v - centre[k]));
      if (still_.size() >= 5) sigma[k] = std::max(1.4826 * median(d), kRSigmaMin);
    }
    R_ = sigma.cwiseAbs2().asDiagonal();
    const double sb = std::max(sa.maxCoeff() / std::sqrt(static_cast<double>(n_)), kBiasSigmaMin);
    x_.setZero();
    x_.head<2>() = centre;
    x_.segment<2>(4) = b_.head<2>();
    P_.setZero();
    P_.topLeftCorner<2, 2>() = R_;
    P_.block<2, 2>(2, 2) = Eigen::Matrix2d::Identity() * 0.05 * 0.05;
    P_.block<2, 2>(4, 4) = Eigen::Matrix2d::Identity() * sb * sb;
    P_(6, 6) = 0.02 * 0.02;
    running_ = true;
  }

  void predict(double dt, const Eigen::Vector2d& c, const Eigen::Matrix2d& M) {
    const double h = 0.5 * dt * dt;
    Eigen::Matrix2d Rz;
    Rz << std::cos(x_[6]), -std::sin(x_[6]), std::sin(x_[6]), std::cos(x_[6]);
    const Eigen::Matrix2d RM = Rz * M;
    const Eigen::Vector2d a = Rz * (c - M * x_.segment<2>(4));
    const Eigen::Vector2d da(-a.y(), a.x());
    Mat7 F = Mat7::Identity();
    F(0, 2) = F(1, 3) = dt;
    F.block<2, 2>(0, 4) = -h * RM;
    F.block<2, 2>(2, 4) = -dt * RM;
    F.block<2, 1>(0, 6) = h * da;
    F.block<2, 1>(2, 6) = dt * da;
    Mat72 G = Mat72::Zero();
    G.topRows<2>() = Eigen::Matrix2d::Identity() * h;
    G.middleRows<2>(2) = Eigen::Matrix2d::Identity() * dt;
    x_.head<2>() += x_.segment<2>(2) * dt + h * a;
    x_.segment<2>(2) += a * dt;
    P_ = F * P_ * F.transpose() + G * Q_ * G.transpose();
    P_(4, 4) += kBiasWalk * kBiasWalk * dt;
    P_(5, 5) += kBiasWalk * kBiasWalk * dt;
    P_(6, 6) += kYawWalk * kYawWalk * dt;
  }

  Utime calibration_end_, t_ = 0;
  bool running_ = false;
  int64_t n_ = 0;
  Eigen::Vector3d sum_f_ = Eigen::Vector3d::Zero(), sum_f2_ = Eigen::Vector3d::Zero(), b_ = Eigen::Vector3d::Zero();
  double bz_ = 0;
  std::vector<Eigen::Vector2d> still_;
  std::array<Eigen::Vector2d, 4> recent_;  // coordinates of the last fixes received
  size_t next_recent_ = 0;
  Vec7 x_ = Vec7::Zero();
  Mat7 P_ = Mat7::Identity();
  Mat27 H_;
  Eigen::Matrix2d Q_ = Eigen::Matrix2d::Identity(), R_ = Eigen::Matrix2d::Identity();
  int accepted_ = 0;
};

void BM_PlainEigenKf(benchmark::State& state) {
  run_passes(state, "BM_PlainEigenKf", 0.05, [](const ef::Scenario& sc, Score& score) {
    // calibration: the first 2 s, or the stationary start if shorter
    PlainEigenKf f(sc.start + from_seconds(std::min(2.0, sc.motion_start_s)));
    feed(
        sc, f, score, [](const PlainEigenKf& k) { return k.running(); },
        [](const PlainEigenKf& k) { return k.position(); });
    benchmark::DoNotOptimize(f.position());
    return f.accepted();
  });
}

// wall seconds per pass of the replay and of the read-only pass, with the run's iteration count,
// one entry per run of the benchmark function, for the side-by-side line
std::map<std::string, std::vector<std::pair<int64_t, double>>>& replay_rates() {
  static std::map<std::string, std::vector<std::pair<int64_t, double>>> r;
  return r;
}

// The median over the repetitions (--benchmark_repetitions): the runs with the most iterations.
// Google Benchmark's first runs, which choose the iteration count, have fewer and are left out.
std::pair<double, size_t> median_of_repetitions(const std::vector<std::pair<int64_t, double>>& runs) {
  int64_t most = 0;
  for (const auto& r : runs) most = std::max(most, r.first);
  std::vector<double> v;
  for (const auto& r : runs)
    if (r.first == most) v.push_back(r.second);
  return {v.empty() ? 0.0 : median(v), v.size()};
}

double log_seconds() {
  Utime first = 0, last = 0;
  read_log(kLog, [&](const LogEvent& e) {
    if (!first) first = e.timestamp;
    last = e.timestamp;
  });
  return to_seconds(last - first);
}

void replay_passes(benchmark::State& state, const std::string& nodes, const std::string& key) {
  const double secs = log_seconds();
  ReplayOptions o;
  o.in = kLog;
  o.out = (std::filesystem::temp_directory_path() / "tandem_bench_replay.lcm").string();
  o.config = kProfile;
  o.nodes = nodes;
  // the set-up (the profile's YAML, the nodes) and the run over the log timed apart: both are in
  // the benchmark's time, the side-by-side line shows the run beside the read-only pass
  int64_t out = 0;
  double setup_s = 0, run_s = 0, cpu_s = 0;
  using Clock = std::chrono::steady_clock;
  // CPU of every thread of the process (the log's writer thread too), beside the wall clock
  auto process_cpu = [] {
    timespec ts{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
  };
  for (auto _ : state) {
    const auto t0 = Clock::now();
    Replayer r(o);
    const auto t1 = Clock::now();
    const double c1 = process_cpu();
    out += r.run().events_out;
    cpu_s += process_cpu() - c1;
    setup_s += std::chrono::duration<double>(t1 - t0).count();
    run_s += std::chrono::duration<double>(Clock::now() - t1).count();
  }
  if (out == 0) state.SkipWithError("the replay wrote nothing");
  const auto n = static_cast<int64_t>(state.iterations());
  replay_rates()[key].push_back({n, run_s / static_cast<double>(n)});
  replay_rates()[key + "_setup"].push_back({n, setup_s / static_cast<double>(n)});
  replay_rates()[key + "_cpu"].push_back({n, cpu_s / static_cast<double>(n)});
  state.counters["x_realtime"] =
      benchmark::Counter(secs * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

void BM_Replay_EkfWheelOdometry(benchmark::State& state) { replay_passes(state, "ekf,wheel_odometry", "replay"); }

// The same replay without the EKF: reading, the host, wheel_odometry and the output, so what the
// EKF costs shows apart from what the replay machinery costs.
void BM_Replay_WheelOdometryOnly(benchmark::State& state) { replay_passes(state, "wheel_odometry", "replay_wo"); }

// Baseline: only reading the same log (no nodes, no writing).
void BM_Replay_Baseline_ReadOnly(benchmark::State& state) {
  const double secs = log_seconds();
  int64_t bytes = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (auto _ : state) {
    int64_t n = 0;
    read_log(kLog, [&](const LogEvent& e) { n += static_cast<int64_t>(e.data.size()); });
    benchmark::DoNotOptimize(n);
    bytes += n;
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (bytes == 0) state.SkipWithError("the log read empty");
  replay_rates()["read"].push_back(
      {static_cast<int64_t>(state.iterations()), wall / static_cast<double>(state.iterations())});
  state.counters["x_realtime"] =
      benchmark::Counter(secs * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

}  // namespace

BENCHMARK(BM_PlainEigenKf)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_EkfCore_NoHistory)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_EkfCore)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Replay_Baseline_ReadOnly)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Replay_EkfWheelOdometry)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Replay_WheelOdometryOnly)->Unit(benchmark::kMillisecond)->UseRealTime();
int main(int argc, char** argv) {
  tandem::keep_freed_memory();  // as every tandem executable (cli::parse): the replay as the tool runs it
  // TANDEM_CV_THREADS=N: OpenCV's thread count for the vision figures (default: OpenCV's choice)
  if (const char* t = std::getenv("TANDEM_CV_THREADS")) cv::setNumThreads(std::atoi(t));
  // a console run gets the ratio on stdout; another --benchmark_format keeps stdout to itself
  bool console = true;
  for (int i = 1; i < argc; ++i)
    if (!std::strncmp(argv[i], "--benchmark_format=", 19) && std::strcmp(argv[i] + 19, "console") != 0) console = false;
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  // EKF core against the plain Eigen KF on the same scenario: samples/s, wall clock of the passes
  const auto& r = rates();
  for (const char* name : {"BM_EkfCore", "BM_EkfCore_NoHistory"}) {
    const auto e = r.find(name), b = r.find("BM_PlainEigenKf");
    if (e == r.end() || b == r.end()) continue;
    std::fprintf(console ? stdout : stderr, "%s / BM_PlainEigenKf samples_per_s: %.3f (%.0f / %.0f)\n", name,
                 e->second / b->second, e->second, b->second);
  }
  // replay beside the read-only pass of the same log, wall clock, same run (medians of the repetitions)
  std::map<std::string, double> rr;
  size_t repetitions = 0;
  for (const auto& [key, runs] : replay_rates()) {
    const auto [m, n] = median_of_repetitions(runs);
    rr[key] = m;
    if (key == "replay") repetitions = n;
  }
  if (rr.count("replay") && rr.count("read")) {
    const double secs = log_seconds(), replay = rr.at("replay"), read = rr.at("read"), setup = rr.at("replay_setup");
    std::fprintf(
        console ? stdout : stderr,
        "replay %s (%.1f s) through ekf,wheel_odometry, median of %zu, wall clock: %.2f ms (%.0fx real time; with the "
        "set-up, "
        "%.2f ms of profile YAML and nodes, %.2f ms, %.0fx) beside the read-only pass %.2f ms (%.0fx real "
        "time): %.0f %% of the read speed (%.0f %% with the set-up)\n",
        std::filesystem::path(kLog).filename().c_str(), secs, repetitions, replay * 1e3, secs / replay, setup * 1e3,
        (replay + setup) * 1e3, secs / (replay + setup), read * 1e3, secs / read, 100 * read / replay,
        100 * read / (replay + setup));
    std::fprintf(console ? stdout : stderr,
                 "  CPU of all the replay's threads (its log writer's too): %.2f ms per pass beside the %.2f ms wall "
                 "clock\n",
                 rr.at("replay_cpu") * 1e3, replay * 1e3);
    if (rr.count("replay_wo"))
      std::fprintf(console ? stdout : stderr,
                   "replay through wheel_odometry alone (no EKF): %.2f ms (%.0fx real time): %.0f %% of the read "
                   "speed; the EKF's share of the replay above: %.2f ms\n",
                   rr.at("replay_wo") * 1e3, secs / rr.at("replay_wo"), 100 * read / rr.at("replay_wo"),
                   (replay - rr.at("replay_wo")) * 1e3);
  }
}
