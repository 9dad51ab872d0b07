#pragma once
// The RTDE client of the `arm` service's `source: ur_rtde`, as a state machine: bytes and host
// timestamps in, bytes to send out. Pure: no sockets, no clock (the node owns both).
//
//   Idle --connect--> Connecting --TCP up--> Negotiating ('V' v2) --> Version ('v')
//     --> SetupOutputs ('O') --> SetupInputs ('I') --> Starting ('S') --> Streaming
//   any failure (refusal, bad answer, unparsable stream, timeout, lost link) --> Idle, and a
//   new attempt after a backoff that doubles from reconnect_min_s to reconnect_max_s.
//
// Commanding (docs/ur_rtde.md): once started, the client hands out a URScript program for the
// script port (30002) that servoj's the joint target it reads from RTDE input registers, and
// each ARM_COMMAND becomes one input data package (mode, a sequence number, six doubles). The
// program stops the arm itself (stopj) when the sequence number stops changing for
// script_watchdog_s — a dead host or a lost link — and the client stops it first (mode 0) when
// ARM_COMMANDs stop for command_timeout_s.
#include "ur_rtde_protocol.hpp"

#include <tandem/time.hpp>

#include <array>
#include <optional>
#include <string>
#include <vector>

namespace tandem::arm::rtde {

using Joints = std::array<double, 6>;

// The registers the program and the client share (the 24..47 range is the one the RTDE guide
// leaves to external RTDE clients; 0..23 are for fieldbus/PLC, reference §2).
constexpr int kModeRegister = 24;    // input_int_register_24: 0 hold (stopj), 1 servo
constexpr int kSeqRegister = 25;     // input_int_register_25: target sequence number
constexpr int kTargetRegister = 24;  // input_double_register_24..29: joint target, rad
constexpr int32_t kModeStop = 0, kModeServo = 1;

struct ScriptParams {
  double watchdog_s = 0.2;  // the sequence number unchanged this long: stopj
  double lookahead_s = 0.1;
  double gain = 300;
  double stop_decel = 2.0;  // rad/s^2, stopj
};
// The control program's text, def ... end, each line '\n'-terminated (reference §5.2).
std::string control_script(const ScriptParams& p);

struct ClientParams {
  double frequency_hz = 125;  // the output recipe's rate (ARM_STATE's rate)
  double handshake_timeout_s = 2.0;
  double data_timeout_s = 0.5;  // no data package this long while streaming: the link is dead
  double command_timeout_s = 0.1;
  double reconnect_min_s = 0.1, reconnect_max_s = 2.0;
  double max_target_error_rad = 0.5;  // a target farther than this from actual_q is refused
  ScriptParams script;
};

// One data package.
struct ArmSample {
  Utime received = 0;    // host time the package was read
  double timestamp = 0;  // controller time, s since it started
  Joints q{}, qd{}, tcp{};
  uint32_t runtime_state = 0;  // 2 = PLAYING
};

enum class Phase { Idle, Connecting, Negotiating, Version, SetupOutputs, SetupInputs, Starting, Streaming };
const char* phase_name(Phase p);

class Client {
 public:
  struct Counters {
    int64_t connects = 0, handshakes = 0, failures = 0, data_packages = 0, bad_data_packages = 0,
            unexpected_packets = 0, text_messages = 0, controller_errors = 0, commands_sent = 0,
            commands_not_streaming = 0, commands_too_far = 0, watchdog_stops = 0, scripts_sent = 0;
  };

  explicit Client(const ClientParams& p);

  // ---- the node's side of the sockets
  // True when the node should open the connection now (Idle and the backoff has passed).
  bool want_connect(Utime now) const { return phase_ == Phase::Idle && now >= retry_at_; }
  void connecting(Utime now);                       // the node started a TCP connect
  void connected(Utime now);                        // the RTDE connection is up: the handshake begins
  void lost(Utime now, const std::string& reason);  // the link failed (connect refused, EOF, error)
  void received(const uint8_t* data, size_t size, Utime now);
  void tick(Utime now);  // timeouts and the command watchdog
  // A close the client decided on (protocol failure, timeout): the reason, once. The node closes
  // both sockets; the client is already Idle with its backoff set.
  std::optional<std::string> take_close();

  // ---- ARM_COMMAND
  enum class CommandResult { Sent, NotStreaming, TooFar };
  CommandResult command(Utime now, const Joints& q);

  // ---- outputs
  std::vector<uint8_t> take_rtde_bytes();    // to write on the RTDE socket
  std::optional<std::string> take_script();  // the program, once per connection, after start
  std::vector<ArmSample> take_samples();     // data packages decoded since the last call

  Phase phase() const { return phase_; }
  const std::string& reason() const { return reason_; }  // why the last connection ended
  const ControllerVersion& version() const { return version_; }
  bool servoing() const { return servoing_; }
  // False once the program has had a second to start and runtime_state is not PLAYING.
  bool script_running(Utime now) const;
  uint32_t runtime_state() const { return runtime_state_; }
  const std::string& last_text() const { return last_text_; }
  const Counters& counters() const { return counters_; }
  const Framer::Counters& framing() const { return framer_.counters(); }
  Utime retry_at() const { return retry_at_; }

  // The recipes this client requests (names and expected types), for tests and the fake.
  static const std::vector<std::string>& output_names();
  static const std::vector<std::string>& input_names();

 private:
  void fail(Utime now, const std::string& reason);
  void on_packet(const Packet& p, Utime now);
  void on_setup(const Packet& p, Utime now);
  void on_data(const Packet& p, Utime now);
  void send(const std::vector<uint8_t>& bytes);
  void send_inputs(int32_t mode, const Joints& q);

  ClientParams p_;
  Phase phase_ = Phase::Idle;
  Framer framer_;
  std::vector<Packet> packets_;
  std::vector<uint8_t> out_;
  std::vector<ArmSample> samples_;
  std::optional<std::string> close_;
  std::string reason_ = "not connected yet", last_text_;
  Utime phase_since_ = 0, retry_at_ = 0, last_data_ = 0, last_command_ = 0, script_at_ = 0;
  double backoff_s_;
  ControllerVersion version_;
  Recipe output_, input_;
  bool script_pending_ = false, script_sent_ = false, servoing_ = false, have_sample_ = false;
  int32_t seq_ = 0;
  uint32_t runtime_state_ = 0;
  Joints last_q_{}, last_target_{};
  Counters counters_;
};

}  // namespace tandem::arm::rtde
