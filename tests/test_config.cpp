// Strict config: unknown, missing, mistyped and out-of-range keys are errors naming the key.
#include "node_registry.hpp"
#include "offline.hpp"
#include "test_support.hpp"

#include <tandem/config.hpp>

#include <catch2/catch.hpp>

#include <algorithm>
#include <fstream>
#include <functional>
#include <map>
#include <set>
#include <sstream>

using namespace tandem;
using namespace tandem::test;
using Catch::Matchers::Contains;

TEST_CASE("config: a complete section reads and finishes") {
  Config c = Config::load_string("ekf: {rate: 200, name: x, on: true, v: [1, 2, 3]}", "p.yaml");
  Config s = c.section("ekf");
  CHECK(s.number("rate", 1, 1000, {"Hz", "rate"}) == 200);
  CHECK(s.string("name", "name") == "x");
  CHECK(s.boolean("on", "on"));
  CHECK(s.numbers("v", 3, 0, 10, {"m", "v"}) == std::vector<double>{1, 2, 3});
  CHECK_NOTHROW(s.finish());
}

TEST_CASE("config: errors name file, key and reason") {
  Config c = Config::load_string("ekf: {rate: 200, rat: 3, q: abc, big: 5000, v: [1, 2]}", "p.yaml");
  Config s = c.section("ekf");
  const KeyDoc d{"1", "a key"};
  CHECK_THROWS_WITH(s.number("missing", 0, 1, d), Contains("p.yaml") && Contains("ekf.missing") && Contains("missing"));
  CHECK_THROWS_WITH(s.number("q", 0, 1, d), Contains("ekf.q") && Contains("must be a number"));
  CHECK_THROWS_WITH(s.number("big", 0, 1000, d), Contains("ekf.big") && Contains("out of range"));
  // a default does not relax a key that is present
  CHECK_THROWS_WITH(s.number("big", 0, 1000, d, 3), Contains("ekf.big") && Contains("out of range"));
  CHECK_THROWS_WITH(s.number("q", 0, 1, d, 0.5), Contains("ekf.q") && Contains("must be a number"));
  CHECK_THROWS_WITH(s.numbers("v", 3, 0, 10, d), Contains("ekf.v") && Contains("must have 3"));
  CHECK_THROWS_WITH(s.choice("q", {"a", "b"}, "q"), Contains("not one of"));
  s.number("rate", 0, 1000, d);
  CHECK_THROWS_WITH(s.finish(), Contains("ekf.rat") && Contains("unknown key"));
  CHECK_THROWS_AS(Config::load_string("ekf: [", "p.yaml"), ConfigError);
  CHECK_THROWS_WITH(Config::load_file("/nonexistent.yaml"), Contains("cannot open"));
}

TEST_CASE("config: a quoted number is a string, not a number") {
  Config c = Config::load_string("a: {x: \"0.5\"}");
  CHECK_THROWS_WITH(c.section("a").number("x", 0, 1, {"1", "x"}), Contains("must be a number"));
  CHECK_THROWS_WITH(c.section("a").number("x", 0, 1, {"1", "x"}, 0.5), Contains("must be a number"));
}

TEST_CASE("config: a key that appears twice is refused with its path (yaml-cpp would take the first)") {
  CHECK_THROWS_WITH(Config::load_string("ekf:\n  r_sigma: 50\n  q: 1\n  r_sigma: 0.007\n", "p.yaml"),
                    Contains("p.yaml") && Contains("ekf.r_sigma") && Contains("appears twice"));
  CHECK_THROWS_WITH(Config::load_string("camera:\n  occlusions:\n    - {start_s: 1, start_s: 2}\n", "p.yaml"),
                    Contains("camera.occlusions[0].start_s"));
  CHECK_THROWS_WITH(Config::load_string("a: {x: 1}\na: {x: 2}\n", "p.yaml"), Contains("key 'a': appears twice"));
  CHECK_NOTHROW(Config::load_string("a: {x: 1}\nb: {x: 2}\n", "p.yaml"));
}

