#pragma once
// One command-line behaviour for every tandem executable: --help prints the help on stdout and
// exits 0, --version prints the version, a usage error prints one line
// "NAME: reason (NAME --help)" on stderr and exits kUsageExit — never CLI11's own exit codes.
#include <CLI/CLI.hpp>

#include <cstdint>
#include <string>

namespace tandem::cli {

constexpr int kUsageExit = 2;  // usage and configuration errors (supervisord does not restart on 2)

// Parses argv as above (adds --version). Returns only when parsing succeeded. Also sets the
// process's memory policy (process_memory.hpp), as the first thing every executable does.
void parse(CLI::App& app, int argc, const char* const* argv);

// Number checks with plain messages ("'abc' is not a number", "must be > 0").
CLI::Validator positive_number();
CLI::Validator non_negative_number();
CLI::Validator integer_in(int64_t lo, int64_t hi);  // "must be from lo to hi"

}  // namespace tandem::cli
