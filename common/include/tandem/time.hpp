#pragma once
// Time in tandem is an int64 count of microseconds since the Unix epoch ("utime"), the LCM
// convention. Cores take it as an argument; only hosts read a clock.
#include <cstdint>

namespace tandem {

using Utime = int64_t;

constexpr Utime kMicrosPerSecond = 1000000;

constexpr double to_seconds(Utime us) { return static_cast<double>(us) * 1e-6; }
constexpr Utime from_seconds(double s) { return static_cast<Utime>(s * 1e6 + (s >= 0 ? 0.5 : -0.5)); }

// Wall clock, for live hosts and tools only.
Utime wall_utime();

}  // namespace tandem
