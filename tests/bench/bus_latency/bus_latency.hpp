#pragma once
// Shared parts of tandem_bus_latency: options, child processes, the camera load, the receiver
// thread and percentiles. bus_latency_main.cpp measures one hop (EKF_STATE -> ROBOT_POSITION),
// chain_latency.cpp the chain IMU -> ... -> ARM_COMMAND (--chain).
#include <tandem/cell_defaults.hpp>
#include <tandem/channels.hpp>
#include <tandem/image_t.hpp>
#include <tandem/time.hpp>

#include <lcm/lcm-cpp.hpp>

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

extern char** environ;

namespace tandem::bench {

using Clock = std::chrono::steady_clock;

inline volatile sig_atomic_t g_stop = 0;
inline void on_signal(int) { g_stop = 1; }

struct Options {
  std::string url = kDefaultBusUrl;
  std::string switcher, config, relay;
  std::string ekf, arm_control;  // --chain
  std::string log_dir = "/tmp";
  int rounds = 3;
  double seconds = 10.0;                                      // measured per round, after the warm-up
  double ekf_hz = 200.0, marker_hz = 30.0, camera_hz = 30.0;  // ekf_hz: the IMU rate with --chain
  double warmup_s = 1.0;                                      // after the first answer, before measuring
  double startup_timeout_s = 10.0;
  bool stand_in = false;                  // the relay plays the switcher: checks the harness itself
  bool paired = false;                    // both processes at once, EKF_STATE ticks alternating between them
  bool chain = false;                     // IMU -> ekf -> switcher -> arm_control beside three relays
  bool no_images = false;                 // no CAMERA_IMAGE load on the bus
  bool no_markers = false;                // --chain without MARKER_DETECTION: the switcher answers from the EKF
  int pin_harness = -1, pin_target = -1;  // --pin H:T; -1: where the scheduler puts them
};

inline Clock::duration seconds(double s) {
  return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
}

// argv behind `taskset -c CPU` (taskset execs: same pid), or unchanged for cpu < 0.
inline std::vector<std::string> pinned(std::vector<std::string> argv, int cpu) {
  if (cpu >= 0) argv.insert(argv.begin(), {"taskset", "-c", std::to_string(cpu)});
  return argv;
}

// Child process, stdout and stderr to a log file so the table stays readable.
class Child {
 public:
  Child(std::vector<std::string> argv, const std::string& log) {
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_adddup2(&fa, 1, 2);
    std::vector<char*> args;
    args.reserve(argv.size() + 1);
    for (auto& a : argv) args.push_back(a.data());
    args.push_back(nullptr);
    const int rc = posix_spawnp(&pid_, args[0], &fa, nullptr, args.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    if (rc != 0) throw std::runtime_error("cannot start " + argv[0]);
  }
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;
  ~Child() { stop(); }
  bool exited() {
    if (pid_ > 0 && waitpid(pid_, &raw_, WNOHANG) == pid_) pid_ = -1;
    return pid_ <= 0;
  }
  // SIGTERM, SIGKILL after 3 s; returns the exit status (128+signal when killed).
  int stop() {
    if (pid_ > 0) {
      kill(pid_, SIGTERM);
      for (int i = 0; i < 300 && !exited(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
      if (!exited()) {
        kill(pid_, SIGKILL);
        waitpid(pid_, &raw_, 0);
        pid_ = -1;
      }
    }
    return WIFEXITED(raw_) ? WEXITSTATUS(raw_) : 128 + WTERMSIG(raw_);
  }

 private:
  pid_t pid_ = -1;
  int raw_ = 0;
};

// One LCM instance and thread for every answer channel: receiving never waits on publishing,
// and --paired adds no second socket reading the camera frames. `subscribe` runs before the thread.
class Receiver {
 public:
  Receiver(const std::string& url, const std::function<void(lcm::LCM&)>& subscribe) : lcm_(url) {
    if (!lcm_.good()) throw std::runtime_error("cannot open LCM at " + url);
    subscribe(lcm_);
    thread_ = std::thread([this] {
      while (!stop_) lcm_.handleTimeout(20);
    });
  }
  ~Receiver() {
    stop_ = true;
    thread_.join();
  }

 private:
  lcm::LCM lcm_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

// 30 fps GRAY8 640x480 frames, as tandem_camera publishes them, from its own thread and socket.
// Publishes `msg` on `channel` at `hz` from its own thread and LCM instance (bus load beside the
// measured traffic), each copy stamped with the wall clock.
template <class T>
class PeriodicPublisher {
 public:
  PeriodicPublisher(const std::string& url, const char* channel, double hz, T msg) : lcm_(url), msg_(std::move(msg)) {
    if (!lcm_.good()) throw std::runtime_error("cannot open LCM at " + url);
    thread_ = std::thread([this, channel, hz] {
      const auto period = seconds(1.0 / hz);
      auto next = Clock::now();
      while (!stop_) {
        next += period;
        std::this_thread::sleep_until(next);
        msg_.utime = std::max(wall_utime(), msg_.utime + 1);
        lcm_.publish(channel, &msg_);
        ++published_;
      }
    });
  }
  ~PeriodicPublisher() {
    stop_ = true;
    thread_.join();
  }
  size_t published() const { return published_; }

 private:
  lcm::LCM lcm_;
  T msg_;
  std::atomic<bool> stop_{false};
  std::atomic<size_t> published_{0};
  std::thread thread_;
};

// A 640x480 GRAY8 frame (~300 KB), as the camera service sends.
inline tandem::image_t camera_frame() {
  tandem::image_t f{};
  f.width = 640;
  f.height = 480;
  f.row_stride = 640;
  f.pixelformat = tandem::image_t::GRAY8;
  f.size = 640 * 480;
  f.data.resize(f.size);
  for (int i = 0; i < f.size; ++i) f.data[i] = static_cast<uint8_t>((i % 640 + i / 640) & 0xff);
  return f;
}

// 30 fps camera frames on the bus.
class CameraLoad {
 public:
  // hz 0: no images (the benchmark's quiet-bus case)
  CameraLoad(const std::string& url, double hz) {
    if (hz > 0) pub_.emplace(url, tandem::channel::kCameraImage, hz, camera_frame());
  }
  size_t frames() const { return pub_ ? pub_->published() : 0; }

 private:
  std::optional<PeriodicPublisher<tandem::image_t>> pub_;
};

inline double percentile(const std::vector<double>& sorted, double p) {  // nearest rank
  const size_t rank = static_cast<size_t>(std::ceil(p * static_cast<double>(sorted.size())));
  return sorted[std::min(sorted.size() - 1, rank == 0 ? 0 : rank - 1)];
}

inline double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n == 0 ? NAN : (n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]));
}

// --chain: the chain benchmark (chain_latency.cpp). Returns the process exit code.
int run_chain(const Options& o);

}  // namespace tandem::bench
