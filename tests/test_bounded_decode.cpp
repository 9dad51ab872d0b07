// Bounded decoding: length fields that would overflow LCM 1.3.1's array decoders (a read past
// the buffer) or make lcm-gen allocate gigabytes are refused before decode; nodes count them.
#include "test_support.hpp"

#include <tandem/bounded_decode.hpp>
#include <tandem/channels.hpp>
#include <tandem/loop_host.hpp>
#include <tandem/rng.hpp>

#include "node_registry.hpp"

#include <tandem/interaction_t.hpp>
#include <tandem/pose_t.hpp>

#include <catch2/catch.hpp>

#include <chrono>

using namespace tandem;
using tandem::test::encode_message;
using tandem::test::put_be32;

namespace {
arm_state_t six_joints() {
  arm_state_t a{};
  a.utime = 123;
  a.num_joints = 6;
  a.joint_position.assign(6, 0.5);
  a.joint_velocity.assign(6, 0.1);
  a.ee_orientation[0] = 1;
  return a;
}
status_t a_status() {
  status_t s{};
  s.utime = 5;
  s.service = "ekf";
  s.message = "running";
  s.num_counters = 2;
  s.counter_names = {"a", "bb"};
  s.counter_values = {1, 2};
  return s;
}
}  // namespace

TEST_CASE("bounded decode: real messages of every variable-length type decode") {
  arm_state_t a;
  auto b = encode_message(six_joints());
  CHECK(decode_bounded(a, b.data(), b.size()));
  CHECK(a.num_joints == 6);
  arm_command_t c{};
  c.num_joints = 6;
  c.joint_position.assign(6, 1.0);
  b = encode_message(c);
  arm_command_t c2;
  CHECK(decode_bounded(c2, b.data(), b.size()));
  image_t img{};
  img.width = 4;
  img.height = 2;
  img.size = 8;
  img.data.assign(8, 7);
  b = encode_message(img);
  image_t img2;
  CHECK(decode_bounded(img2, b.data(), b.size()));
  b = encode_message(a_status());
  status_t s;
  CHECK(decode_bounded(s, b.data(), b.size()));
  CHECK(s.counter_names[1] == "bb");
}

TEST_CASE(
    "bounded decode: the 76-byte ARM_STATE with num_joints = 2^28, a 2^31-1 image and 2^26 counters are refused at "
    "once") {
  arm_state_t none{};
  none.num_joints = 0;
  auto b = encode_message(none);
  REQUIRE(b.size() == 76);
  put_be32(b, 16, 1u << 28);
  arm_state_t a;
  const auto t0 = std::chrono::steady_clock::now();
  CHECK(!decode_bounded(a, b.data(), b.size()));
  put_be32(b, 16, 17);  // more joints than any arm has, and more than the bytes hold
  CHECK(!decode_bounded(a, b.data(), b.size()));
  put_be32(b, 16, 0xFFFFFFFFu);  // negative
  CHECK(!decode_bounded(a, b.data(), b.size()));

  image_t img{};
  auto bi = encode_message(img);
  put_be32(bi, 32, 0x7FFFFFFFu);
  image_t img2;
  CHECK(!decode_bounded(img2, bi.data(), bi.size()));

  auto bs = encode_message(a_status());
  // num_counters sits after fingerprint, utime, "ekf", state, "running" and three int64
  const size_t at = 8 + 8 + (4 + 4) + 1 + (4 + 8) + 24;
  put_be32(bs, at, 1u << 26);
  status_t s;
  CHECK(!decode_bounded(s, bs.data(), bs.size()));
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  CHECK(ms < 50);  // no allocation behind any of them
}

