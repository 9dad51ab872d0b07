#pragma once
// Bus-test helpers: start real service executables, talk to them over LCM.
#include <tandem/time.hpp>

#include <lcm/lcm-cpp.hpp>

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

extern char** environ;

namespace tandem::test {

inline const char* kBusUrl = "udpm://239.255.76.67:7667?ttl=0";

class Process {
 public:
  explicit Process(std::vector<std::string> argv, const std::string& stderr_file = "",
                   const std::string& stdout_file = "") {
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    if (!stderr_file.empty())
      posix_spawn_file_actions_addopen(&fa, 2, stderr_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (!stdout_file.empty())
      posix_spawn_file_actions_addopen(&fa, 1, stdout_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    std::vector<char*> args;
    args.reserve(argv.size() + 1);
    for (auto& a : argv) args.push_back(a.data());
    args.push_back(nullptr);
    if (posix_spawn(&pid_, args[0], &fa, nullptr, args.data(), environ) != 0)
      throw std::runtime_error("spawn " + argv[0]);
    posix_spawn_file_actions_destroy(&fa);
  }
  ~Process() { stop(); }
  pid_t pid() const { return pid_; }
  // SIGTERM, then wait; returns the exit status.
  int stop() {
    if (pid_ <= 0) return status_;
    kill(pid_, SIGTERM);
    return wait();
  }
  int wait() {
    if (pid_ <= 0) return status_;
    int st = 0;
    waitpid(pid_, &st, 0);
    pid_ = -1;
    status_ = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
    return status_;
  }

 private:
  pid_t pid_ = -1;
  int status_ = -1;
};

inline std::string bin(const std::string& name) { return std::string(TANDEM_BIN_DIR) + "/" + name; }

// Handles LCM until pred() is true or the timeout passes; returns pred().
template <class Pred>
bool pump_until(lcm::LCM& lcm, double timeout_s, Pred pred) {
  const Utime end = wall_utime() + from_seconds(timeout_s);
  while (!pred() && wall_utime() < end) lcm.handleTimeout(20);
  return pred();
}

}  // namespace tandem::test
