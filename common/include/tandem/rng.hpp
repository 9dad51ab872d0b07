#pragma once
// Seeded random source for the simulated sensors: the same seed gives the same run.
#include <cstdint>
#include <random>

namespace tandem {

class Rng {
 public:
  explicit Rng(uint64_t seed) : engine_(seed) {}
  double normal(double sigma) { return sigma > 0 ? sigma * unit_normal_(engine_) : 0.0; }
  double uniform(double lo, double hi) { return lo + (hi - lo) * unit_(engine_); }
  bool chance(double p) { return p > 0 && unit_(engine_) < p; }
  int index(int n) { return static_cast<int>(unit_(engine_) * n) % n; }

 private:
  std::mt19937_64 engine_;
  std::normal_distribution<double> unit_normal_{0.0, 1.0};
  std::uniform_real_distribution<double> unit_{0.0, 1.0};
};

}  // namespace tandem
