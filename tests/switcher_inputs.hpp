#pragma once
// The switcher's two inputs as messages, for tests that drive it through a host or the bus.
#include <tandem/ekf_state_t.hpp>
#include <tandem/marker_detection_t.hpp>
#include <tandem/time.hpp>

namespace tandem::test {

// A RUNNING EKF at (x, y), 5 mm sigma, its last fix 150 ms old.
inline ekf_state_t running_ekf(Utime t, double x, double y = -0.5) {
  ekf_state_t e{};
  e.utime = t;
  e.status = ekf_state_t::RUNNING;
  e.state[0] = x;
  e.state[1] = y;
  e.covariance[0] = e.covariance[5] = 2.5e-5;
  e.last_fix_utime = t - 150000;
  return e;
}

// The marker seen with the robot at (x, y).
inline marker_detection_t seen_at(Utime t, double x, double y = -0.5) {
  marker_detection_t d{};
  d.utime = t;
  d.detected = true;
  d.position[0] = x;
  d.position[1] = y;
  return d;
}

}  // namespace tandem::test
