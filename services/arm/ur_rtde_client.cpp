#include "ur_rtde_client.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace tandem::arm::rtde {
namespace {

std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.6f", v);
  return b;
}

// expected answer types of the recipes, in request order
const std::vector<FieldType> kOutputTypes = {FieldType::Double, FieldType::Vector6d, FieldType::Vector6d,
                                             FieldType::Vector6d, FieldType::Uint32};
const std::vector<FieldType> kInputTypes = {FieldType::Int32,  FieldType::Int32,  FieldType::Double, FieldType::Double,
                                            FieldType::Double, FieldType::Double, FieldType::Double, FieldType::Double};
constexpr uint32_t kPlaying = 2;  // runtime_state PLAYING (reference §2)

}  // namespace

std::string control_script(const ScriptParams& p) {
  const std::string m = std::to_string(kModeRegister), s = std::to_string(kSeqRegister);
  std::string q = "[";
  for (int i = 0; i < 6; ++i)
    q += (i ? ", " : "") + std::string("read_input_float_register(") + std::to_string(kTargetRegister + i) + ")";
  q += "]";
  // Each cycle: a fresh target (the sequence number moved within watchdog_s) in servo mode is
  // servoj'd for one controller step; otherwise the arm is stopped once (stopj) and the program
  // waits a step (sync). servoj blocks for t = one step, so the loop runs at the control rate.
  return "def tandem_servo():\n"
         "  watchdog_s = " +
         num(p.watchdog_s) +
         "\n"
         "  stop_decel = " +
         num(p.stop_decel) +
         "\n"
         "  servo_lookahead = " +
         num(p.lookahead_s) +
         "\n"
         "  servo_gain = " +
         num(p.gain) +
         "\n"
         "  steptime = get_steptime()\n"
         "  seq_seen = read_input_integer_register(" +
         s +
         ")\n"
         "  stale_s = watchdog_s\n"
         "  moving = False\n"
         "  while True:\n"
         "    cmd_mode = read_input_integer_register(" +
         m +
         ")\n"
         "    seq = read_input_integer_register(" +
         s +
         ")\n"
         "    if seq != seq_seen:\n"
         "      seq_seen = seq\n"
         "      stale_s = 0.0\n"
         "    else:\n"
         "      stale_s = stale_s + steptime\n"
         "    end\n"
         "    if cmd_mode == 1 and stale_s < watchdog_s:\n"
         "      q = " +
         q +
         "\n"
         "      servoj(q, t=steptime, lookahead_time=servo_lookahead, gain=servo_gain)\n"
         "      moving = True\n"
         "    else:\n"
         "      if moving:\n"
         "        stopj(stop_decel)\n"
         "        moving = False\n"
         "      end\n"
         "      sync()\n"
         "    end\n"
         "  end\n"
         "end\n";
}

const char* phase_name(Phase p) {
  switch (p) {
    case Phase::Idle:
      return "idle";
    case Phase::Connecting:
      return "connecting";
    case Phase::Negotiating:
      return "negotiating the protocol version";
    case Phase::Version:
      return "reading the controller version";
    case Phase::SetupOutputs:
      return "setting up the output recipe";
    case Phase::SetupInputs:
      return "setting up the input recipe";
    case Phase::Starting:
      return "starting";
    case Phase::Streaming:
      return "streaming";
  }
  return "?";
}

const std::vector<std::string>& Client::output_names() {
  static const std::vector<std::string> n = {"timestamp", "actual_q", "actual_qd", "actual_TCP_pose", "runtime_state"};
  return n;
}
const std::vector<std::string>& Client::input_names() {
  static const std::vector<std::string> n = [] {
    std::vector<std::string> v = {"input_int_register_" + std::to_string(kModeRegister),
                                  "input_int_register_" + std::to_string(kSeqRegister)};
    for (int i = 0; i < 6; ++i) v.push_back("input_double_register_" + std::to_string(kTargetRegister + i));
    return v;
  }();
  return n;
}

Client::Client(const ClientParams& p) : p_(p), backoff_s_(p.reconnect_min_s) {}

void Client::connecting(Utime now) {
  phase_ = Phase::Connecting;
  phase_since_ = now;
  framer_.reset();
  out_.clear();
  close_.reset();
  script_pending_ = script_sent_ = servoing_ = have_sample_ = false;
  runtime_state_ = 0;
  ++counters_.connects;
}

void Client::connected(Utime now) {
  if (phase_ != Phase::Connecting) return;
  phase_ = Phase::Negotiating;
  send(request_protocol_version(2));
  (void)now;
}

void Client::lost(Utime now, const std::string& reason) {
  if (phase_ == Phase::Idle) return;
  fail(now, reason);
  close_.reset();  // the node knows: it reported it
}

