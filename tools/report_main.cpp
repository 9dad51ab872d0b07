// tandem_report: the experiments' analysis for any log (a live recording, a hardware log): what it
// holds, the error figures and plots when it has GROUND_TRUTH, switching events, interaction
// cycles and the agreement of the EKF with vision; report.md, metrics.json, CSVs, plots.
#include "experiments.hpp"

#include <tandem/cli.hpp>
#include <tandem/log_io.hpp>

#include <CLI/CLI.hpp>

#include <filesystem>
#include <iostream>

int main(int argc, char** argv) {
  CLI::App app{"Analyse a log: what it holds, errors against GROUND_TRUTH, switching, interaction; report.md"};
  std::string log, out;
  app.add_option("LOG", log, "lcm-logger file")->required()->check(CLI::ExistingFile);
  app.add_option("--out", out, "report folder (must not hold files yet; default: LOG's name + .report)");
  tandem::cli::parse(app, argc, argv);
  if (out.empty()) out = std::filesystem::path(log).replace_extension(".report").string();
  try {
    const tandem::ExperimentOutcome r = tandem::report_log(log, out);
    std::cout << r.report << " (" << r.plots.size() << " plots)\n";
    for (const auto& f : r.failed_targets) std::cout << "  - " << f << "\n";
  } catch (const tandem::NotALogError& e) {
    std::cerr << "tandem_report: " << e.what() << "\n";
    return tandem::cli::kUsageExit;
  } catch (const std::exception& e) {
    std::cerr << "tandem_report: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
