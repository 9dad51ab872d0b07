// tandem_bench: EKF core throughput and replay speed, each with a baseline measured in the
// same run. Figures, not assertions: `tools/tandem bench`.
#include "offline.hpp"

#include "ekf/filter.hpp"

#include <tandem/log_io.hpp>
#include <tandem/rng.hpp>

#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>

#include <opencv2/core.hpp>

using namespace tandem;

namespace {

const std::string kLog = TANDEM_SOURCE_DIR "/logs/dynamic_live.lcm";
const std::string kProfile = TANDEM_SOURCE_DIR "/deploy/profiles/sim.yaml";

std::vector<ekf::ImuSample> samples(int n) {
  Rng rng(3);
  std::vector<ekf::ImuSample> out(n);
  for (int i = 0; i < n; ++i) {
    out[i].utime = 1700000000000000 + 5000LL * (i + 1);
    out[i].accel_body = Eigen::Vector3d(0.05 + rng.normal(0.02), -0.03 + rng.normal(0.02), 9.88 + rng.normal(0.02));
    out[i].orientation = Eigen::Quaterniond::Identity();
  }
  return out;
}

// IMU samples through a running filter with a fix every 55 samples (3.65 Hz at 200 Hz).
void run_filter(benchmark::State& state, bool latency_compensation) {
  ekf::EkfParams p;
  p.latency_compensation = latency_compensation;
  const auto in = samples(200000);
  int64_t processed = 0;
  for (auto _ : state) {
    state.PauseTiming();
    ekf::EkfFilter f(p);
    state.ResumeTiming();
    for (size_t i = 0; i < in.size(); ++i) {
      f.on_imu(in[i]);
      if (i % 55 == 54) f.on_fix(ekf::Fix{in[i].utime - 150000, Eigen::Vector2d(0.8, -0.8)});
    }
    benchmark::DoNotOptimize(f.state());
    processed += static_cast<int64_t>(in.size());
  }
  state.SetItemsProcessed(processed);
  state.counters["imu_samples_per_s"] = benchmark::Counter(static_cast<double>(processed), benchmark::Counter::kIsRate);
}
void BM_EkfCore_LatencyCompensation(benchmark::State& s) { run_filter(s, true); }
void BM_EkfCore_Baseline_NoHistory(benchmark::State& s) { run_filter(s, false); }

double log_seconds() {
  Utime first = 0, last = 0;
  read_log(kLog, [&](const LogEvent& e) {
    if (!first) first = e.timestamp;
    last = e.timestamp;
  });
  return to_seconds(last - first);
}

void BM_Replay_EkfWheelOdometry(benchmark::State& state) {
  const double secs = log_seconds();
  ReplayOptions o;
  o.in = kLog;
  o.out = (std::filesystem::temp_directory_path() / "tandem_bench_replay.lcm").string();
  o.config = kProfile;
  for (auto _ : state) replay_log(o);
  state.counters["x_realtime"] =
      benchmark::Counter(secs * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

// Baseline: only reading the same log (no nodes, no writing).
void BM_Replay_Baseline_ReadOnly(benchmark::State& state) {
  const double secs = log_seconds();
  for (auto _ : state) {
    int64_t n = 0;
    read_log(kLog, [&](const LogEvent& e) { n += static_cast<int64_t>(e.data.size()); });
    benchmark::DoNotOptimize(n);
  }
  state.counters["x_realtime"] =
      benchmark::Counter(secs * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

}  // namespace

BENCHMARK(BM_EkfCore_Baseline_NoHistory)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_EkfCore_LatencyCompensation)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Replay_Baseline_ReadOnly)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Replay_EkfWheelOdometry)->Unit(benchmark::kMillisecond);
int main(int argc, char** argv) {
  // TANDEM_CV_THREADS=N: OpenCV's thread count for the vision figures (default: OpenCV's choice)
  if (const char* t = std::getenv("TANDEM_CV_THREADS")) cv::setNumThreads(std::atoi(t));
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
}