void Client::fail(Utime now, const std::string& reason) {
  ++counters_.failures;
  reason_ = reason;
  close_ = reason;
  const bool was_streaming = phase_ == Phase::Streaming;
  phase_ = Phase::Idle;
  out_.clear();
  script_pending_ = servoing_ = false;
  // a link that streamed starts its retries from the shortest wait again
  if (was_streaming) backoff_s_ = p_.reconnect_min_s;
  retry_at_ = now + from_seconds(backoff_s_);
  backoff_s_ = std::min(backoff_s_ * 2, p_.reconnect_max_s);
}

std::optional<std::string> Client::take_close() {
  auto c = std::move(close_);
  close_.reset();
  return c;
}

void Client::received(const uint8_t* data, size_t size, Utime now) {
  if (phase_ == Phase::Idle || phase_ == Phase::Connecting) return;
  packets_.clear();
  framer_.feed(data, size, packets_);
  for (const Packet& p : packets_) {
    on_packet(p, now);
    if (phase_ == Phase::Idle) return;
  }
  if (framer_.failed()) fail(now, "RTDE stream lost: a packet size outside 3.." + std::to_string(kMaxPacketSize));
}

void Client::on_packet(const Packet& p, Utime now) {
  if (p.type == static_cast<uint8_t>(Type::TextMessage)) {
    // any time, setup included (reference §1.3)
    ++counters_.text_messages;
    if (auto m = parse_text_message(p)) {
      last_text_ = m->source + ": " + m->message;
      if (m->level <= 1) ++counters_.controller_errors;
    }
    return;
  }
  if (phase_ == Phase::Streaming) {
    if (p.type == static_cast<uint8_t>(Type::DataPackage)) return on_data(p, now);
    ++counters_.unexpected_packets;
    return;
  }
  on_setup(p, now);
}

void Client::on_setup(const Packet& p, Utime now) {
  const auto expect = [&](Type t) {
    if (p.type == static_cast<uint8_t>(t)) return true;
    fail(now, std::string("expected ") + type_name(static_cast<uint8_t>(t)) + " while " + phase_name(phase_) +
                  ", got " + type_name(p.type));
    return false;
  };
  const auto check_types = [&](const SetupAnswer& a, const std::vector<std::string>& names,
                               const std::vector<FieldType>& want, Recipe& into, const char* what) {
    if (a.types.size() != names.size())
      return fail(now, std::string(what) + " recipe: " + std::to_string(a.types.size()) + " types for " +
                           std::to_string(names.size()) + " names"),
             false;
    for (size_t i = 0; i < names.size(); ++i) {
      const auto t = parse_field_type(a.types[i]);
      if (!t || *t != want[i])
        return fail(now, std::string(what) + " recipe: " + names[i] + " is " + a.types[i]), false;
    }
    into = *make_recipe(a);
    return true;
  };
  switch (phase_) {
    case Phase::Negotiating: {
      if (!expect(Type::RequestProtocolVersion)) return;
      const auto ok = parse_accepted(p);
      if (!ok) return fail(now, "bad REQUEST_PROTOCOL_VERSION answer");
      if (!*ok) return fail(now, "the controller refused RTDE protocol version 2");
      phase_ = Phase::Version;
      return send(request_urcontrol_version());
    }
    case Phase::Version: {
      if (!expect(Type::GetUrcontrolVersion)) return;
      const auto v = parse_urcontrol_version(p);
      if (!v) return fail(now, "bad GET_URCONTROL_VERSION answer (not 16 bytes)");
      version_ = *v;
      // CB3 (major < 5) runs at 125 Hz, e-Series at 500 Hz (reference §3)
      const double max_hz = v->major < 5 ? 125 : 500;
      if (p_.frequency_hz > max_hz)
        return fail(now, "frequency_hz " + num(p_.frequency_hz) + " above this controller's " + num(max_hz) + " Hz");
      phase_ = Phase::SetupOutputs;
      return send(request_setup_outputs(p_.frequency_hz, output_names()));
    }
    case Phase::SetupOutputs: {
      if (!expect(Type::SetupOutputs)) return;
      const auto a = parse_setup_answer(p);
      if (!a) return fail(now, "bad SETUP_OUTPUTS answer");
      if (!check_types(*a, output_names(), kOutputTypes, output_, "output")) return;
      phase_ = Phase::SetupInputs;
      return send(request_setup_inputs(input_names()));
    }
    case Phase::SetupInputs: {
      if (!expect(Type::SetupInputs)) return;
      const auto a = parse_setup_answer(p);
      if (!a) return fail(now, "bad SETUP_INPUTS answer");
      if (!check_types(*a, input_names(), kInputTypes, input_, "input")) return;
      if (input_.id == 0) return fail(now, "input recipe: id 0 (refused)");
      phase_ = Phase::Starting;
      return send(request_start());
    }
    case Phase::Starting: {
      // a data package before the answer means the controller started (URCL, reference §1.3)
      const bool early_data = p.type == static_cast<uint8_t>(Type::DataPackage);
      if (!early_data) {
        if (!expect(Type::Start)) return;
        const auto ok = parse_accepted(p);
        if (!ok) return fail(now, "bad CONTROL_PACKAGE_START answer");
        if (!*ok) return fail(now, "the controller refused to start");
      }
      phase_ = Phase::Streaming;
      ++counters_.handshakes;
      last_data_ = now;
      // the registers hold "stop" before the program runs, then the program goes out
      send_inputs(kModeStop, last_q_);
      script_pending_ = true;
      if (early_data) on_data(p, now);
      return;
    }
    default:
      ++counters_.unexpected_packets;
      return;
  }
}

