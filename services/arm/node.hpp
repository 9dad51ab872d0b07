#pragma once
#include "hover_arm.hpp"
#include "joint_arm.hpp"

#include <tandem/node.hpp>

namespace tandem::arm {
// arm: ARM_STATE out at its rate. `source: sim` tracks ARM_COMMAND joint by joint within the
// joint speed and acceleration limits of the profile's `arm_model`; `source: hover` is a
// Cartesian stand-in (no joints) that carries the eye-in-hand camera above ROBOT_POSITION.
NodeSpec arm_spec();
}  // namespace tandem::arm
