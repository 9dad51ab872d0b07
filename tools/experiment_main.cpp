// tandem_experiment: the paper's experiments on the simulated cell in simulated time, each with a
// report folder (log, metrics.json, CSVs, plots, report.md beside the paper's figures).
#include "experiments.hpp"

#include <tandem/cli.hpp>
#include <tandem/config.hpp>

#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

int main(int argc, char** argv) {
  CLI::App app{
      "Run one of the paper's experiments (or all) on the simulated cell and write its report.\n"
      "Experiments:\n" +
      tandem::describe_experiments() + "  all           every one, and an index page"};
  std::string name, out = "run/experiments", config = std::string(TANDEM_SOURCE_DIR) + "/deploy/profiles/sim.yaml";
  uint64_t seed = 1;
  bool strict = false, with_images = false, live = false;
  app.add_option("name", name, "experiment name, or all")->required();
  app.add_option("--seed", seed, "1: the profile's seeds; others shift every simulated sensor's seed")
      ->check(tandem::cli::positive_number())
      ->capture_default_str();
  app.add_option("--out", out, "reports go to OUT/NAME (which must not hold files yet)")->capture_default_str();
  app.add_option("--config", config, "profile")->check(CLI::ExistingFile)->capture_default_str();
  app.add_flag("--strict", strict, "exit 1 when a target is missed (default: listed, exit 0)");
  app.add_flag("--with-images", with_images,
               "keep CAMERA_IMAGE in the logs (default: the frames reach vision but are left out of the log, "
               "~9 MB per simulated second)");
  app.add_flag("--live", live,
               "run the same services as processes on the live bus under supervisord, in real time, recorded by "
               "lcm-logger (as long as the runs last, plus a few seconds each; in a private network namespace "
               "without a multicast route); not bit-deterministic");
  tandem::cli::parse(app, argc, argv);
  // live: the launcher's live-run starts each run (`tandem experiment` names itself; run directly,
  // the checkout's launcher with this build's executables)
  std::string launcher;
  if (const char* l = std::getenv("TANDEM_LAUNCHER"); l && *l) {
    launcher = l;
  } else {
    launcher = std::string(TANDEM_SOURCE_DIR) + "/tools/tandem";
    std::error_code ec;
    const auto bin = std::filesystem::read_symlink("/proc/self/exe", ec).parent_path();
    if (!ec && !std::getenv("TANDEM_BUILD")) setenv("TANDEM_BUILD", bin.parent_path().c_str(), 1);
  }

  std::vector<std::string> names = tandem::experiment_names();
  if (name != "all") {
    if (std::find(names.begin(), names.end(), name) == names.end()) {
      std::cerr << "tandem_experiment: unknown experiment '" << name << "' (tandem_experiment --help lists them)\n";
      return tandem::cli::kUsageExit;
    }
    names = {name};
  }
  int missed = 0;
  std::ostringstream index;
  index << "# tandem experiments (seed " << seed << ")\n\n| experiment | seconds | targets missed | report |\n"
        << "|---|---|---|---|\n";
  try {
    for (const auto& n : names) {
      const auto t0 = std::chrono::steady_clock::now();
      const tandem::ExperimentOutcome r = tandem::run_experiment({n, config, out, seed, with_images, live, launcher});
      const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      std::cout << n << ": " << r.report << " (" << r.plots.size() << " plots, " << s << " s)";
      if (r.failed_targets.empty())
        std::cout << ", every target met\n";
      else
        std::cout << ", targets missed:\n";
      for (const auto& f : r.failed_targets) std::cout << "  - " << f << "\n";
      std::cout.flush();
      missed += static_cast<int>(r.failed_targets.size());
      index << "| " << n << " | " << static_cast<int>(s + 0.5) << " | " << r.failed_targets.size() << " | [" << n
            << "/report.md](" << n << "/report.md) |\n";
    }
  } catch (const tandem::ConfigError& e) {
    std::cerr << "tandem_experiment: " << e.what() << "\n";
    return tandem::cli::kUsageExit;
  } catch (const std::exception& e) {
    std::cerr << "tandem_experiment: " << e.what() << "\n";
    return 1;
  }
  if (name == "all") {
    const std::string path = out + "/index.md";
    std::ofstream(path) << index.str();
    std::cout << "index: " << path << "\n";
  }
  return strict && missed ? 1 : 0;
}
