#pragma once
// Checks a node applies to decoded input before it reaches a core.
#include <cmath>
#include <cstddef>

namespace tandem {

template <size_t N>
bool all_finite(const double (&v)[N]) {
  for (size_t i = 0; i < N; ++i)
    if (!std::isfinite(v[i])) return false;
  return true;
}
template <size_t N>
bool all_within(const double (&v)[N], double limit) {
  for (size_t i = 0; i < N; ++i)
    if (!(std::fabs(v[i]) <= limit)) return false;
  return true;
}

}  // namespace tandem
