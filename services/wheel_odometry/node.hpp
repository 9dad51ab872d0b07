#pragma once
#include <tandem/node.hpp>

namespace tandem::odometry {
// wheel_odometry: WHEEL_TICKS in, WHEEL_ODOMETRY out.
NodeSpec wheel_odometry_spec();
}  // namespace tandem::odometry