TEST_CASE("config: quoted integers and flags are strings too, like quoted numbers") {
  Config c = Config::load_string("a: {n: \"400\", b: \"true\", v: [1, \"2\"], m: 400}");
  Config s = c.section("a");
  CHECK_THROWS_WITH(s.integer("n", 0, 1000, {"1", "n"}, 5), Contains("a.n") && Contains("must be an integer"));
  CHECK_THROWS_WITH(s.boolean("b", "b", false), Contains("a.b"));
  CHECK_THROWS_WITH(s.numbers("v", 2, 0, 10, {"1", "v"}), Contains("a.v") && Contains("element 1"));
  CHECK(s.integer("m", 0, 1000, {"1", "m"}) == 400);
}

TEST_CASE("config: an unknown top-level section is refused, and every service has its section in the list") {
  Config c = Config::load_string("bus: {lcm_url: \"udpm://239.255.76.67:7667?ttl=0\"}\nekff: {r_sigma: 1}\n", "p.yaml");
  CHECK_THROWS_WITH(c.refuse_unknown(profile_sections()),
                    Contains("p.yaml") && Contains("ekff") && Contains("unknown section"));
  // a list as a key (found by fuzzing: it threw yaml-cpp's own exception, past every handler)
  Config odd = Config::load_string("? [a, b]\n: 1\n", "p.yaml");
  CHECK_THROWS_AS(odd.refuse_unknown(profile_sections()), ConfigError);
  for (const auto& spec : all_node_specs()) {
    INFO(spec.name);
    CHECK(std::find(profile_sections().begin(), profile_sections().end(), spec.name) != profile_sections().end());
  }
  // and the services refuse it on start-up (through the same loader as replay and sim)
  ReplayOptions o;
  o.in = source_dir() + "/logs/dynamic_live.lcm";
  o.out = test::out_path("unknown_section.lcm");
  o.config = test::out_path("typo_section.yaml");
  {
    std::ifstream in(sim_profile());
    std::ofstream out(o.config);
    out << in.rdbuf() << "\nekff:\n  r_sigma: 1\n";
  }
  CHECK_THROWS_WITH(replay_log(o), Contains("ekff") && Contains("unknown section"));
}

TEST_CASE("config: cross-key and geometry checks name the key and the reason") {
  auto make = [](const std::string& node, const std::vector<std::string>& sets) {
    Config profile = Config::load_file(sim_profile(), sets);
    Config section = profile.section(node);
    node_spec(node).make(section, profile);
  };
  CHECK_NOTHROW(make("ekf", {}));
  CHECK_NOTHROW(make("ultrasonic", {}));
  CHECK_THROWS_WITH(make("ekf", {"ekf.r_sigma_min=0.01"}),
                    Contains("ekf.r_sigma_min") && Contains("must not exceed r_sigma"));
  CHECK_THROWS_WITH(make("ekf", {"ekf.max_imu_gap_s=0.001"}),
                    Contains("ekf.max_imu_gap_s") && Contains("out of range"));
  CHECK_THROWS_WITH(
      make("ultrasonic", {"ultrasonic.beacons=[0.8, -0.8, 0.35, 0.8, -0.8, 0.35, 0.8, -0.8, 0.35, 0.8, -0.8, 0.35]"}),
      Contains("ultrasonic.beacons") && Contains("degenerate geometry"));
  CHECK_THROWS_WITH(make("ultrasonic", {"ultrasonic.beacons=[0, 0, 0.35, 0.5, 0, 0.35, 1.0, 0, 0.35, 1.6, 0, 0.35]"}),
                    Contains("ultrasonic.beacons") && Contains("degenerate geometry"));
  CHECK_THROWS_WITH(make("ultrasonic", {"ultrasonic.latency_min_s=0.3", "ultrasonic.latency_max_s=0.1"}),
                    Contains("ultrasonic.latency_max_s"));
}

