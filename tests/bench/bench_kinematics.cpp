// UR10e kinematics throughput over random reachable poses (target >= 1 M IK solves/s): the
// allocation-free solve(), inverse() (IkResult, allocates), nearest(), beside FK as the baseline.
#include <tandem/arm_kinematics.hpp>
#include <tandem/rng.hpp>

#include <benchmark/benchmark.h>

#include <vector>

using namespace tandem;

namespace {

struct Poses {
  std::unique_ptr<ArmKinematics> arm = make_ur10e(ur10e_limits());
  std::vector<Eigen::VectorXd> q, seed;  // generating joints; the current joints, close to them
  std::vector<Eigen::Isometry3d, Eigen::aligned_allocator<Eigen::Isometry3d>> T;
};

const Poses& poses() {
  static const Poses p = [] {
    Poses s;
    Rng rng(21);
    for (int i = 0; i < 4096; ++i) {
      Eigen::VectorXd q(6), seed(6);
      for (int j = 0; j < 6; ++j) {
        q[j] = rng.uniform(-M_PI, M_PI);
        seed[j] = q[j] + rng.normal(0.02);  // a controller's current joints, near the answer
      }
      s.q.push_back(q);
      s.seed.push_back(seed);
      s.T.push_back(s.arm->forward(q));
    }
    return s;
  }();
  return p;
}

template <typename F>
void run(benchmark::State& state, const char* counter, F&& f) {
  const Poses& p = poses();
  int64_t n = 0;
  for (auto _ : state) {
    for (size_t i = 0; i < p.T.size(); ++i) f(p, i);
    n += static_cast<int64_t>(p.T.size());
  }
  state.counters[counter] = benchmark::Counter(static_cast<double>(n), benchmark::Counter::kIsRate);
}

void BM_Ur10e_Baseline_Forward(benchmark::State& state) {
  run(state, "fk_per_s", [](const Poses& p, size_t i) { benchmark::DoNotOptimize(p.arm->forward(p.q[i])); });
}

void BM_Ur10e_Solve(benchmark::State& state) {
  IkSolutions out;
  run(state, "ik_per_s", [&](const Poses& p, size_t i) {
    p.arm->solve(p.T[i], p.seed[i], out);
    benchmark::DoNotOptimize(out);
  });
}

void BM_Ur10e_Inverse(benchmark::State& state) {
  run(state, "ik_per_s", [](const Poses& p, size_t i) { benchmark::DoNotOptimize(p.arm->inverse(p.T[i], p.seed[i])); });
}

void BM_Ur10e_Nearest(benchmark::State& state) {
  run(state, "nearest_per_s",
      [](const Poses& p, size_t i) { benchmark::DoNotOptimize(p.arm->nearest(p.T[i], p.seed[i])); });
}

}  // namespace

BENCHMARK(BM_Ur10e_Baseline_Forward)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Ur10e_Solve)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Ur10e_Inverse)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Ur10e_Nearest)->Unit(benchmark::kMicrosecond);
