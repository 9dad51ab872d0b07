#include "ur_rtde_node.hpp"

#include <tandem/arm_command_t.hpp>
#include <tandem/arm_state_t.hpp>
#include <tandem/channels.hpp>
#include <tandem/frames.hpp>
#include <tandem/status_t.hpp>

#include <cmath>
#include <cstdio>

namespace tandem::arm {

UrRtdeParams parse_ur_rtde(const Config& c) {
  UrRtdeParams p;
  p.host = c.string("host", "the controller's numeric IP address (no name lookup: it would block the host)");
  c.check(c.describing() || is_numeric_address(p.host), "host", "not a numeric IPv4 or IPv6 address");
  p.rtde_port = static_cast<int>(c.integer("rtde_port", 1, 65535, {"1", "RTDE port"}, 30004));
  p.script_port = static_cast<int>(
      c.integer("script_port", 1, 65535,
                {"1", "URScript port the control program goes to (30002 secondary, 30003 realtime)"}, 30002));
  rtde::ClientParams& k = p.client;
  k.frequency_hz = c.number("frequency_hz", 1, 500,
                            {"Hz", "RTDE output rate = ARM_STATE rate (e-Series up to 500, CB3 up to 125)"}, 125);
  k.command_timeout_s =
      c.number("command_timeout_s", 0.004, 5,
               {"s", "no ARM_COMMAND for this long: the arm is stopped (stopj) and holds until commands resume"}, 0.1);
  k.script.watchdog_s =
      c.number("script_watchdog_s", 0.004, 10,
               {"s",
                "the control program stops the arm by itself when its target stops changing this long "
                "(a dead host, a lost link); at least command_timeout_s"},
               0.2);
  c.check(c.describing() || k.script.watchdog_s >= k.command_timeout_s, "script_watchdog_s",
          "shorter than command_timeout_s (the program would stop the arm before the service does)");
  k.script.lookahead_s =
      c.number("servo_lookahead_s", 0.03, 0.2, {"s", "servoj lookahead_time: higher is smoother, slower"}, 0.1);
  k.script.gain = c.number("servo_gain", 100, 2000, {"1", "servoj gain (proportional)"}, 300);
  k.script.stop_decel = c.number("stop_decel", 0.1, 40, {"rad/s^2", "stopj deceleration of the leading joint"}, 2.0);
  k.max_target_error_rad =
      c.number("max_target_error_rad", 0.001, 6.3,
               {"rad", "an ARM_COMMAND joint farther than this from actual_q is refused (counted)"}, 0.5);
  k.data_timeout_s = c.number("data_timeout_s", 0.01, 10,
                              {"s", "no data package this long while streaming: the link is dead, reconnect"}, 0.5);
  k.handshake_timeout_s =
      c.number("handshake_timeout_s", 0.05, 30, {"s", "connect plus handshake must finish within this"}, 2.0);
  k.reconnect_min_s = c.number("reconnect_min_s", 0.01, 60, {"s", "first wait before reconnecting"}, 0.1);
  k.reconnect_max_s =
      c.number("reconnect_max_s", 0.01, 300, {"s", "longest wait between attempts (the wait doubles)"}, 2.0);
  c.check(c.describing() || k.reconnect_max_s >= k.reconnect_min_s, "reconnect_max_s", "below reconnect_min_s");
  p.ee_from_tcp = c.choice("ee_pose", {"tcp", "fk"},
                           "ARM_STATE's end-effector: tcp = the controller's actual_TCP_pose (its calibrated "
                           "kinematics and TCP offset), fk = arm_model's forward kinematics of actual_q",
                           "tcp") == "tcp";
  c.finish();
  return p;
}

UrRtdeArm::UrRtdeArm(const UrRtdeParams& p, ArmModel model) : p_(p), model_(std::move(model)), client_(p.client) {}

void UrRtdeArm::start(NodeContext& ctx) {
  ctx_ = &ctx;
  ctx.advertise(channel::kArmState);
  ctx.subscribe<arm_command_t>(channel::kArmCommand, [this, &ctx](const arm_command_t& m) {
    if (m.num_joints != 6) return ctx.status().drop_bad_input("ARM_COMMAND: num_joints is not 6");
    rtde::Joints q{};
    for (size_t j = 0; j < 6; ++j) {
      q[j] = m.joint_position[j];
      if (!std::isfinite(q[j])) return ctx.status().drop_bad_input("ARM_COMMAND: non-finite value");
    }
    if (!command_gate_.admit(m.utime, ctx.now(), ctx.status())) return;
    const Eigen::VectorXd qv = Eigen::Map<const Eigen::VectorXd>(q.data(), 6);
    if (!model_.kinematics->within_limits(qv))
      return ctx.status().drop_bad_input("ARM_COMMAND: outside the joint limits");
    switch (client_.command(ctx.now(), q)) {
      case rtde::Client::CommandResult::Sent:
        break;
      case rtde::Client::CommandResult::NotStreaming:
        ctx.status().count("commands_while_disconnected");
        break;
      case rtde::Client::CommandResult::TooFar:
        ctx.status().drop_bad_input("ARM_COMMAND: a joint farther than max_target_error_rad from actual_q");
        break;
    }
    service(ctx.now());
  });
  ctx.status().on_report([this](StatusCounters& st) { report(st); });
  ctx.every(2000, [this](Utime t) {  // 2 ms: connects, timeouts, the command watchdog
    client_.tick(t);
    service(t);
  });
  service(ctx.now());
}

void UrRtdeArm::open_links(Utime now) {
  client_.connecting(now);
  std::string why;
  if (!rtde_.open(p_.host, p_.rtde_port, &why)) return link_failed(now, "RTDE " + why);
  if (!script_.open(p_.host, p_.script_port, &why)) return link_failed(now, "script port " + why);
  rtde_watch_ = ctx_->watch_fd(rtde_.fd(), [this](Utime t) { on_rtde_readable(t); });
  script_watch_ = ctx_->watch_fd(script_.fd(), [this](Utime t) { on_script_readable(t); });
}

void UrRtdeArm::close_links() {
  if (rtde_watch_ >= 0) ctx_->unwatch_fd(rtde_watch_);
  if (script_watch_ >= 0) ctx_->unwatch_fd(script_watch_);
  rtde_watch_ = script_watch_ = -1;
  rtde_.close();
  script_.close();
  pending_script_.clear();
}

void UrRtdeArm::link_failed(Utime now, const std::string& why) {
  close_links();
  client_.lost(now, why);
}

void UrRtdeArm::on_rtde_readable(Utime now) {
  std::string why;
  if (!rtde_.connected()) {
    // readable while connecting: the connect failed (or, rarely, data came with it)
    const int c = rtde_.check_connected(&why);
    if (c < 0) return link_failed(now, "RTDE " + why);
    if (c == 0) return;
  }
  client_.connected(now);  // a connect that completed at once is seen here or in service()
  rx_.clear();
  switch (rtde_.read_some(rx_, &why)) {
    case TcpLink::Read::Closed:
      return link_failed(now, "the controller closed the RTDE connection");
    case TcpLink::Read::Error:
      return link_failed(now, "RTDE " + why);
    case TcpLink::Read::Nothing:
      break;
    case TcpLink::Read::Data:
      client_.received(rx_.data(), rx_.size(), now);
      break;
  }
  service(now);
}

void UrRtdeArm::on_script_readable(Utime now) {
  std::string why;
  if (!script_.connected()) {
    const int c = script_.check_connected(&why);
    if (c < 0) return link_failed(now, "script port " + why);
    if (c == 0) return;
  }
  // the secondary port streams robot state at 10 Hz: read and drop it (the buffer must not fill)
  rx_.clear();
  switch (script_.read_some(rx_, &why)) {
    case TcpLink::Read::Closed:
      return link_failed(now, "the controller closed the script connection");
    case TcpLink::Read::Error:
      return link_failed(now, "script port " + why);
    default:
      ctx_->status().count("script_port_bytes_read", static_cast<int64_t>(rx_.size()));
  }
  service(now);
}

void UrRtdeArm::service(Utime now) {
  if (client_.take_close()) close_links();
  std::string why;
  if (rtde_.is_open() && !rtde_.connected() && rtde_.check_connected(&why) < 0) return link_failed(now, "RTDE " + why);
  if (rtde_.connected()) client_.connected(now);  // once: the client ignores it after Connecting
  if (script_.is_open() && !script_.connected() && script_.check_connected(&why) < 0)
    return link_failed(now, "script port " + why);
  if (client_.want_connect(now)) open_links(now);
  if (!rtde_.is_open()) return;

  const std::vector<uint8_t> out = client_.take_rtde_bytes();
  if (!out.empty() && !rtde_.write(out.data(), out.size(), &why)) return link_failed(now, "RTDE " + why);
  if (rtde_.pending_out() && !rtde_.flush(&why)) return link_failed(now, "RTDE " + why);
  if (auto s = client_.take_script()) pending_script_ = *s;
  if (!pending_script_.empty() && script_.connected()) {
    const std::string s = std::move(pending_script_);
    pending_script_.clear();
    if (!script_.write(reinterpret_cast<const uint8_t*>(s.data()), s.size(), &why))
      return link_failed(now, "script port " + why);
  }
  if (script_.pending_out() && !script_.flush(&why)) return link_failed(now, "script port " + why);

  const std::vector<rtde::ArmSample> samples = client_.take_samples();
  if (samples.empty()) return;
  // only the newest of a burst: the older ones are stale by the time they are read
  states_skipped_ += static_cast<int64_t>(samples.size()) - 1;
  publish(samples.back());
}

void UrRtdeArm::publish(const rtde::ArmSample& s) {
  // utime = the host's receive time (see docs/ur_rtde.md), strictly increasing
  Utime t = s.received;
  if (t <= last_utime_) t = last_utime_ + 1;
  last_utime_ = t;
  const Eigen::VectorXd q = Eigen::Map<const Eigen::VectorXd>(s.q.data(), 6);
  const Eigen::Isometry3d fk = model_.kinematics->forward(q);
  Eigen::Isometry3d T_B_E = Eigen::Isometry3d::Identity();
  const Eigen::Vector3d rv(s.tcp[3], s.tcp[4], s.tcp[5]);
  // actual_TCP_pose = (x, y, z, rotation vector) in the controller's base frame
  T_B_E.linear() =
      rv.norm() > 0 ? Eigen::AngleAxisd(rv.norm(), rv.normalized()).toRotationMatrix() : Eigen::Matrix3d::Identity();
  T_B_E.translation() = Eigen::Vector3d(s.tcp[0], s.tcp[1], s.tcp[2]);
  const double d_um = (fk.translation() - T_B_E.translation()).norm() * 1e6;
  tcp_vs_fk_um_ = std::max(tcp_vs_fk_um_, static_cast<int64_t>(std::min(d_um, 1e12)));
  const Eigen::Isometry3d T_U_E = model_.T_U_B * (p_.ee_from_tcp ? T_B_E : fk);
  arm_state_t m{};
  m.utime = t;
  m.num_joints = 6;
  m.joint_position.assign(s.q.begin(), s.q.end());
  m.joint_velocity.assign(s.qd.begin(), s.qd.end());
  to_array(T_U_E.translation(), m.ee_position);
  quat_to_wxyz(Eigen::Quaterniond(T_U_E.linear()), m.ee_orientation);
  ctx_->publish(channel::kArmState, m);
}

void UrRtdeArm::report(StatusCounters& st) {
  const auto& c = client_.counters();
  const auto& f = client_.framing();
  st.set("connects", c.connects);
  st.set("handshakes", c.handshakes);
  st.set("link_failures", c.failures);
  st.set("data_packages", c.data_packages);
  st.set("bad_data_packages", c.bad_data_packages);
  st.set("unexpected_packets", c.unexpected_packets);
  st.set("rtde_bad_size", f.bad_size);
  st.set("rtde_unknown_type", f.unknown_type);
  st.set("text_messages", c.text_messages);
  st.set("controller_errors", c.controller_errors);
  st.set("servoj_targets_sent", c.commands_sent);
  st.set("commands_too_far", c.commands_too_far);
  st.set("watchdog_stops", c.watchdog_stops);
  st.set("scripts_sent", c.scripts_sent);
  st.set("states_skipped", states_skipped_);
  st.set("runtime_state", client_.runtime_state());
  st.set("tcp_vs_fk_um", tcp_vs_fk_um_);  // the largest since the last report
  tcp_vs_fk_um_ = 0;
  const Utime now = ctx_->now();
  char v[64];
  std::snprintf(v, sizeof v, "%u.%u.%u", client_.version().major, client_.version().minor, client_.version().bugfix);
  if (client_.phase() == rtde::Phase::Idle) {
    std::snprintf(v, sizeof v, "%.1f", std::max(0.0, to_seconds(client_.retry_at() - now)));
    st.set_state(status_t::DEGRADED,
                 "no link to the controller (" + client_.reason() + "); reconnecting in " + v + " s");
  } else if (client_.phase() != rtde::Phase::Streaming) {
    st.set_state(status_t::DEGRADED, std::string("connecting to the controller: ") + rtde::phase_name(client_.phase()));
  } else if (!client_.script_running(now)) {
    st.set_state(status_t::DEGRADED, "streaming from URControl " + std::string(v) +
                                         ", but the control program is not running (runtime_state " +
                                         std::to_string(client_.runtime_state()) + "): commands do not move the arm");
  } else {
    st.set_state(status_t::OK, "streaming from URControl " + std::string(v) +
                                   (client_.servoing() ? ", servoing" : ", holding (no fresh ARM_COMMAND)"));
  }
}

}  // namespace tandem::arm
