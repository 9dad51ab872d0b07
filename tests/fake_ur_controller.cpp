#include "fake_ur_controller.hpp"

#include <tandem/arm_kinematics.hpp>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <map>
#include <regex>
#include <sstream>
#include <stdexcept>

namespace tandem::test {
namespace {

double wall_s() {
  using namespace std::chrono;
  return duration<double>(system_clock::now().time_since_epoch()).count();
}

// big-endian, written here from the reference (not the client's helpers)
void be16(std::vector<uint8_t>& b, uint16_t v) {
  b.push_back(uint8_t(v >> 8));
  b.push_back(uint8_t(v));
}
void be32(std::vector<uint8_t>& b, uint32_t v) {
  for (int i = 3; i >= 0; --i) b.push_back(uint8_t(v >> (8 * i)));
}
void bed(std::vector<uint8_t>& b, double d) {
  uint64_t u;
  std::memcpy(&u, &d, 8);
  for (int i = 7; i >= 0; --i) b.push_back(uint8_t(u >> (8 * i)));
}
uint32_t rd32(const uint8_t* p) { return uint32_t(p[0]) << 24 | uint32_t(p[1]) << 16 | uint32_t(p[2]) << 8 | p[3]; }
double rdd(const uint8_t* p) {
  const uint64_t u = uint64_t(rd32(p)) << 32 | rd32(p + 4);
  double d;
  std::memcpy(&d, &u, 8);
  return d;
}

int listen_loopback(int* port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  const int one = 1;
  ::setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;  // ephemeral
  if (::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 || ::listen(fd, 4) != 0)
    throw std::runtime_error("fake controller: cannot listen on 127.0.0.1");
  socklen_t n = sizeof a;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &n);
  *port = ntohs(a.sin_port);
  return fd;
}

std::vector<std::string> split(const std::string& s, char c) {
  std::vector<std::string> out;
  std::string cur;
  std::istringstream in(s);
  while (std::getline(in, cur, c)) out.push_back(cur);
  return out;
}

// types of the outputs the fake knows (reference §2); anything else is NOT_FOUND
std::string output_type(const std::string& name) {
  static const std::map<std::string, std::string> t = {
      {"timestamp", "DOUBLE"},  {"actual_q", "VECTOR6D"},    {"actual_qd", "VECTOR6D"}, {"actual_TCP_pose", "VECTOR6D"},
      {"target_q", "VECTOR6D"}, {"runtime_state", "UINT32"}, {"robot_mode", "INT32"}};
  auto it = t.find(name);
  return it == t.end() ? "NOT_FOUND" : it->second;
}
int reg_index(const std::string& name, const std::string& prefix) {
  if (name.rfind(prefix, 0) != 0) return -1;
  const std::string n = name.substr(prefix.size());
  if (n.empty() || n.size() > 2 || !std::all_of(n.begin(), n.end(), ::isdigit)) return -1;
  const int i = std::stoi(n);
  return i < 48 ? i : -1;
}
std::string input_type(const std::string& name) {
  if (reg_index(name, "input_int_register_") >= 0) return "INT32";
  if (reg_index(name, "input_double_register_") >= 0) return "DOUBLE";
  return "NOT_FOUND";
}

}  // namespace

FakeUrController::FakeUrController(const Options& o) : o_(o), q_(o.q0) {
  rtde_listen_ = listen_loopback(&rtde_port_);
  script_listen_ = listen_loopback(&script_port_);
  thread_ = std::thread([this] { run(); });
}

FakeUrController::~FakeUrController() {
  stop_ = true;
  thread_.join();
  close_clients();
  ::close(rtde_listen_);
  ::close(script_listen_);
}

void FakeUrController::refuse_for(double seconds) {
  refuse_until_ = wall_s() + seconds;
  drop_ = true;
}

void FakeUrController::inject(const std::vector<uint8_t>& bytes) {
  std::lock_guard<std::mutex> l(mu_);
  inject_.insert(inject_.end(), bytes.begin(), bytes.end());
}

void FakeUrController::error(const std::string& e) {
  std::lock_guard<std::mutex> l(mu_);
  errors_.push_back(e);
}

void FakeUrController::close_clients() {
  if (rtde_ >= 0) ::close(rtde_);
  if (script_ >= 0) ::close(script_);
  rtde_ = script_ = -1;
  rtde_in_.clear();
  script_in_.clear();
  streaming_ = false;
  protocol_ = 1;
  in_recipes_.clear();
  out_names_.clear();
}

