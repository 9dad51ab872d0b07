// tandem_regress: the regression net. Replays every log in logs/ (or the LOGs given) through the
// current services as its .expected file says and compares every metric within its tolerance.
#include "regression.hpp"

#include <tandem/cli.hpp>
#include <tandem/config.hpp>

#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>

namespace fs = std::filesystem;

int main(int argc, char** argv) {
  CLI::App app{
      "Replay each regression log through the current services and check its metrics against LOG.expected "
      "(CHANNEL.metric expected tolerance; '# replay: NODES' and '# set: k=v' in its header say how).\n"
      "Exit 0: every metric within tolerance; 1: a metric outside it (or a log without its .expected); 2: usage."};
  std::vector<std::string> logs, overrides;
  std::string dir = std::string(TANDEM_SOURCE_DIR) + "/logs",
              config = std::string(TANDEM_SOURCE_DIR) + "/deploy/profiles/sim.yaml";
  bool update = false, quiet = false;
  app.add_option("logs", logs, "logs to check (default: every *.lcm in --logs)")->check(CLI::ExistingFile);
  app.add_option("--logs", dir, "folder of regression logs")->check(CLI::ExistingDirectory)->capture_default_str();
  app.add_option("--config", config, "profile")->check(CLI::ExistingFile)->capture_default_str();
  app.add_option("--set", overrides,
                 "override a config key for this check only: section.key=value (repeatable; not with --update)")
      ->allow_extra_args(false);
  app.add_flag("--update", update,
               "rewrite the expected values with what the current services give (tolerances and header kept), "
               "so a deliberate behaviour change shows in the diff");
  app.add_flag("-q,--quiet", quiet, "print only failures and the summary");
  tandem::cli::parse(app, argc, argv);
  if (update && !overrides.empty()) {
    std::cerr << "tandem_regress: --update writes the expected values of the logs' own settings; not with --set "
                 "(tandem_regress --help)\n";
    return tandem::cli::kUsageExit;
  }
  if (logs.empty()) {
    for (const auto& e : fs::directory_iterator(dir))
      if (e.is_regular_file() && e.path().extension() == ".lcm") logs.push_back(e.path().string());
    std::sort(logs.begin(), logs.end());
    if (logs.empty()) {
      std::cerr << "tandem_regress: no *.lcm in " << dir << "\n";
      return 1;
    }
  }
  const auto t0 = std::chrono::steady_clock::now();
  int failed = 0, checked = 0, changed = 0;
  std::vector<std::string> failures;
  try {
    for (const auto& log : logs) {
      const tandem::LogCheck c = tandem::check_log(log, config, overrides);
      checked += static_cast<int>(c.checks.size());
      failed += c.failed();
      for (const auto& m : c.checks)
        if (!m.ok) failures.push_back(fs::path(log).stem().string() + ": " + m.metric.key);
      if (!quiet || c.failed()) std::cout << tandem::to_table(c) << "\n";
      if (update) {
        const int n = tandem::update_expected(c);
        changed += n;
        std::cout << "updated " << c.expected_path << ": " << n << " values changed\n\n";
      }
    }
  } catch (const tandem::ConfigError& e) {
    std::cerr << "tandem_regress: config error: " << e.what() << "\n";
    return tandem::cli::kUsageExit;
  } catch (const std::exception& e) {
    std::cerr << "tandem_regress: " << e.what() << "\n";
    return 1;
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  char summary[160];
  std::snprintf(summary, sizeof summary, "regress: %zu log%s, %d metrics, %d outside tolerance (%.2f s)\n", logs.size(),
                logs.size() == 1 ? "" : "s", checked, failed, wall);
  std::cout << summary;
  if (update) {
    std::cout << "regress --update: " << changed << " expected values rewritten; review them with git diff logs/\n";
    return 0;
  }
  if (failed > 0) {
    std::string list;
    for (size_t k = 0; k < failures.size() && k < 8; ++k) list += (k ? ", " : "") + failures[k];
    if (failures.size() > 8) list += ", …";
    std::cerr << "tandem_regress: " << failed << " of " << checked << " metrics outside tolerance: " << list << "\n";
    return 1;
  }
  return 0;
}
