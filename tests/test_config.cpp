// Strict config: unknown, missing, mistyped and out-of-range keys are errors naming the key.
#include <tandem/config.hpp>

#include <catch2/catch.hpp>

using namespace tandem;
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
