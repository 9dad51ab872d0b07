// tandem_export: one channel of a log as CSV with every field of its type (arrays expanded to
// columns; STATUS's counters as name=value pairs in one column).
#include "log_tools.hpp"

#include <tandem/cli.hpp>

#include <CLI/CLI.hpp>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>

int main(int argc, char** argv) {
  CLI::App app{
      "Export one channel of a log as CSV: log_timestamp (the logger's, us), then every field of the channel's type in "
      "its .lcm order; fixed arrays one column per element (state[0], covariance[15], corners[3][1]); variable arrays "
      "one column, elements separated by ';' (bytes as hex); STATUS's counters one column counter_names=counter_values "
      "of name=value pairs separated by ';'"};
  std::string log, channel, format = "csv", out;
  app.add_option("log", log, "lcm-logger file")->required()->check(CLI::ExistingFile);
  app.add_option("--channel", channel, "the channel to export, e.g. EKF_STATE")->required();
  app.add_option("--format", format, "output format")->check(CLI::IsMember({"csv"}))->capture_default_str();
  app.add_option("--out", out, "output file (default: stdout); never the input log");
  tandem::cli::parse(app, argc, argv);
  std::error_code ec;
  if (!out.empty() && std::filesystem::exists(out) && std::filesystem::equivalent(log, out, ec)) {
    std::cerr << "tandem_export: --out " << out << " is the input log: not overwritten\n";
    return 1;
  }
  // into F.partial, renamed when complete: a failed export leaves no CSV behind
  const std::string partial = out + ".partial";
  try {
    tandem::ExportSummary s;
    if (out.empty()) {
      s = tandem::export_csv(log, channel, std::cout);
    } else {
      std::ofstream f(partial, std::ios::binary | std::ios::trunc);
      if (!f) throw std::runtime_error("cannot write " + partial);
      s = tandem::export_csv(log, channel, f);
      f.close();
      if (!f) throw std::runtime_error("writing " + partial + " failed");
      std::filesystem::rename(partial, out);
    }
    if (s.read.damaged())
      std::cerr << "tandem_export: warning: " << log << " is damaged: " << s.read.bytes_skipped << " bytes skipped in "
                << s.read.damaged_regions << " places (tandem info " << log << ")\n";
    if (s.skipped > 0)
      std::cerr << "tandem_export: warning: " << s.skipped << " messages on " << channel << " are not " << s.type
                << " and were left out\n";
    if (!out.empty()) std::cerr << "tandem_export: " << s.rows << " " << s.type << " rows to " << out << "\n";
  } catch (const tandem::NotALogError& e) {
    if (!out.empty()) std::remove(partial.c_str());
    std::cerr << "tandem_export: " << e.what() << "\n";
    return tandem::cli::kUsageExit;
  } catch (const std::exception& e) {
    if (!out.empty()) std::remove(partial.c_str());
    std::cerr << "tandem_export: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
