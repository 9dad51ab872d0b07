#pragma once
// Live host: nodes on a real LCM bus with the wall clock. Single-threaded: LCM callbacks and
// timers run on the thread that calls run().
#include <tandem/host_base.hpp>
#include <tandem/node.hpp>

#include <lcm/lcm-cpp.hpp>

#include <atomic>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace tandem {

class LiveHost : public HostBase {
 public:
  // Throws std::runtime_error if the LCM URL cannot be opened.
  explicit LiveHost(const std::string& lcm_url);
  ~LiveHost();

  void add_node(const std::string& name, std::unique_ptr<Node> node);
  // Runs until `stop` becomes true (signal handlers set it). Returns the exit code.
  int run(const std::atomic<bool>& stop);

 private:
  class Context;
  struct Timer {
    Utime due;
    uint64_t seq;
    Utime period;      // 0: one-shot
    NodeContext* ctx;  // whose STATUS counts the callback's failures
    std::shared_ptr<std::function<void(Utime)>> fn;
  };
  struct Later {
    bool operator()(const Timer& a, const Timer& b) const { return a.due != b.due ? a.due > b.due : a.seq > b.seq; }
  };
  void on_message(const lcm::ReceiveBuffer* rbuf, const std::string& channel);
  void add_timer(NodeContext* ctx, Utime due, Utime period, std::function<void(Utime)> fn);
  struct FdWatch {
    int id;
    int fd;
    NodeContext* ctx;  // whose STATUS counts the callback's failures
    std::shared_ptr<std::function<void(Utime)>> fn;
  };
  int add_watch(int fd, NodeContext* ctx, std::function<void(Utime)> fn);
  void remove_watch(int id);
  // Waits up to timeout_ms for LCM or a watched fd; handles what is ready. <0: LCM failed.
  int wait_and_handle(int timeout_ms);

  lcm::LCM lcm_;
  std::map<std::string, std::vector<std::function<void(const uint8_t*, size_t)>>> subscribers_;
  std::vector<Timer> timers_;  // heap
  uint64_t seq_ = 0;
  std::vector<FdWatch> watches_;
  int next_watch_id_ = 1;
};

}  // namespace tandem