void FakeUrController::run() {
  double next_step = wall_s();
  while (!stop_) {
    if (drop_.exchange(false)) close_clients();
    std::vector<pollfd> fds = {{rtde_listen_, POLLIN, 0}, {script_listen_, POLLIN, 0}};
    if (rtde_ >= 0) fds.push_back({rtde_, POLLIN, 0});
    if (script_ >= 0) fds.push_back({script_, POLLIN, 0});
    const int wait_ms = std::max(0, int((next_step - wall_s()) * 1000));
    ::poll(fds.data(), fds.size(), wait_ms);
    const double now = wall_s();
    if (fds[0].revents & POLLIN) {
      const int c = ::accept4(rtde_listen_, nullptr, nullptr, SOCK_CLOEXEC);
      if (c >= 0 && now < refuse_until_) {
        ::close(c);
      } else if (c >= 0) {
        if (rtde_ >= 0) ::close(rtde_);  // one client: a new one replaces the old
        rtde_ = c;
        rtde_in_.clear();
        streaming_ = false;
        protocol_ = 1;
        in_recipes_.clear();
        out_names_.clear();
        std::lock_guard<std::mutex> l(mu_);
        connects_.push_back(now);
      }
    }
    if (fds[1].revents & POLLIN) {
      const int c = ::accept4(script_listen_, nullptr, nullptr, SOCK_CLOEXEC);
      if (c >= 0 && now < refuse_until_) {
        ::close(c);
      } else if (c >= 0) {
        if (script_ >= 0) ::close(script_);
        script_ = c;
        script_in_.clear();
      }
    }
    for (size_t i = 2; i < fds.size(); ++i) {
      if (!fds[i].revents) continue;
      uint8_t buf[4096];
      const ssize_t n = ::recv(fds[i].fd, buf, sizeof buf, MSG_DONTWAIT);
      if (fds[i].fd == rtde_ && rtde_ >= 0) {
        if (n <= 0) {
          ::close(rtde_);
          rtde_ = -1;
          streaming_ = false;
          continue;
        }
        rtde_in_.insert(rtde_in_.end(), buf, buf + n);
        on_rtde_bytes(now);
      } else if (fds[i].fd == script_ && script_ >= 0) {
        if (n <= 0) {
          ::close(script_);
          script_ = -1;  // a program sent before keeps running (it does not need the socket)
          continue;
        }
        script_in_.append(reinterpret_cast<const char*>(buf), size_t(n));
        on_script_bytes();
      }
    }
    while (wall_s() >= next_step) {
      step(next_step);
      next_step += 0.002;
      if (next_step < wall_s() - 0.1) next_step = wall_s();  // descheduled: no burst
    }
  }
}

void FakeUrController::send_rtde(uint8_t type, const std::vector<uint8_t>& payload) {
  if (rtde_ < 0) return;
  std::vector<uint8_t> b;
  be16(b, uint16_t(payload.size() + 3));
  b.push_back(type);
  b.insert(b.end(), payload.begin(), payload.end());
  if (::send(rtde_, b.data(), b.size(), MSG_NOSIGNAL | MSG_DONTWAIT) != ssize_t(b.size()))
    error("fake: could not send a whole packet");
}

void FakeUrController::on_rtde_bytes(double now) {
  while (rtde_in_.size() >= 3) {
    const size_t n = size_t(rtde_in_[0]) << 8 | rtde_in_[1];
    if (n < 3) {
      error("client sent a packet size below 3");
      rtde_in_.clear();
      return;
    }
    if (rtde_in_.size() < n) return;
    const uint8_t type = rtde_in_[2];
    const std::vector<uint8_t> payload(rtde_in_.begin() + 3, rtde_in_.begin() + long(n));
    rtde_in_.erase(rtde_in_.begin(), rtde_in_.begin() + long(n));
    on_rtde_packet(type, payload, now);
  }
}

