#pragma once
#include <tandem/node.hpp>

namespace tandem::sim {
// sim_world: publishes GROUND_TRUTH and WHEEL_TICKS, obeys MOBILE_COMMAND.
NodeSpec sim_world_spec();
}  // namespace tandem::sim
