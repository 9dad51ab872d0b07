#pragma once
#include "interaction_controller.hpp"

#include <tandem/arm_state_t.hpp>
#include <tandem/node.hpp>
#include <tandem/robot_position_t.hpp>

#include <string>

namespace tandem::arm_control {

// arm_control: ROBOT_POSITION and ARM_STATE in; ARM_COMMAND (125 Hz), INTERACTION and
// MOBILE_COMMAND (on change and at 10 Hz) out.
NodeSpec arm_control_spec();
InteractionParams parse_interaction_params(const Config& c);

// Input checks (pure): empty string = valid, else the reason for dropping.
// (time is checked by each stream's UtimeGate)
std::string check_robot_position(const robot_position_t& m);
std::string check_arm_state(const arm_state_t& m, int dof);

}  // namespace tandem::arm_control
