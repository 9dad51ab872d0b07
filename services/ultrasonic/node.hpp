#pragma once
#include <tandem/node.hpp>

namespace tandem::ultrasonic {
// ultrasonic (simulated source): GROUND_TRUTH in, ULTRASONIC out after its latency.
NodeSpec ultrasonic_spec();
}  // namespace tandem::ultrasonic
