#pragma once
#include "hover_arm.hpp"

#include <tandem/node.hpp>

namespace tandem::arm {
// arm: ROBOT_POSITION in, ARM_STATE out at its rate. `source: hover` is the Cartesian stand-in
// (no joints) that carries the eye-in-hand camera above the robot.
NodeSpec arm_spec();
}  // namespace tandem::arm
