#pragma once
#include <tandem/node.hpp>

#include <Eigen/Core>

#include <array>
#include <string>

namespace tandem::ultrasonic {
// ultrasonic (simulated source): GROUND_TRUTH in, ULTRASONIC out after its latency.
NodeSpec ultrasonic_spec();
// Why four beacons (m, U) cannot give usable fixes at mobile-beacon height z over the area they
// span (HDOP > 5, or they span less than 0.2 m); empty if they can.
std::string degenerate_geometry(const std::array<Eigen::Vector3d, 4>& beacons, double z);
}  // namespace tandem::ultrasonic