TEST_CASE("config: the Marvelmind source's keys: device, baud, the IMU's scale, and no keys of the other source") {
  auto make = [](const std::string& ultrasonic) {
    Config profile = Config::load_string("ultrasonic:\n" + ultrasonic, "hw.yaml");
    Config section = profile.section("ultrasonic");
    node_spec("ultrasonic").make(section, profile);
    section.finish();
  };
  const std::string ok = "  source: marvelmind\n  marvelmind:\n    device: /dev/ttyACM0\n";
  CHECK_NOTHROW(make(ok));
  CHECK_NOTHROW(make(ok + "    baud: 500000\n    publish_imu: true\n"
                          "    imu: {accel_per_count: 0.0006, gyro_per_count: 0.00015, tick_s: 0.001}\n"));
  CHECK_THROWS_WITH(make("  source: marvelmind\n"), Contains("'ultrasonic.marvelmind.device'") && Contains("missing"));
  CHECK_THROWS_WITH(make(ok + "    baud: 12345\n"),
                    Contains("hw.yaml") && Contains("ultrasonic.marvelmind.baud") && Contains("termios"));
  CHECK_THROWS_WITH(make(ok + "    publish_imu: true\n"),
                    Contains("ultrasonic.marvelmind.imu.accel_per_count") && Contains("missing"));
  CHECK_THROWS_WITH(make(ok + "    imu: {tick_s: 0.001}\n"),
                    Contains("ultrasonic.marvelmind.imu") && Contains("unknown"));
  CHECK_THROWS_WITH(make(ok + "  rate_hz: 8\n"), Contains("ultrasonic.rate_hz") && Contains("is for source: sim"));
  CHECK_THROWS_WITH(make("  source: serial\n"), Contains("ultrasonic.source") && Contains("marvelmind"));
  CHECK_THROWS_WITH(make("  source: sim\n  beacons: [0, 0, 0.35, 1.6, 0, 0.35, 1.6, -1.6, 0.35, 0, -1.6, 0.35]\n"
                         "  mobile_offset: [0, 0, 0.2]\n  marvelmind: {device: /dev/ttyACM0}\n"),
                    Contains("ultrasonic.marvelmind") && Contains("is for source: marvelmind"));
}

TEST_CASE("config: an omitted key with a default takes it, one without a default is refused by name") {
  Config c = Config::load_string("ekf: {present: 2}", "p.yaml");
  Config s = c.section("ekf");
  CHECK(s.number("present", 0, 10, {"m", "given"}, 7) == 2);
  CHECK(s.number("rate", 0, 1000, {"Hz", "a rate"}, 200) == 200);
  CHECK(s.integer("count", 0, 10, {"1", "a count"}, 4) == 4);
  CHECK(s.boolean("flag", "a flag", true));
  CHECK(s.string("file", "a file", std::string("x.yaml")) == "x.yaml");
  CHECK(s.choice("kind", {"a", "b"}, "a kind", std::string("b")) == "b");
  CHECK(s.numbers("v", 2, -1, 1, {"m", "a pair"}, std::vector<double>{0.5, -0.5}) == std::vector<double>{0.5, -0.5});
  CHECK(s.sections("events", "a list").empty());
  CHECK_NOTHROW(s.finish());
  CHECK_THROWS_WITH(s.number("r_sigma", 0, 1, {"m", "no default"}),
                    Contains("p.yaml") && Contains("'ekf.r_sigma'") && Contains("missing"));
  CHECK_THROWS_WITH(s.choice("source", {"sim"}, "no default"), Contains("'ekf.source'") && Contains("missing"));
  // an omitted section is empty: its keys take their defaults, a required one is named in full
  Config g = s.section("gate", "a section");
  CHECK(g.number("rho", 0, 10, {"1", "rho"}, 1.5) == 1.5);
  CHECK_THROWS_WITH(g.number("kind", 0, 1, {"1", "required"}), Contains("'ekf.gate.kind'") && Contains("missing"));
  // the effective configuration holds the given and the defaulted values
  const YAML::Node e = c.effective();
  CHECK(e["ekf"]["present"].as<double>() == 2);
  CHECK(e["ekf"]["rate"].as<double>() == 200);
  CHECK(e["ekf"]["kind"].as<std::string>() == "b");
  CHECK(e["ekf"]["gate"]["rho"].as<double>() == 1.5);
}

