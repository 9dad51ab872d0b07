// tandem_replay: runs service nodes over a recorded log, deterministically.
#include "offline.hpp"
#include "progress.hpp"

#include <tandem/config.hpp>

#include <tandem/cli.hpp>

#include <CLI/CLI.hpp>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <iostream>

int main(int argc, char** argv) {
  CLI::App app{"Replay a log through tandem nodes: writes the input events plus the nodes' outputs"};
  tandem::ReplayOptions o;
  app.add_option("--in", o.in, "input lcm-logger file")->required()->check(CLI::ExistingFile);
  app.add_option("--out", o.out, "output log")->required();
  app.add_option("--config", o.config, "profile YAML")->required();
  app.add_option("--set", o.overrides, "override a config key: section.key=value (repeatable)");
  app.add_option("--nodes", o.nodes, "comma-separated nodes to run")->capture_default_str();
  bool quiet = false;
  app.add_flag("-q,--quiet", quiet, "print nothing on success");
  tandem::cli::parse(app, argc, argv);
  std::error_code ec;
  if (std::filesystem::exists(o.out) && std::filesystem::equivalent(o.in, o.out, ec)) {
    std::cerr << "tandem_replay: --out " << o.out << " is the input log: not overwritten\n";
    return 1;
  }
  try {
    const auto t0 = std::chrono::steady_clock::now();
    tandem::ProgressLine progress("tandem replay");
    o.progress = [&](const tandem::Progress& p) { progress(p); };
    tandem::ReplaySummary s = tandem::replay_log(o);
    progress.finish();
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (s.events_in == 0) {
      std::cerr << "tandem_replay: " << o.in << " holds no events: nothing replayed\n";
      return 1;
    }
    // damage is not silent: on stderr also with -q (exit 0: every event that could be read was)
    if (s.read.damaged() || s.time_outliers > 0 || s.clock_reanchors > 0)
      std::cerr << "tandem_replay: warning: " << o.in << " is damaged: " << s.read.bytes_skipped << " bytes skipped in "
                << s.read.damaged_regions << " places, " << s.read.repaired_headers << " event headers repaired, "
                << s.time_outliers << " events with a time far from the log's, " << s.clock_reanchors
                << " gaps closed up\n";
    // a node with nothing to work on replays "successfully" into nothing: said, also with -q
    for (const auto& [node, inputs] : s.starved) {
      std::cerr << "tandem_replay: warning: node " << node << " got no input: " << o.in << " has none of";
      for (const auto& ch : inputs) std::cerr << ' ' << ch;
      std::cerr << "\n";
    }
    if (!quiet)
      std::cout << "replayed " << s.events_in << " events (" << s.log_seconds << " s of log) through " << o.nodes
                << ": " << s.events_passed << " passed, " << s.events_replaced << " replaced, " << s.events_out
                << " written to " << o.out << " in " << wall << " s ("
                << static_cast<long long>(std::llround(wall > 0 ? s.log_seconds / wall : 0))
                << "x real time, the profile's set-up included)\n";
  } catch (const tandem::ConfigError& e) {
    std::cerr << "config error: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "replay failed: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
