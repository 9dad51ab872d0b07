#pragma once
#include "marker_tracker.hpp"

#include <tandem/node.hpp>

namespace tandem::vision {
// vision: CAMERA_IMAGE (+ ARM_STATE, ROBOT_POSITION) in, MARKER_DETECTION out, one per image.
NodeSpec vision_spec();
TrackerParams parse_tracker_params(const Config& c);
}  // namespace tandem::vision