TEST_CASE("bounded decode: every truncation and 20 000 random corruptions of the length-carrying types never crash") {
  Rng rng(17);
  const std::vector<std::vector<uint8_t>> good = {encode_message(six_joints()), encode_message(a_status())};
  int refused = 0, decoded = 0;
  for (const auto& g : good) {
    for (size_t n = 0; n < g.size(); ++n) {
      arm_state_t a;
      status_t s;
      CHECK(!decode_bounded(a, g.data(), n));
      CHECK(!decode_bounded(s, g.data(), n));
    }
    for (int k = 0; k < 10000; ++k) {
      std::vector<uint8_t> b = g;
      const int flips = 1 + static_cast<int>(rng.uniform(0, 4));
      for (int f = 0; f < flips; ++f)
        b[static_cast<size_t>(rng.uniform(0, static_cast<double>(b.size())))] =
            static_cast<uint8_t>(rng.uniform(0, 256));
      arm_state_t a;
      status_t s;
      const bool ok = decode_bounded(a, b.data(), b.size()) || decode_bounded(s, b.data(), b.size());
      ok ? ++decoded : ++refused;
    }
  }
  INFO("decoded " << decoded << ", refused " << refused);
  CHECK(refused > 0);
}

TEST_CASE("bounded decode: a fixed-size type's fingerprint and length tell what decoding would (decodes_whole)") {
  pose_t p{};
  p.utime = 42;
  p.position[0] = 0.5;
  p.orientation[0] = 1;
  const std::vector<uint8_t> good = encode_message(p);
  auto agree = [](const std::vector<uint8_t>& b, size_t n) {
    pose_t m;
    const bool decodes = decode_bounded(m, b.data(), n);
    CHECK(decodes_whole<pose_t>(b.data(), n) == decodes);
    return decodes;
  };
  CHECK(agree(good, good.size()));
  for (size_t n = 0; n < good.size(); ++n) CHECK_FALSE(agree(good, n));  // every truncation
  std::vector<uint8_t> longer = good;
  longer.push_back(0);
  CHECK_FALSE(agree(longer, longer.size()));
  Rng rng(5);
  int decoded = 0;
  for (int k = 0; k < 2000; ++k) {  // damage anywhere: in the fingerprint it is refused, elsewhere not
    std::vector<uint8_t> b = good;
    b[static_cast<size_t>(rng.uniform(0, static_cast<double>(b.size())))] ^=
        static_cast<uint8_t>(1 + rng.uniform(0, 255));
    decoded += agree(b, b.size());
  }
  CHECK(decoded > 0);
  CHECK(decoded < 2000);
}

TEST_CASE("bounded decode in the nodes: vision, camera and arm_control count the 76-byte ARM_STATE and live on") {
  LoopHost host;
  Config profile = Config::load_file(test::sim_profile());
  for (const char* n : {"vision", "camera", "arm_control"}) {
    Config section = profile.section(n);
    host.add_node(n, node_spec(n).make(section, profile));
  }
  host.start(1000000);
  arm_state_t none{};
  none.utime = 1100000;
  auto b = encode_message(none);
  put_be32(b, 16, 1u << 28);
  host.push(channel::kArmState, b, 1100000);
  host.run_until(2500000);
  for (const char* n : {"vision", "camera", "arm_control"}) {
    INFO(n);
    REQUIRE(host.status_of(n));
    CHECK(host.status_of(n)->dropped_bad_input() == 1);
  }
}

TEST_CASE(
    "bounded decode: a string length of INT_MIN (INTERACTION reason, STATUS counter name) is refused, found by "
    "fuzzing") {
  interaction_t in{};
  in.utime = 1;
  in.reason = "approach";
  std::vector<uint8_t> b = encode_message(in);
  const size_t at = 8 + 8 + 1 + 8;  // fingerprint, utime, mode, relative_distance: the reason's length
  put_be32(b, at, 0x80000000u);
  interaction_t out{};
  CHECK_FALSE(decode_bounded(out, b.data(), b.size()));

  status_t st{};
  st.service = "ekf";
  st.message = "ok";
  st.num_counters = 1;
  st.counter_names = {"fixes"};
  st.counter_values = {3};
  std::vector<uint8_t> s = encode_message(st);
  const size_t name = s.size() - 8 - (4 + 6);  // before the value: the name's length field
  put_be32(s, name, 0x80000000u);
  status_t back{};
  CHECK_FALSE(decode_bounded(back, s.data(), s.size()));
}
