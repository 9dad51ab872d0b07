// tandem_sim: the simulated cell in simulated time, as fast as the CPU allows, into a log.
#include "offline.hpp"
#include "progress.hpp"

#include <tandem/config.hpp>

#include <tandem/cli.hpp>

#include <CLI/CLI.hpp>

#include <iostream>

int main(int argc, char** argv) {
  CLI::App app{"Run tandem nodes in simulated time and record every message"};
  tandem::SimOptions o;
  app.add_option("--config", o.config, "profile YAML")->required();
  app.add_option("--set", o.overrides, "override a config key: section.key=value (repeatable)");
  app.add_option("--nodes", o.nodes, "comma-separated nodes to run")->capture_default_str();
  app.add_option("--duration", o.duration_s, "simulated seconds")
      ->capture_default_str()
      ->check(tandem::cli::positive_number());
  app.add_option("--start-utime", o.start_utime, "simulated start time (µs since epoch)")->capture_default_str();
  app.add_option("--out", o.out, "output log")->required();
  app.add_option("--exclude", o.exclude,
                 "a channel left out of the log, still delivered to the nodes (repeatable; e.g. CAMERA_IMAGE: "
                 "~9 MB per simulated second); default: every channel is written");
  tandem::cli::parse(app, argc, argv);
  try {
    tandem::ProgressLine progress("tandem sim");
    o.progress = [&](const tandem::Progress& p) { progress(p); };
    tandem::SimSummary s = tandem::run_simulation(o);
    progress.finish();
    std::cout << "simulated " << o.duration_s << " s: " << s.events_out - s.events_excluded << " events written to "
              << o.out;
    if (s.events_excluded > 0) std::cout << " (" << s.events_excluded << " of excluded channels left out)";
    std::cout << "\n";
  } catch (const tandem::ConfigError& e) {
    std::cerr << "config error: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "simulation failed: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