void FakeUrController::on_rtde_packet(uint8_t type, const std::vector<uint8_t>& p, double now) {
  switch (type) {
    case 'V': {
      if (p.size() != 2) return error("V: payload not 2 bytes");
      const int v = p[0] << 8 | p[1];
      const bool ok = v == 2;
      if (ok) protocol_ = 2;
      return send_rtde('V', {uint8_t(ok ? 1 : 0)});
    }
    case 'v': {
      if (!p.empty()) return error("v: payload not empty");
      std::vector<uint8_t> b;
      for (uint32_t x : {o_.major, o_.minor, o_.bugfix, o_.build}) be32(b, x);
      return send_rtde('v', b);
    }
    case 'O': {
      if (protocol_ != 2 || p.size() < 9) return error("O: not v2 or too short");
      const double f = rdd(p.data());
      if (!(f >= 1 && f <= 500)) return error("O: frequency out of range");
      send_every_ = std::max(1, int(std::lround(500.0 / f)));
      out_names_ = split(std::string(p.begin() + 8, p.end()), ',');
      std::string types;
      for (const auto& n : out_names_) types += (types.empty() ? "" : ",") + output_type(n);
      {
        std::lock_guard<std::mutex> l(mu_);
        requested_outputs_ = out_names_;
        frequency_ = f;
      }
      std::vector<uint8_t> b = {1};
      b.insert(b.end(), types.begin(), types.end());
      return send_rtde('O', b);
    }
    case 'I': {
      const auto names = split(std::string(p.begin(), p.end()), ',');
      std::string types;
      for (const auto& n : names) types += (types.empty() ? "" : ",") + input_type(n);
      in_recipes_.push_back(names);
      std::vector<uint8_t> b = {uint8_t(in_recipes_.size())};  // ids 1, 2, ... per connection
      b.insert(b.end(), types.begin(), types.end());
      return send_rtde('I', b);
    }
    case 'S': {
      const bool ok =
          !out_names_.empty() && std::none_of(out_names_.begin(), out_names_.end(),
                                              [](const std::string& n) { return output_type(n) == "NOT_FOUND"; });
      send_rtde('S', {uint8_t(ok ? 1 : 0)});
      if (!ok) return;
      streaming_ = true;
      {
        std::lock_guard<std::mutex> l(mu_);
        ++handshakes_;
        starts_.push_back(now);
      }
      // an unsolicited text message right away: the client must take it at any time
      const std::string msg = "fake controller streaming", src = "fake";
      std::vector<uint8_t> b = {uint8_t(msg.size())};
      b.insert(b.end(), msg.begin(), msg.end());
      b.push_back(uint8_t(src.size()));
      b.insert(b.end(), src.begin(), src.end());
      b.push_back(3);
      return send_rtde('M', b);
    }
    case 'P':
      streaming_ = false;
      return send_rtde('P', {1});
    case 'M':
      return;
    case 'U': {
      if (p.empty() || p[0] == 0 || p[0] > in_recipes_.size()) return error("U: unknown input recipe id");
      const auto& names = in_recipes_[p[0] - 1];
      size_t need = 1;
      for (const auto& n : names) need += input_type(n) == "INT32" ? 4 : 8;
      if (p.size() != need) return error("U: size does not match the input recipe");
      size_t at = 1;
      std::lock_guard<std::mutex> l(mu_);
      for (const auto& n : names) {
        if (int i = reg_index(n, "input_int_register_"); i >= 0) {
          regs_int_[i] = int32_t(rd32(&p[at]));
          at += 4;
        } else {
          regs_double_[reg_index(n, "input_double_register_")] = rdd(&p[at]);
          at += 8;
        }
      }
      // the program reads its registers each step; a moved sequence number is a new target
      if (running_ && regs_int_[25] != seq_seen_) {
        seq_seen_ = regs_int_[25];
        last_seq_change_ = now;
        if (regs_int_[24] == 1) {
          Joints6 t;
          for (int j = 0; j < 6; ++j) t[j] = regs_double_[24 + j];
          servos_.push_back({now, seq_seen_, t});
        }
      }
      return;
    }
    default:
      return error("unknown packet type " + std::to_string(type));
  }
}

void FakeUrController::on_script_bytes() {
  // a program: "def name():" in column 0 up to "end" in column 0 (reference §5.2)
  const size_t end = script_in_.find("\nend\n");
  if (end == std::string::npos) return;
  const std::string prog = script_in_.substr(0, end + 5);
  script_in_.erase(0, end + 5);
  std::smatch m;
  const std::regex def(R"(^def [a-z_]+\(\):\n)"), wd(R"(\n  watchdog_s = ([0-9.]+)\n)"),
      dec(R"(\n  stop_decel = ([0-9.]+)\n)");
  std::lock_guard<std::mutex> l(mu_);
  scripts_.push_back(prog);
  const bool reads = prog.find("read_input_integer_register(24)") != std::string::npos &&
                     prog.find("read_input_integer_register(25)") != std::string::npos &&
                     prog.find("read_input_float_register(29)") != std::string::npos &&
                     prog.find("servoj(q, t=steptime") != std::string::npos &&
                     prog.find("stopj(stop_decel)") != std::string::npos;
  if (!std::regex_search(prog, def) || !reads) {
    errors_.push_back("script: not the program the fake understands");
    return;
  }
  if (!std::regex_search(prog, m, wd)) return errors_.push_back("script: no watchdog_s");
  watchdog_s_ = std::stod(m[1]);
  if (!std::regex_search(prog, m, dec)) return errors_.push_back("script: no stop_decel");
  stop_decel_ = std::stod(m[1]);
  // a new program replaces the running one; it starts holding (stale_s = watchdog_s)
  running_ = true;
  moving_ = false;
  seq_seen_ = regs_int_[25];
  last_seq_change_ = -1e9;
}

