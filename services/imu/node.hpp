#pragma once
#include <tandem/node.hpp>

namespace tandem::imu {
// imu (simulated source): GROUND_TRUTH in, IMU out.
NodeSpec imu_spec();
}  // namespace tandem::imu
