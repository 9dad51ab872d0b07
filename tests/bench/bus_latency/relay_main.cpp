// tandem_bus_relay: the do-nothing baseline of the bus-latency benchmark. Subscribes one channel
// and republishes the received bytes unchanged on another, so its latency is LCM's own hop.
// --period-ms P makes it a timer-driven stage instead (the baseline for tandem_arm_control, which
// publishes ARM_COMMAND on its own 125 Hz timer, not per input): every P ms it republishes the
// newest message received, on the same timer loop as the services' runtime.
#include <lcm/lcm-cpp.hpp>

#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

namespace {

volatile std::sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

class Relay {
 public:
  Relay(lcm::LCM& lcm, std::string out, bool timed) : lcm_(lcm), out_(std::move(out)), timed_(timed) {}
  // LCM 1.3.1 has no raw-buffer lambda subscribe: a member handler it is.
  void on_message(const lcm::ReceiveBuffer* rbuf, const std::string&) {
    if (!timed_) {
      lcm_.publish(out_, rbuf->data, rbuf->data_size);
      return;
    }
    const auto* p = static_cast<const uint8_t*>(rbuf->data);
    newest_.assign(p, p + rbuf->data_size);
    have_ = true;
  }
  // Timer tick: the newest message again, every tick once there is one (as arm_control commands
  // every cycle, new position or not).
  void tick() {
    if (have_) lcm_.publish(out_, newest_.data(), static_cast<unsigned>(newest_.size()));
  }

 private:
  lcm::LCM& lcm_;
  std::string out_;
  bool timed_;
  std::vector<uint8_t> newest_;
  bool have_ = false;
};

int64_t now_us() {
  using namespace std::chrono;
  return duration_cast<microseconds>(steady_clock::now().time_since_epoch()).count();
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"republish the raw bytes of one LCM channel on another (latency baseline)"};
  std::string url, in = "EKF_STATE", out = "RELAY_OUT";
  double period_ms = 0;
  app.add_option("--lcm-url", url, "LCM URL (empty: LCM's default)");
  app.add_option("--in", in, "channel to subscribe");
  app.add_option("--out", out, "channel to republish on");
  app.add_option("--period-ms", period_ms,
                 "0: republish each message on arrival; > 0: republish the newest every period")
      ->check(CLI::Range(0.0, 10000.0));
  CLI11_PARSE(app, argc, argv);
  if (in == out) {
    std::fprintf(stderr, "tandem_bus_relay: --in and --out must differ (it would feed itself)\n");
    return 2;
  }

  // No SA_RESTART: a signal ends the wait in handleTimeout, the loop then sees g_stop.
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigaction(SIGTERM, &sa, nullptr);
  sigaction(SIGINT, &sa, nullptr);

  lcm::LCM lcm(url);
  if (!lcm.good()) {
    std::fprintf(stderr, "tandem_bus_relay: cannot open LCM at '%s'\n", url.c_str());
    return 1;
  }
  const int64_t period = static_cast<int64_t>(period_ms * 1000.0);
  Relay relay(lcm, out, period > 0);
  lcm.subscribe(in, &Relay::on_message, &relay);
  // The loop of tandem::LiveHost::run (common/src/live_host.cpp), which drives the services'
  // timers: run what is due, keep the cadence (skip ahead only when far behind), then wait for a
  // message or the next due time in whole milliseconds, rounded up. The same wake-up pattern as
  // arm_control's, so the baseline's timer wait is the service's timer wait.
  int64_t due = now_us() + period;
  while (!g_stop) {
    int timeout_ms = 200;
    if (period > 0) {
      int64_t now = now_us();
      while (due <= now) {
        relay.tick();
        int64_t next = due + period;
        if (next < now - 10 * period) next = now + period;
        due = next;
        now = now_us();
      }
      timeout_ms = static_cast<int>(std::clamp<int64_t>((due - now_us() + 999) / 1000, 0, 100));
    }
    if (lcm.handleTimeout(timeout_ms) < 0 && !g_stop) {
      std::fprintf(stderr, "tandem_bus_relay: LCM handle failed\n");
      return 1;
    }
  }
  return 0;
}