TEST_CASE("config: a service section with its defaulted keys omitted loads and fills the defaults in") {
  const Config full = check_profile(sim_profile(), {});
  // ekf with only one key: every other key of the section has a default
  const std::string path = test::out_path("ekf_defaults.yaml");
  {
    std::ifstream in(sim_profile());
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const size_t a = text.find("\nekf:\n"), b = text.find("\ncamera:\n");
    REQUIRE(a != std::string::npos);
    REQUIRE(b != std::string::npos);
    std::ofstream(path) << text.substr(0, a) << "\nekf:\n  r_sigma: 0.008\n" << text.substr(b);
  }
  const Config c = check_profile(path, {});
  const YAML::Node e = c.effective()["ekf"];
  CHECK(e["r_sigma"].as<double>() == 0.008);
  CHECK(e["gate"]["chi2_threshold"].as<double>() == 18.42);
  CHECK(e["calibration"]["samples"].as<int>() == 400);
  // the defaults are what the sim profile spells out
  CHECK(e["gate"]["kind"].as<std::string>() == full.effective()["ekf"]["gate"]["kind"].as<std::string>());
  // --set reaches an omitted key; a key no service reads is still refused
  CHECK(check_profile(path, {"ekf.gate.rho=2.5"}).effective()["ekf"]["gate"]["rho"].as<double>() == 2.5);
  CHECK_THROWS_WITH(check_profile(path, {"ekf.gate.rhoo=2.5"}), Contains("ekf.gate.rhoo") && Contains("unknown key"));
  CHECK_THROWS_WITH(check_profile(path, {"ekf.gate.rho=\"2.5\""}), Contains("ekf.gate.rho") && Contains("number"));
  CHECK_THROWS_WITH(check_profile(path, {"ekf.gate.rho=500"}), Contains("ekf.gate.rho") && Contains("out of range"));
  // a key without a default (the beacons' geometry) may not be left out
  const std::string no_beacons = test::out_path("no_beacons.yaml");
  {
    std::ifstream in(sim_profile());
    std::ofstream out(no_beacons);
    for (std::string line; std::getline(in, line);)
      if (line.rfind("  beacons:", 0) != 0) out << line << "\n";
  }
  CHECK_THROWS_WITH(check_profile(no_beacons, {}),
                    Contains("no_beacons.yaml") && Contains("'ultrasonic.beacons'") && Contains("missing"));
}

namespace {
// every key path of a YAML tree, list items as "[]"
void key_paths(const YAML::Node& n, const std::string& path, std::set<std::string>& out) {
  if (n.IsMap()) {
    for (const auto& kv : n) {
      const std::string p = path.empty() ? kv.first.Scalar() : path + "." + kv.first.Scalar();
      out.insert(p);
      key_paths(kv.second, p, out);
    }
  } else if (n.IsSequence()) {
    for (const auto& item : n) key_paths(item, path + "[]", out);
  }
}
std::vector<std::string> profiles() {
  std::vector<std::string> out;
  for (const auto& f : std::filesystem::directory_iterator(source_dir() + "/deploy/profiles"))
    if (f.path().extension() == ".yaml") out.push_back(f.path().string());
  std::sort(out.begin(), out.end());
  return out;
}
}  // namespace

