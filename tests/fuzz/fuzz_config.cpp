// libFuzzer target: the strict YAML profile loader. Any text must either load or be refused with
// a ConfigError; the accessors must refuse wrong types the same way.
#include <tandem/config.hpp>

#include <cstddef>
#include <cstdint>
#include <string>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    tandem::Config c = tandem::Config::load_string(text, "fuzz.yaml");
    c.refuse_unknown(tandem::profile_sections());
    for (const char* section : {"bus", "ekf", "imu"}) {
      if (!c.has(section)) continue;
      tandem::Config s = c.section(section);
      for (const char* key : {"lcm_url", "r_sigma", "rate_hz", "samples", "beacons", "estimate"}) {
        if (!s.has(key)) continue;
        try {
          s.number(key, -1e9, 1e9, {"1", "fuzz"});
        } catch (const tandem::ConfigError&) {}
        try {
          s.integer(key, -1000000, 1000000, {"1", "fuzz"}, 0);
        } catch (const tandem::ConfigError&) {}
        try {
          s.boolean(key, "fuzz");
        } catch (const tandem::ConfigError&) {}
        try {
          s.string(key, "fuzz");
        } catch (const tandem::ConfigError&) {}
        try {
          s.numbers(key, 0, -1e9, 1e9, {"1", "fuzz"});
        } catch (const tandem::ConfigError&) {}
      }
      try {
        s.finish();
      } catch (const tandem::ConfigError&) {}
    }
    // overrides take the same path as --set
    try {
      tandem::Config::load_string(text, "fuzz.yaml");
    } catch (const tandem::ConfigError&) {}
  } catch (const tandem::ConfigError&) {}
  return 0;
}