void Client::on_data(const Packet& p, Utime now) {
  const auto v = parse_data(p, output_);
  if (!v) {
    ++counters_.bad_data_packages;
    return;
  }
  ArmSample s;
  s.received = now;
  s.timestamp = (*v)[0][0];
  std::copy_n((*v)[1].begin(), 6, s.q.begin());
  std::copy_n((*v)[2].begin(), 6, s.qd.begin());
  std::copy_n((*v)[3].begin(), 6, s.tcp.begin());
  s.runtime_state = static_cast<uint32_t>((*v)[4][0]);
  const bool finite = std::isfinite(s.timestamp) &&
                      std::all_of(s.q.begin(), s.q.end(), [](double x) { return std::isfinite(x); }) &&
                      std::all_of(s.qd.begin(), s.qd.end(), [](double x) { return std::isfinite(x); }) &&
                      std::all_of(s.tcp.begin(), s.tcp.end(), [](double x) { return std::isfinite(x); });
  if (!finite) {
    ++counters_.bad_data_packages;
    return;
  }
  ++counters_.data_packages;
  last_data_ = now;
  last_q_ = s.q;
  have_sample_ = true;
  runtime_state_ = s.runtime_state;
  samples_.push_back(s);
}

void Client::tick(Utime now) {
  switch (phase_) {
    case Phase::Idle:
      return;
    case Phase::Connecting:
      if (now - phase_since_ > from_seconds(p_.handshake_timeout_s))
        fail(now, "connect timed out after " + num(p_.handshake_timeout_s) + " s");
      return;
    case Phase::Streaming:
      if (now - last_data_ > from_seconds(p_.data_timeout_s))
        return fail(now, "no data package for " + num(p_.data_timeout_s) + " s");
      if (servoing_ && now - last_command_ > from_seconds(p_.command_timeout_s)) {
        // commands stopped: the program stops the arm (stopj) and holds
        send_inputs(kModeStop, last_target_);
        servoing_ = false;
        ++counters_.watchdog_stops;
      }
      return;
    default:
      if (now - phase_since_ > from_seconds(p_.handshake_timeout_s))
        fail(now, std::string("handshake timed out ") + phase_name(phase_));
      return;
  }
}

Client::CommandResult Client::command(Utime now, const Joints& q) {
  if (phase_ != Phase::Streaming || !have_sample_) {
    ++counters_.commands_not_streaming;
    return CommandResult::NotStreaming;
  }
  for (size_t j = 0; j < 6; ++j)
    if (!(std::fabs(q[j] - last_q_[j]) <= p_.max_target_error_rad)) {
      ++counters_.commands_too_far;
      return CommandResult::TooFar;
    }
  ++seq_;
  last_command_ = now;
  last_target_ = q;
  servoing_ = true;
  send_inputs(kModeServo, q);
  ++counters_.commands_sent;
  return CommandResult::Sent;
}

void Client::send_inputs(int32_t mode, const Joints& q) {
  std::vector<std::vector<double>> v = {{double(mode)}, {double(seq_)}};
  for (double x : q) v.push_back({x});
  send(data_package(input_, v));
}

void Client::send(const std::vector<uint8_t>& bytes) { out_.insert(out_.end(), bytes.begin(), bytes.end()); }

std::vector<uint8_t> Client::take_rtde_bytes() {
  std::vector<uint8_t> b;
  b.swap(out_);
  return b;
}

std::optional<std::string> Client::take_script() {
  if (!script_pending_) return std::nullopt;
  script_pending_ = false;
  script_sent_ = true;
  ++counters_.scripts_sent;
  script_at_ = last_data_;
  return control_script(p_.script);
}

std::vector<ArmSample> Client::take_samples() {
  std::vector<ArmSample> s;
  s.swap(samples_);
  return s;
}

bool Client::script_running(Utime now) const {
  if (phase_ != Phase::Streaming || !script_sent_) return false;
  if (now - script_at_ < from_seconds(1.0)) return true;  // a second to start
  return runtime_state_ == kPlaying;
}

}  // namespace tandem::arm::rtde