TEST_CASE("config describe: every key of every profile is in the reference, each with a meaning and a unit") {
  const std::vector<KeyInfo> rows = profile_schema();
  std::map<std::string, KeyInfo> by_path;
  for (const auto& r : rows) by_path[r.path] = r;
  CHECK(schema_problems(rows).empty());
  for (const auto& p : schema_problems(rows)) INFO(p);
  REQUIRE_FALSE(profiles().empty());
  for (const auto& file : profiles()) {
    INFO(file);
    CHECK_NOTHROW(check_profile(file, {}));
    std::set<std::string> keys;
    key_paths(YAML::LoadFile(file), "", keys);
    CHECK(keys.size() > 50);
    for (const auto& k : keys) {
      INFO(k);
      CHECK(by_path.count(k) == 1);
    }
    // and `show` prints them all, each with its value
    std::set<std::string> shown;
    key_paths(check_profile(file, {}).effective(), "", shown);
    for (const auto& k : keys) {
      INFO(k);
      CHECK(shown.count(k) == 1);
    }
  }
  // the markdown has a row per key
  const std::string md = config_reference();
  for (const auto& r : rows) {
    if (r.path.find('.') == std::string::npos) continue;  // a top-level section is a heading
    INFO(r.path);
    CHECK(md.find("| `" + r.path.substr(r.path.find('.') + 1) + "` |") != std::string::npos);
  }
  // a default lies within the key's range (the loader refuses to record one that does not)
  CHECK(by_path.at("ekf.gate.chi2_threshold").default_value == "18.42");
  CHECK(by_path.at("ekf.gate.chi2_threshold").range == "[0.1, 1000]");
  CHECK(by_path.at("ultrasonic.beacons").default_value.empty());  // geometry is never guessed
  CHECK(by_path.count("camera.occlusions[].start_s") == 1);       // keys of list items too
}

TEST_CASE("config describe: a key without a meaning or a unit is a problem, a default out of range is a bug") {
  Config d = Config::describe();
  Config s = d.section("ekf");
  s.number("documented", 0, 1, {"m", "a documented key"}, 0.5);
  s.number("no_unit", 0, 1, "a meaning but no unit", 0.5);
  s.integer("no_meaning", 0, 1, {"1", ""}, 0);
  s.boolean("flag", "a flag needs no unit", true);
  const auto problems = schema_problems(d.schema());
  REQUIRE(problems.size() == 2);
  CHECK(problems[0] == "ekf.no_unit: no unit");
  CHECK(problems[1] == "ekf.no_meaning: no meaning");
  CHECK_THROWS_WITH(s.number("bad_default", 0, 1, {"m", "x"}, 2), Contains("ekf.bad_default") && Contains("default"));
  // describe() reads a key without a default as a placeholder inside its range, and skips cross-key checks
  CHECK(s.number("required", 1, 5, {"m", "x"}) == 1);
  CHECK_NOTHROW(s.check(false, "required", "a cross-key check"));
  CHECK(s.sections("events", "a list").size() == 1);
}

TEST_CASE("config: the copies of the defaults outside C++ agree with cell_defaults.hpp") {
  auto split = [](const std::string& list) {
    std::set<std::string> out;
    std::stringstream in(list);
    for (std::string item; std::getline(in, item, ',');) out.insert(item);
    return out;
  };
  // the sim profile's bus is the default one
  CHECK(Config::load_file(sim_profile()).section("bus").string("lcm_url", "bus") == kDefaultBusUrl);
  // supervisord's group: the cell's services and the recorder
  std::ifstream conf(source_dir() + "/deploy/supervisord.conf");
  std::string programs;
  for (std::string line; std::getline(conf, line);)
    if (line.rfind("programs=", 0) == 0) programs = line.substr(9);
  std::set<std::string> cell = split(kCellNodes);
  cell.insert("logger");
  CHECK(split(programs) == cell);
  // every service the registry knows is in the cell, in the cell's order
  std::string registered;
  for (const auto& spec : all_node_specs()) registered += (registered.empty() ? "" : ",") + spec.name;
  CHECK(registered == kCellNodes);
  for (const std::string& n : split(kBackupNodes)) CHECK(split(kCellNodes).count(n) == 1);
}
