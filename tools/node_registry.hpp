#pragma once
// Every service node that offline tools (replay, simulated time) can host in-process.
#include <tandem/node.hpp>

#include <string>
#include <vector>

namespace tandem {

// The whole simulated cell, in start order (what `tandem sim` and `tandem up` run).
inline constexpr const char* kCellNodes =
    "sim_world,imu,ultrasonic,wheel_odometry,ekf,camera,vision,switcher,arm,arm_control";

const std::vector<NodeSpec>& all_node_specs();
// Throws std::invalid_argument naming the known nodes if `name` is not one.
const NodeSpec& node_spec(const std::string& name);
// "a,b,c" -> specs, in the given order.
std::vector<NodeSpec> node_specs(const std::string& comma_list);

}  // namespace tandem
