#pragma once
#include "position_switch.hpp"

#include <tandem/ekf_state_t.hpp>
#include <tandem/marker_detection_t.hpp>
#include <tandem/node.hpp>

#include <string>

namespace tandem::switcher {

// switcher: MARKER_DETECTION and EKF_STATE in, ROBOT_POSITION out (one per EKF_STATE).
NodeSpec switcher_spec();
SwitchParams parse_switch_params(const Config& c);

// Input checks (pure): empty string = valid, else the reason for dropping.
// (time is checked by each stream's UtimeGate)
std::string check_ekf_state(const ekf_state_t& m);
std::string check_detection(const marker_detection_t& m);

}  // namespace tandem::switcher
