#include "node_registry.hpp"

#include "arm/node.hpp"
#include "arm_control/node.hpp"
#include "camera/node.hpp"
#include "ekf/node.hpp"
#include "imu/node.hpp"
#include "sim_world/node.hpp"
#include "switcher/node.hpp"
#include "ultrasonic/node.hpp"
#include "vision/node.hpp"
#include "wheel_odometry/node.hpp"

#include <sstream>
#include <stdexcept>

namespace tandem {

const std::vector<NodeSpec>& all_node_specs() {
  static const std::vector<NodeSpec> specs = {
      sim::sim_world_spec(),           imu::imu_spec(),           ultrasonic::ultrasonic_spec(),
      odometry::wheel_odometry_spec(), ekf::ekf_spec(),           camera::camera_spec(),
      vision::vision_spec(),           switcher::switcher_spec(), arm::arm_spec(),
      arm_control::arm_control_spec(),
  };
  return specs;
}

const NodeSpec& node_spec(const std::string& name) {
  for (const auto& s : all_node_specs())
    if (s.name == name) return s;
  std::string known;
  for (const auto& s : all_node_specs()) known += (known.empty() ? "" : ", ") + s.name;
  throw std::invalid_argument("unknown node '" + name + "' (known: " + known + ")");
}

std::vector<NodeSpec> node_specs(const std::string& comma_list) {
  std::vector<NodeSpec> out;
  std::stringstream ss(comma_list);
  std::string item;
  while (std::getline(ss, item, ','))
    if (!item.empty()) out.push_back(node_spec(item));
  return out;
}

}  // namespace tandem
