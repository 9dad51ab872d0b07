#pragma once
// Helpers for tests that run the simulated cell in simulated time and evaluate its log.
#include "evaluation.hpp"
#include "offline.hpp"

#include <tandem/cell_defaults.hpp>

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace tandem::test {

inline std::string source_dir() { return TANDEM_SOURCE_DIR; }
inline std::string sim_profile() { return source_dir() + "/deploy/profiles/sim.yaml"; }

// A fresh path under the build tree's test output folder.
inline std::string out_path(const std::string& name) {
  std::filesystem::path dir = std::filesystem::path(TANDEM_TEST_OUT);
  std::filesystem::create_directories(dir);
  return (dir / name).string();
}

inline std::string simulate(const std::string& name, const std::vector<std::string>& overrides, double seconds = 52,
                            const std::string& nodes = kBackupNodes) {
  SimOptions o;
  o.config = sim_profile();
  o.overrides = overrides;
  o.nodes = nodes;
  o.duration_s = seconds;
  o.out = out_path(name + ".lcm");
  run_simulation(o);
  return o.out;
}

// By value: callers may pass a temporary report.
inline ChannelMetrics metrics(const EvalReport& r, const std::string& ch) {
  const ChannelMetrics* m = r.find(ch);
  if (!m) throw std::runtime_error("no " + ch + " in report");
  return *m;
}

// An lcm-gen message's bytes, to corrupt a field before publishing or pushing them.
template <class T>
std::vector<uint8_t> encode_message(const T& m) {
  std::vector<uint8_t> b(static_cast<size_t>(m.getEncodedSize()));
  m.encode(b.data(), 0, static_cast<int>(b.size()));
  return b;
}
// Overwrites a big-endian 32-bit field (LCM's byte order) at a byte offset.
inline void put_be32(std::vector<uint8_t>& b, size_t at, uint32_t v) {
  for (int i = 0; i < 4; ++i) b[at + i] = static_cast<uint8_t>(v >> (24 - 8 * i));
}

}  // namespace tandem::test
