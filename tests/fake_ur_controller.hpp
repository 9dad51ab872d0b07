#pragma once
// A fake UR e-Series controller for the tests, written from ../shared/reference/ur-rtde.md and
// independent of the client's code: an RTDE server (V, v, O, I, S, P, U, M; types by name,
// NOT_FOUND for the rest), a script port that takes a URScript program, understands the one the
// arm service sends (registers, watchdog, stopj deceleration) and runs it natively: servoj
// towards the target of the input registers while its sequence number moves, stopj when the
// mode goes to 0 or the sequence number stands still for the program's watchdog_s. Joints are
// integrated in 2 ms steps (the e-Series control rate); data packages go out at the requested
// frequency. Everything sent and received is recorded with its time (wall clock, s).
#include <array>
#include <atomic>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace tandem::test {

using Joints6 = std::array<double, 6>;

class FakeUrController {
 public:
  struct Options {
    Joints6 q0{-1.6220, 2.6285, 1.9158, 0.1681, 1.5708, -3.0904};
    uint32_t major = 5, minor = 12, bugfix = 2, build = 0;
    double max_speed = 1.0;  // rad/s, the fake's servoj tracking
  };
  struct Sent {  // one data package
    double wall_s, timestamp;
    Joints6 q, qd, tcp;
  };
  struct Servo {  // a new target (sequence number moved) in servo mode
    double wall_s;
    int32_t seq;
    Joints6 q;
  };
  struct Stop {
    double wall_s;
    std::string why;  // "mode 0" (the client asked) or "watchdog" (the program's own)
  };

  FakeUrController() : FakeUrController(Options{}) {}
  explicit FakeUrController(const Options& o);
  ~FakeUrController();
  int rtde_port() const { return rtde_port_; }
  int script_port() const { return script_port_; }

  // Closes both client connections now (the listening sockets stay: the client may come back).
  void drop_connections() { drop_ = true; }
  // Drops the connections and, for `seconds`, closes every new one at once (a controller
  // rebooting): the client sees its connects accepted and closed.
  void refuse_for(double seconds);
  // Sends these bytes on the RTDE connection as they are, between two data packages.
  void inject(const std::vector<uint8_t>& bytes);

  std::vector<Sent> sent() const;
  std::vector<Servo> servos() const;
  std::vector<Stop> stops() const;
  std::vector<std::string> scripts() const;
  std::vector<std::string> errors() const;    // protocol violations the fake saw from the client
  std::vector<double> connect_times() const;  // wall s of each RTDE accept
  std::vector<double> start_times() const;    // wall s of each accepted START
  int handshakes() const;                     // START accepted
  double requested_frequency() const;
  std::vector<std::string> requested_outputs() const;
  bool program_running() const;
  Joints6 q() const;
  Joints6 qd() const;

 private:
  void run();
  void step(double now);
  void on_rtde_bytes(double now);
  void on_rtde_packet(uint8_t type, const std::vector<uint8_t>& payload, double now);
  void on_script_bytes();
  void send_rtde(uint8_t type, const std::vector<uint8_t>& payload);
  void close_clients();
  void error(const std::string& e);

  Options o_;
  int rtde_listen_ = -1, script_listen_ = -1, rtde_ = -1, script_ = -1, rtde_port_ = 0, script_port_ = 0;
  std::atomic<bool> stop_{false}, drop_{false};
  std::atomic<double> refuse_until_{0};
  std::thread thread_;
  mutable std::mutex mu_;
  // protocol state (thread only)
  std::vector<uint8_t> rtde_in_;
  std::string script_in_;
  int protocol_ = 1;
  bool streaming_ = false;
  std::vector<std::string> out_names_;
  std::vector<std::vector<std::string>> in_recipes_;  // by id - 1
  double frequency_ = 0;
  int send_every_ = 4;
  long steps_ = 0;
  // the program (thread only, read under mu_)
  bool running_ = false, moving_ = false;
  double watchdog_s_ = 0, stop_decel_ = 0, last_seq_change_ = 0;
  int32_t regs_int_[48]{};
  double regs_double_[48]{};
  int32_t seq_seen_ = 0;
  Joints6 q_{}, qd_{};
  // records (under mu_)
  std::vector<Sent> sent_;
  std::vector<Servo> servos_;
  std::vector<Stop> stops_;
  std::vector<std::string> scripts_, errors_, requested_outputs_;
  std::vector<double> connects_, starts_;
  std::vector<uint8_t> inject_;
  int handshakes_ = 0;
};

}  // namespace tandem::test
