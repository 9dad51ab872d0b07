// Switcher core throughput in EKF samples/s (target >= 5 M/s), with 30 Hz detections and covers,
// beside the paper's naive switch (the newest detection if detected, else the EKF) as baseline.
#include "switcher/position_switch.hpp"

#include <tandem/rng.hpp>

#include <benchmark/benchmark.h>

#include <vector>

using namespace tandem;
using namespace tandem::switcher;

namespace {

struct Stream {
  std::vector<EkfInput> ekf;
  std::vector<std::vector<VisionInput>> det;  // detections arriving before each EKF sample
};

// 100 s at 200 Hz: the robot at 0.1 m/s, a detection every 33.3 ms arriving 8 ms late, the
// marker covered for 2 s in every 10 s.
const Stream& stream() {
  static const Stream s = [] {
    Stream st;
    Rng rng(9);
    const Utime t0 = 1700000000000000;
    Utime next_image = t0 + 33333;
    std::vector<VisionInput> pending;
    for (int i = 0; i < 20000; ++i) {
      const Utime t = t0 + 5000LL * (i + 1);
      const double x = 0.3 + 0.1 * to_seconds(t - t0);
      std::vector<VisionInput> arrived;
      while (next_image + 8000 <= t) {
        const bool covered = static_cast<int64_t>(to_seconds(next_image - t0)) % 10 >= 8;
        const double xi = 0.3 + 0.1 * to_seconds(next_image - t0);
        arrived.push_back(
            {next_image, !covered, Eigen::Vector3d(xi + rng.normal(0.0003), -0.5 + rng.normal(0.0003), 0)});
        next_image += 33333;
      }
      st.det.push_back(arrived);
      EkfInput e;
      e.utime = t;
      e.running = true;
      e.position = Eigen::Vector2d(x + 0.004 + rng.normal(0.001), -0.5 - 0.003 + rng.normal(0.001));
      e.velocity = Eigen::Vector2d(0.1 + rng.normal(0.005), rng.normal(0.005));
      e.position_var = 5e-5;
      e.last_fix_utime = t - 100000 - Utime{i % 55} * 5000;
      st.ekf.push_back(e);
    }
    return st;
  }();
  return s;
}

void BM_Switcher_Core(benchmark::State& state) {
  const Stream& s = stream();
  int64_t processed = 0;
  for (auto _ : state) {
    PositionSwitch sw;
    for (size_t i = 0; i < s.ekf.size(); ++i) {
      for (const auto& d : s.det[i]) benchmark::DoNotOptimize(sw.on_vision(d));
      benchmark::DoNotOptimize(sw.on_ekf(s.ekf[i]));
    }
    processed += static_cast<int64_t>(s.ekf.size());
  }
  state.counters["ekf_samples_per_s"] = benchmark::Counter(static_cast<double>(processed), benchmark::Counter::kIsRate);
}

// Baseline: the paper's rule, nothing else — the newest detection when it says detected, else the EKF.
void BM_Switcher_Baseline_NaiveRule(benchmark::State& state) {
  const Stream& s = stream();
  int64_t processed = 0;
  for (auto _ : state) {
    VisionInput newest{};
    for (size_t i = 0; i < s.ekf.size(); ++i) {
      for (const auto& d : s.det[i]) newest = d;
      Eigen::Vector2d out = newest.detected ? Eigen::Vector2d(newest.position.head<2>()) : s.ekf[i].position;
      benchmark::DoNotOptimize(out);
    }
    processed += static_cast<int64_t>(s.ekf.size());
  }
  state.counters["ekf_samples_per_s"] = benchmark::Counter(static_cast<double>(processed), benchmark::Counter::kIsRate);
}

}  // namespace

BENCHMARK(BM_Switcher_Baseline_NaiveRule)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Switcher_Core)->Unit(benchmark::kMillisecond);
