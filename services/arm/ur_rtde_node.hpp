#pragma once
// The `arm` service's `source: ur_rtde`: the thin node around the RTDE client core
// (ur_rtde_client.hpp). Two non-blocking TCP links through the host's fd seam — RTDE (30004)
// and the script port (30002) — a 2 ms tick for connects, timeouts and the command watchdog,
// ARM_COMMAND in, ARM_STATE out per data package. See docs/ur_rtde.md.
#include "tcp_link.hpp"
#include "ur_rtde_client.hpp"

#include <tandem/arm_kinematics.hpp>
#include <tandem/config.hpp>
#include <tandem/input_checks.hpp>
#include <tandem/node.hpp>

#include <memory>
#include <string>

namespace tandem::arm {

struct UrRtdeParams {
  std::string host;
  int rtde_port = 30004, script_port = 30002;
  bool ee_from_tcp = true;  // ee pose: the controller's actual_TCP_pose (else FK of actual_q)
  rtde::ClientParams client;
};
// Reads `arm.ur_rtde` (strict: finishes the section).
UrRtdeParams parse_ur_rtde(const Config& c);

class UrRtdeArm {
 public:
  UrRtdeArm(const UrRtdeParams& p, ArmModel model);
  void start(NodeContext& ctx);

 private:
  void service(Utime now);  // after every event: connects, closes, writes, publishes
  void open_links(Utime now);
  void close_links();
  void link_failed(Utime now, const std::string& why);
  void on_rtde_readable(Utime now);
  void on_script_readable(Utime now);
  void publish(const rtde::ArmSample& s);
  void report(StatusCounters& st);

  UrRtdeParams p_;
  ArmModel model_;
  rtde::Client client_;
  NodeContext* ctx_ = nullptr;
  TcpLink rtde_, script_;
  int rtde_watch_ = -1, script_watch_ = -1;
  std::string pending_script_;
  std::vector<uint8_t> rx_;
  Utime last_utime_ = 0;
  int64_t states_skipped_ = 0, tcp_vs_fk_um_ = 0;
  UtimeGate command_gate_{channel::kArmCommand};
};

}  // namespace tandem::arm
