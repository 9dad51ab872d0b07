// Strict config: unknown, missing, mistyped and out-of-range keys are errors naming the key.
#include "node_registry.hpp"
#include "offline.hpp"
#include "test_support.hpp"

#include <tandem/config.hpp>

#include <catch2/catch.hpp>

#include <algorithm>
#include <fstream>

using namespace tandem;
using namespace tandem::test;
using Catch::Matchers::Contains;

TEST_CASE("config: a complete section reads and finishes") {
  Config c = Config::load_string("ekf: {rate: 200, name: x, on: true, v: [1, 2, 3]}", "p.yaml");
  Config s = c.section("ekf");
  CHECK(s.number("rate", 1, 1000) == 200);
  CHECK(s.string("name") == "x");
  CHECK(s.boolean("on"));
  CHECK(s.numbers("v", 3, 0, 10) == std::vector<double>{1, 2, 3});
  CHECK_NOTHROW(s.finish());
}

TEST_CASE("config: errors name file, key and reason") {
  Config c = Config::load_string("ekf: {rate: 200, rat: 3, q: abc, big: 5000, v: [1, 2]}", "p.yaml");
  Config s = c.section("ekf");
  CHECK_THROWS_WITH(s.number("missing", 0, 1), Contains("p.yaml") && Contains("ekf.missing") && Contains("missing"));
  CHECK_THROWS_WITH(s.number("q", 0, 1), Contains("ekf.q") && Contains("must be a number"));
  CHECK_THROWS_WITH(s.number("big", 0, 1000), Contains("ekf.big") && Contains("out of range"));
  CHECK_THROWS_WITH(s.numbers("v", 3, 0, 10), Contains("ekf.v") && Contains("must have 3"));
  CHECK_THROWS_WITH(s.choice("q", {"a", "b"}), Contains("not one of"));
  s.number("rate", 0, 1000);
  CHECK_THROWS_WITH(s.finish(), Contains("ekf.rat") && Contains("unknown key"));
  CHECK_THROWS_AS(Config::load_string("ekf: [", "p.yaml"), ConfigError);
  CHECK_THROWS_WITH(Config::load_file("/nonexistent.yaml"), Contains("cannot open"));
}

TEST_CASE("config: a quoted number is a string, not a number") {
  Config c = Config::load_string("a: {x: \"0.5\"}");
  CHECK_THROWS_WITH(c.section("a").number("x", 0, 1), Contains("must be a number"));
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
  CHECK_THROWS_WITH(s.integer("n", 0, 1000), Contains("a.n") && Contains("must be an integer"));
  CHECK_THROWS_WITH(s.boolean("b"), Contains("a.b"));
  CHECK_THROWS_WITH(s.numbers("v", 2, 0, 10), Contains("a.v") && Contains("element 1"));
  CHECK(s.integer("m", 0, 1000) == 400);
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
