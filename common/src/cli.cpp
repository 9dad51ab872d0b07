#include <tandem/cli.hpp>
#include <tandem/process_memory.hpp>

#include "tandem_version.hpp"

#include <cmath>
#include <cstdlib>
#include <iostream>

#ifndef TANDEM_VERSION
#define TANDEM_VERSION "unknown"
#endif

namespace tandem::cli {
namespace {

bool parse_number(const std::string& s, double& v) {
  try {
    size_t used = 0;
    v = std::stod(s, &used);
    return used == s.size() && std::isfinite(v);
  } catch (const std::exception&) {
    return false;
  }
}

CLI::Validator number_check(bool strictly_positive) {
  return CLI::Validator(
      [strictly_positive](std::string& s) -> std::string {
        double v = 0;
        if (!parse_number(s, v)) return "'" + s + "' is not a number";
        if (strictly_positive ? !(v > 0) : !(v >= 0)) return strictly_positive ? "must be > 0" : "must be >= 0";
        return "";
      },
      strictly_positive ? "NUMBER > 0" : "NUMBER >= 0");
}

}  // namespace

CLI::Validator positive_number() { return number_check(true); }
CLI::Validator integer_in(int64_t lo, int64_t hi) {
  return CLI::Validator(
      [lo, hi](std::string& s) -> std::string {
        try {
          size_t used = 0;
          const long long v = std::stoll(s, &used);
          if (used != s.size()) return "'" + s + "' is not an integer";
          if (v < lo || v > hi) return "must be from " + std::to_string(lo) + " to " + std::to_string(hi);
          return "";
        } catch (const std::exception&) {
          return "'" + s + "' is not an integer";
        }
      },
      "INTEGER " + std::to_string(lo) + ".." + std::to_string(hi));
}
CLI::Validator non_negative_number() { return number_check(false); }

void parse(CLI::App& app, int argc, const char* const* argv) {
  keep_freed_memory();  // every tandem executable comes through here before its work
  if (!app.get_option_no_throw("--version")) app.set_version_flag("--version", std::string("tandem ") + TANDEM_VERSION);
  const std::string name = argc > 0 ? CLI::detail::split(argv[0], '/').back() : app.get_name();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) {  // --help, --version
      app.exit(e);
      std::exit(0);
    }
    std::cerr << name << ": " << e.what() << " (" << name << " --help)\n";
    std::exit(kUsageExit);
  }
}

}  // namespace tandem::cli
