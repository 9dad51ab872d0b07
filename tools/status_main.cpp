// tandem_status: listens to STATUS on the bus for a moment and prints one line per service.
#include <tandem/bounded_decode.hpp>
#include <tandem/cell_defaults.hpp>
#include <tandem/channels.hpp>
#include <tandem/status_t.hpp>
#include <tandem/time.hpp>

#include <tandem/cli.hpp>

#include <CLI/CLI.hpp>
#include <lcm/lcm-cpp.hpp>

#include <cstdio>
#include <iostream>
#include <map>

namespace {
struct Listener {
  std::map<std::string, tandem::status_t> latest;
  int64_t undecodable = 0;
  // raw, so that a malformed STATUS is counted instead of throwing out of LCM's callback
  void on_status(const lcm::ReceiveBuffer* rbuf, const std::string&) {
    tandem::status_t m;
    if (tandem::decode_bounded(m, static_cast<const uint8_t*>(rbuf->data), rbuf->data_size)) {
      latest[m.service] = m;
      return;
    }
    ++undecodable;
  }
};
const char* state_name(int8_t s) {
  return s == tandem::status_t::OK ? "OK" : s == tandem::status_t::DEGRADED ? "DEGRADED" : "ERROR";
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Print the latest STATUS of every tandem service on the bus"};
  std::string url = tandem::kDefaultBusUrl;
  double seconds = 2.5;
  bool counters = false;
  app.add_option("--lcm-url", url, "LCM URL")->capture_default_str();
  app.add_option("--listen", seconds, "seconds to listen")->capture_default_str();
  app.add_flag("--counters", counters, "print the service counters too");
  tandem::cli::parse(app, argc, argv);
  lcm::LCM lcm(url);
  if (!lcm.good()) {
    std::cerr << "cannot open LCM URL " << url << "\n";
    return 1;
  }
  Listener l;
  lcm.subscribe(tandem::channel::kStatus, &Listener::on_status, &l);
  const tandem::Utime end = tandem::wall_utime() + tandem::from_seconds(seconds);
  while (tandem::wall_utime() < end) lcm.handleTimeout(50);
  if (l.latest.empty()) {
    std::cout << "no STATUS heard in " << seconds << " s on " << url << "\n";
    return 3;
  }
  std::printf("%-16s %-9s %10s %10s %8s  %s\n", "service", "state", "in", "out", "bad_in", "message");
  for (const auto& kv : l.latest) {
    const auto& m = kv.second;
    std::printf("%-16s %-9s %10lld %10lld %8lld  %s\n", m.service.c_str(), state_name(m.state),
                static_cast<long long>(m.messages_in), static_cast<long long>(m.messages_out),
                static_cast<long long>(m.dropped_bad_input), m.message.c_str());
    if (counters)
      for (int i = 0; i < m.num_counters; ++i)
        std::printf("    %-30s %lld\n", m.counter_names[i].c_str(), static_cast<long long>(m.counter_values[i]));
  }
  if (l.undecodable) std::printf("(%lld undecodable STATUS messages ignored)\n", static_cast<long long>(l.undecodable));
  return 0;
}
