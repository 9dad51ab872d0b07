// tandem_info: what a log holds (like `rosbag info`): duration, start and end, per channel the
// type, count, rate, gaps and size; whether the file is complete or damaged, and where.
#include "log_tools.hpp"

#include <tandem/cli.hpp>

#include <CLI/CLI.hpp>

#include <iostream>

int main(int argc, char** argv) {
  CLI::App app{
      "Summarise an lcm-logger log: duration, start/end, per channel type, count, rate, gaps and size, and where the "
      "file is damaged (byte offsets of the skipped regions)"};
  std::string log;
  double gap = 0;
  app.add_option("log", log, "lcm-logger file")->required()->check(CLI::ExistingFile);
  app.add_option("--gap", gap,
                 "an interval longer than this many seconds counts as a gap (default: 5x each channel's median "
                 "interval)")
      ->check(tandem::cli::positive_number());
  tandem::cli::parse(app, argc, argv);
  try {
    const tandem::LogInfo info = tandem::log_info(log, gap);
    if (info.events == 0) {
      std::cerr << "tandem_info: " << log << " holds no events (an empty file)\n";
      return 1;
    }
    std::cout << tandem::to_text(info);
  } catch (const tandem::NotALogError& e) {
    std::cerr << "tandem_info: " << e.what() << "\n";
    return tandem::cli::kUsageExit;
  } catch (const std::exception& e) {
    std::cerr << "tandem_info: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