void FakeUrController::step(double now) {
  std::lock_guard<std::mutex> l(mu_);
  constexpr double dt = 0.002;
  ++steps_;
  const bool servo = running_ && regs_int_[24] == 1 && now - last_seq_change_ < watchdog_s_;
  if (servo) {
    for (int j = 0; j < 6; ++j) {
      const double dq = std::clamp(regs_double_[24 + j] - q_[j], -o_.max_speed * dt, o_.max_speed * dt);
      q_[j] += dq;
      qd_[j] = dq / dt;
    }
    moving_ = true;
  } else {
    if (moving_) stops_.push_back({now, regs_int_[24] == 1 ? "watchdog" : "mode 0"});
    moving_ = false;
    for (int j = 0; j < 6; ++j) {  // stopj: decelerate to zero
      const double dv = std::min(std::fabs(qd_[j]), stop_decel_ * dt);
      qd_[j] -= std::copysign(dv, qd_[j]);
      q_[j] += qd_[j] * dt;
    }
  }
  if (!streaming_ || steps_ % send_every_ != 0) return;
  static const auto kin = make_ur10e(ur10e_limits());
  const Eigen::Isometry3d T = kin->forward(Eigen::Map<const Eigen::VectorXd>(q_.data(), 6));
  const Eigen::AngleAxisd aa(T.linear());
  const Eigen::Vector3d rv = aa.angle() * aa.axis();
  Sent s{now,
         50.0 + double(steps_) * dt,
         q_,
         qd_,
         {T.translation().x(), T.translation().y(), T.translation().z(), rv.x(), rv.y(), rv.z()}};
  std::vector<uint8_t> b = {1};
  for (const auto& n : out_names_) {
    if (n == "timestamp")
      bed(b, s.timestamp);
    else if (n == "actual_q" || n == "target_q")
      for (double x : s.q) bed(b, x);
    else if (n == "actual_qd")
      for (double x : s.qd) bed(b, x);
    else if (n == "actual_TCP_pose")
      for (double x : s.tcp) bed(b, x);
    else if (n == "runtime_state")
      be32(b, running_ ? 2 : 1);
    else if (n == "robot_mode")
      be32(b, 7);
  }
  sent_.push_back(s);
  send_rtde('U', b);
  if (!inject_.empty() && rtde_ >= 0) {
    ::send(rtde_, inject_.data(), inject_.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
    inject_.clear();
  }
}

std::vector<FakeUrController::Sent> FakeUrController::sent() const {
  std::lock_guard<std::mutex> l(mu_);
  return sent_;
}
std::vector<FakeUrController::Servo> FakeUrController::servos() const {
  std::lock_guard<std::mutex> l(mu_);
  return servos_;
}
std::vector<FakeUrController::Stop> FakeUrController::stops() const {
  std::lock_guard<std::mutex> l(mu_);
  return stops_;
}
std::vector<std::string> FakeUrController::scripts() const {
  std::lock_guard<std::mutex> l(mu_);
  return scripts_;
}
std::vector<std::string> FakeUrController::errors() const {
  std::lock_guard<std::mutex> l(mu_);
  return errors_;
}
std::vector<double> FakeUrController::connect_times() const {
  std::lock_guard<std::mutex> l(mu_);
  return connects_;
}
std::vector<double> FakeUrController::start_times() const {
  std::lock_guard<std::mutex> l(mu_);
  return starts_;
}
int FakeUrController::handshakes() const {
  std::lock_guard<std::mutex> l(mu_);
  return handshakes_;
}
double FakeUrController::requested_frequency() const {
  std::lock_guard<std::mutex> l(mu_);
  return frequency_;
}
std::vector<std::string> FakeUrController::requested_outputs() const {
  std::lock_guard<std::mutex> l(mu_);
  return requested_outputs_;
}
bool FakeUrController::program_running() const {
  std::lock_guard<std::mutex> l(mu_);
  return running_;
}
Joints6 FakeUrController::q() const {
  std::lock_guard<std::mutex> l(mu_);
  return q_;
}
Joints6 FakeUrController::qd() const {
  std::lock_guard<std::mutex> l(mu_);
  return qd_;
}

}  // namespace tandem::test
