#pragma once
// Input checks shared by nodes: a failed check is counted on STATUS with its reason and the
// message is dropped.
#include <tandem/pose_t.hpp>
#include <tandem/status.hpp>
#include <tandem/time.hpp>
#include <tandem/validate.hpp>

#include <string>

namespace tandem {

// A pose stream (GROUND_TRUTH, WHEEL_ODOMETRY): finite values, utime strictly increasing.
class PoseStreamCheck {
 public:
  explicit PoseStreamCheck(std::string channel) : channel_(std::move(channel)) {}
  bool accept(const pose_t& m, StatusCounters& status) {
    if (!all_finite(m.position) || !all_finite(m.orientation) || !all_finite(m.velocity) ||
        !all_finite(m.acceleration) || !all_finite(m.angular_velocity)) {
      status.drop_bad_input(channel_ + ": non-finite value");
      return false;
    }
    if (m.utime <= last_) {
      status.drop_bad_input(channel_ + ": utime not increasing");
      return false;
    }
    last_ = m.utime;
    return true;
  }

 private:
  std::string channel_;
  Utime last_ = 0;
};

}  // namespace tandem
