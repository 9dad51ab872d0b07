// tandem_eval: accuracy of every estimate channel in a log against GROUND_TRUTH, and how
// ROBOT_POSITION switches between its sources.
#include "evaluation.hpp"

#include <tandem/cli.hpp>

#include <CLI/CLI.hpp>

#include <iostream>

int main(int argc, char** argv) {
  CLI::App app{"Evaluate estimate channels of a log against GROUND_TRUTH"};
  std::string log;
  bool json = false;
  tandem::EvalWindow w;
  double from = -1, to = -1;
  app.add_option("log", log, "lcm-logger file")->required()->check(CLI::ExistingFile);
  app.add_flag("--json", json, "print JSON instead of a table");
  app.add_option("--from", from, "start of the window, s after the first GROUND_TRUTH");
  app.add_option("--to", to, "end of the window, s after the first GROUND_TRUTH");
  app.add_option("--csv", w.csv_dir,
                 "also write one CSV per channel into this folder (with ROBOT_POSITION: its source column, and "
                 "NAIVE_SWITCH.csv)")
      ->check(CLI::ExistingDirectory);
  tandem::cli::parse(app, argc, argv);
  if (from >= 0 && to >= 0 && from >= to) {
    std::cerr << "tandem_eval: --from " << from << " is not before --to " << to << " (tandem_eval --help)\n";
    return tandem::cli::kUsageExit;
  }
  if (from >= 0) w.from_s = from;
  if (to >= 0) w.to_s = to;
  try {
    tandem::EvalReport r = tandem::evaluate_log(log, w);
    if (r.read.damaged())
      std::cerr << "tandem_eval: warning: " << log << " is damaged: " << r.read.bytes_skipped << " bytes skipped in "
                << r.read.damaged_regions << " places, " << r.read.repaired_headers << " event headers repaired\n";
    int64_t estimates = 0;
    for (const auto& c : r.channels) estimates += c.count;
    if (r.channels.empty() || (r.has_ground_truth && (r.ground_truth_count == 0 || estimates == 0))) {
      // an empty result must not read as a perfect score
      std::cerr << "tandem_eval: nothing to evaluate in " << log << (from >= 0 || to >= 0 ? " within the window" : "")
                << " (" << r.ground_truth_count << " GROUND_TRUTH samples, " << estimates << " estimates)\n";
      return 1;
    }
    std::cout << (json ? tandem::to_json(r) : tandem::to_table(r));
  } catch (const std::exception& e) {
    std::cerr << "eval failed: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
