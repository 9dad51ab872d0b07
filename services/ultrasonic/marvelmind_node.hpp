#pragma once
#include <tandem/node.hpp>

#include <memory>

namespace tandem::ultrasonic {
// ultrasonic with `source: marvelmind`: the hedgehog on a serial port (ultrasonic.marvelmind), its
// positions on ULTRASONIC and, with publish_imu, its IMU on IMU. Reads the `marvelmind` section of
// the ultrasonic section `c` (or records its schema when describing).
std::unique_ptr<Node> make_marvelmind_node(const Config& c);
}  // namespace tandem::ultrasonic
