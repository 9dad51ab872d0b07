// The RTDE protocol core and client state machine (services/arm/ur_rtde_*), byte for byte
// against the examples of ../shared/reference/ur-rtde.md §6.
#include "arm/ur_rtde_client.hpp"
#include "arm/ur_rtde_protocol.hpp"

#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>
#include <string>
#include <vector>

using namespace tandem;
using namespace tandem::arm::rtde;
using Bytes = std::vector<uint8_t>;

namespace {

Bytes hex(const std::string& s) {
  Bytes b;
  for (size_t i = 0; i < s.size();) {
    if (s[i] == ' ') {
      ++i;
      continue;
    }
    b.push_back(static_cast<uint8_t>(std::stoi(s.substr(i, 2), nullptr, 16)));
    i += 2;
  }
  return b;
}
Bytes text(const std::string& s) { return Bytes(s.begin(), s.end()); }
Bytes cat(Bytes a, const Bytes& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}
std::vector<Packet> frame_all(const Bytes& b) {
  Framer f;
  std::vector<Packet> out;
  f.feed(b.data(), b.size(), out);
  return out;
}
Packet one(const Bytes& b) {
  auto p = frame_all(b);
  REQUIRE(p.size() == 1);
  return p[0];
}

}  // namespace

TEST_CASE("unit: RTDE requests are the reference's bytes") {
  CHECK(request_protocol_version(2) == hex("00 05 56 00 02"));
  CHECK(request_urcontrol_version() == hex("00 03 76"));
  CHECK(request_start() == hex("00 03 53"));
  CHECK(request_pause() == hex("00 03 50"));
  // §6.3 and URCL's vector for actual_q,actual_qd at 500 Hz
  CHECK(request_setup_outputs(125, {"timestamp", "actual_q"}) ==
        cat(hex("00 1d 4f 40 5f 40 00 00 00 00 00"), text("timestamp,actual_q")));
  CHECK(request_setup_outputs(500, {"actual_q", "actual_qd"}) ==
        hex("00 1d 4f 40 7f 40 00 00 00 00 00 61 63 74 75 61 6c 5f 71 2c 61 63 74 75 61 6c 5f 71 64"));
  const Bytes inputs = request_setup_inputs({"speed_slider_mask", "speed_slider_fraction"});
  CHECK(inputs == cat(hex("00 2a 49"), text("speed_slider_mask,speed_slider_fraction")));
  CHECK(text_message("hello", "client", 3) == hex("00 11 4d 05 68 65 6c 6c 6f 06 63 6c 69 65 6e 74 03"));
}

TEST_CASE("unit: RTDE answers decode as the reference says") {
  CHECK(parse_accepted(one(hex("00 04 56 01"))) == true);
  CHECK(parse_accepted(one(hex("00 04 56 00"))) == false);
  CHECK_FALSE(parse_accepted(one(hex("00 05 56 01 00"))));  // wrong size
  const auto v = parse_urcontrol_version(one(hex("00 13 76 00 00 00 05 00 00 00 0c 00 00 00 02 00 00 00 00")));
  REQUIRE(v);
  CHECK(v->major == 5);
  CHECK(v->minor == 12);
  CHECK(v->bugfix == 2);
  CHECK(v->build == 0);
  CHECK_FALSE(parse_urcontrol_version(one(hex("00 12 76 00 00 00 05 00 00 00 0c 00 00 00 02 00 00 00"))));
  const auto o = parse_setup_answer(one(hex("00 13 4f 01 44 4f 55 42 4c 45 2c 56 45 43 54 4f 52 36 44")));
  REQUIRE(o);
  CHECK(o->recipe_id == 1);
  CHECK(o->types == std::vector<std::string>{"DOUBLE", "VECTOR6D"});
  const auto nf = parse_setup_answer(one(hex("00 14 4f 01 44 4f 55 42 4c 45 2c 4e 4f 54 5f 46 4f 55 4e 44")));
  REQUIRE(nf);
  std::string why;
  CHECK_FALSE(make_recipe(*nf, &why));
  CHECK(why == "NOT_FOUND");
  const auto in = parse_setup_answer(one(hex("00 11 49 01 55 49 4e 54 33 32 2c 44 4f 55 42 4c 45")));
  REQUIRE(in);
  CHECK(in->types == std::vector<std::string>{"UINT32", "DOUBLE"});
  const auto m = parse_text_message(one(hex("00 11 4d 05 68 65 6c 6c 6f 06 63 6c 69 65 6e 74 03")));
  REQUIRE(m);
  CHECK(m->message == "hello");
  CHECK(m->source == "client");
  CHECK(m->level == 3);
  CHECK_FALSE(parse_text_message(one(hex("00 10 4d 05 68 65 6c 6c 6f 06 63 6c 69 65 6e 74"))));  // truncated
}

TEST_CASE("unit: an RTDE data package decodes to the exact doubles (reference §6.5)") {
  const Bytes b =
      hex("00 3c 55 01 40 d0 75 8c 49 ba 5e 35 bf f9 9c 77 d1 10 b4 60 bf fb a2 33 d1 10 b4 60 c0 01 9f be"
          "68 88 5a 30 bf e9 db 22 a2 21 68 c0 3f f9 85 87 a0 00 00 00 bf 9f be 74 44 2d 18 00");
  const Recipe r{1, {FieldType::Double, FieldType::Vector6d}};
  const auto v = parse_data(one(b), r);
  REQUIRE(v);
  CHECK((*v)[0][0] == Approx(16854.192).margin(1e-9));
  const double q[6] = {-1.6007, -1.7271, -2.2030, -0.8080, 1.5951, -0.0310};
  for (int i = 0; i < 6; ++i) CHECK((*v)[1][i] == Approx(q[i]).margin(1e-4));
  // exactness: the bytes of the decoded value are the wire's
  uint64_t u;
  std::memcpy(&u, &(*v)[0][0], 8);
  CHECK(u == 0x40d0758c49ba5e35ull);
  CHECK_FALSE(parse_data(one(b), Recipe{2, r.types}));                         // another recipe's id
  CHECK_FALSE(parse_data(one(b), Recipe{1, {FieldType::Vector6d}}));           // size not the recipe's
  CHECK_FALSE(parse_data(Packet{'U', Bytes(b.begin() + 3, b.end() - 1)}, r));  // one byte short
}

TEST_CASE("unit: an RTDE input package is the reference's bytes (§6.6)") {
  const Recipe r{1,
                 {FieldType::Int32, FieldType::Double, FieldType::Double, FieldType::Double, FieldType::Double,
                  FieldType::Double, FieldType::Double}};
  const Bytes b = data_package(r, {{1}, {0}, {-1.5708}, {1.5708}, {-1.5708}, {-1.5708}, {0}});
  CHECK(b == hex("00 38 55 01 00 00 00 01 00 00 00 00 00 00 00 00 bf f9 21 ff 2e 48 e8 a7 3f f9 21 ff 2e 48 e8 a7"
                 "bf f9 21 ff 2e 48 e8 a7 bf f9 21 ff 2e 48 e8 a7 00 00 00 00 00 00 00 00"));
  CHECK(data_package(Recipe{1, {FieldType::Uint32}}, {{1}}) == hex("00 08 55 01 00 00 00 01"));
  CHECK_THROWS_AS(data_package(r, {{1}}), std::invalid_argument);
}

TEST_CASE("unit: the RTDE framer takes any split, counts unknown types and bad sizes") {
  const Bytes stream = cat(cat(hex("00 04 56 01"), hex("00 05 99 aa bb")),  // 0x99: no such type
                           cat(hex("00 13 76 00 00 00 05 00 00 00 0c 00 00 00 02 00 00 00 00"), hex("00 04 53 01")));
  for (size_t cut1 = 0; cut1 <= stream.size(); ++cut1)
    for (size_t cut2 = cut1; cut2 <= stream.size(); cut2 += 3) {
      Framer f;
      std::vector<Packet> out;
      f.feed(stream.data(), cut1, out);
      f.feed(stream.data() + cut1, cut2 - cut1, out);
      f.feed(stream.data() + cut2, stream.size() - cut2, out);
      REQUIRE(out.size() == 3);
      CHECK(out[0].type == 'V');
      CHECK(out[1].type == 'v');
      CHECK(out[1].payload.size() == 16);
      CHECK(out[2].type == 'S');
      CHECK(f.counters().unknown_type == 1);
      CHECK(f.pending_bytes() == 0);
    }
  for (const char* bad : {"00 02 56", "00 00 56", "10 01 55"}) {  // below 3, 0, above 4096
    Framer f;
    std::vector<Packet> out;
    const Bytes b = cat(hex(bad), hex("00 04 56 01"));
    f.feed(b.data(), b.size(), out);
    CHECK(out.empty());
    CHECK(f.failed());
    CHECK(f.counters().bad_size == 1);
  }
}

// ---- the client

namespace {

ClientParams params() {
  ClientParams p;
  p.frequency_hz = 125;
  p.command_timeout_s = 0.1;
  p.script.watchdog_s = 0.2;
  return p;
}
Bytes output_answer(const std::string& types) { return frame(Type::SetupOutputs, cat(Bytes{1}, text(types))); }
Bytes input_answer(uint8_t id, const std::string& types) {
  return frame(Type::SetupInputs, cat(Bytes{id}, text(types)));
}
const char* kOutTypes = "DOUBLE,VECTOR6D,VECTOR6D,VECTOR6D,UINT32";
const char* kInTypes = "INT32,INT32,DOUBLE,DOUBLE,DOUBLE,DOUBLE,DOUBLE,DOUBLE";

Bytes data(double ts, const Joints& q, const Joints& qd, const Joints& tcp, uint32_t runtime, uint8_t id = 1) {
  Bytes p = {id};
  put_f64(p, ts);
  for (double x : q) put_f64(p, x);
  for (double x : qd) put_f64(p, x);
  for (double x : tcp) put_f64(p, x);
  put_u32(p, runtime);
  return frame(Type::DataPackage, p);
}
void feed(Client& c, const Bytes& b, Utime t, size_t chunk = 1 << 20) {
  for (size_t i = 0; i < b.size(); i += chunk) c.received(b.data() + i, std::min(chunk, b.size() - i), t);
}
const Joints kQ = {0.1, -1.2, 1.3, -0.4, 1.5, -0.6};
const char* kVersion5 = "00 13 76 00 00 00 05 00 00 00 0c 00 00 00 02 00 00 00 00";

// A connected client that has had the first `n` of the controller's good answers (V, v, O, I).
Client answered(int n, const ClientParams& p = params()) {
  Client c(p);
  c.connecting(0);
  c.connected(0);
  const std::vector<Bytes> answers = {hex("00 04 56 01"), hex(kVersion5), output_answer(kOutTypes),
                                      input_answer(1, kInTypes)};
  for (int i = 0; i < n; ++i) feed(c, answers[size_t(i)], 0);
  c.take_rtde_bytes();
  return c;
}

// A client driven through the whole handshake; each request checked byte for byte.
Client streaming_client(Utime t, size_t chunk = 1 << 20) {
  Client c(params());
  REQUIRE(c.want_connect(t));
  c.connecting(t);
  c.connected(t);
  CHECK(c.take_rtde_bytes() == hex("00 05 56 00 02"));
  feed(c, hex("00 04 56 01"), t, chunk);
  CHECK(c.take_rtde_bytes() == hex("00 03 76"));
  // a text message during setup is taken (PolyScope X sends one on connect)
  feed(c, text_message("SafetySetup has not been confirmed yet", "Controller", 2), t, chunk);
  feed(c, hex(kVersion5), t, chunk);
  CHECK(c.take_rtde_bytes() == cat(hex("00 45 4f 40 5f 40 00 00 00 00 00"),
                                   text("timestamp,actual_q,actual_qd,actual_TCP_pose,runtime_state")));
  feed(c, output_answer(kOutTypes), t, chunk);
  CHECK(c.take_rtde_bytes() ==
        cat(hex("00 c4 49"), text("input_int_register_24,input_int_register_25,input_double_register_24,"
                                  "input_double_register_25,input_double_register_26,input_double_register_27,"
                                  "input_double_register_28,input_double_register_29")));
  feed(c, input_answer(1, kInTypes), t, chunk);
  CHECK(c.take_rtde_bytes() == hex("00 03 53"));
  CHECK_FALSE(c.take_script());  // not before START is accepted
  feed(c, hex("00 04 53 01"), t, chunk);
  REQUIRE(c.phase() == Phase::Streaming);
  // the registers say "stop" (mode 0, seq 0) before the program goes out
  const Bytes stop = c.take_rtde_bytes();
  CHECK(stop.size() == 60);
  CHECK(Bytes(stop.begin(), stop.begin() + 12) == hex("00 3c 55 01 00 00 00 00 00 00 00 00"));
  CHECK(c.take_script());
  CHECK_FALSE(c.take_script());  // once per connection
  CHECK(c.counters().text_messages == 1);
  return c;
}

}  // namespace

TEST_CASE("unit: the RTDE client's handshake, byte by byte, whole and in 1-byte reads") {
  for (size_t chunk : {size_t(1) << 20, size_t(1), size_t(7)}) {
    Client c = streaming_client(1'000'000, chunk);
    CHECK(c.counters().handshakes == 1);
    CHECK(c.version().major == 5);
  }
}

TEST_CASE("unit: RTDE data packages become samples with the exact values") {
  Client c = streaming_client(1'000'000);
  const Joints qd = {0.01, 0.02, -0.03, 0.04, -0.05, 0.06}, tcp = {0.5, -0.3, 0.7, 3.1, 0.1, -0.2};
  const Bytes b = cat(data(50.002, kQ, qd, tcp, 2), data(50.004, kQ, qd, tcp, 2));
  feed(c, b, 1'002'000, 5);
  const auto s = c.take_samples();
  REQUIRE(s.size() == 2);
  CHECK(s[0].timestamp == 50.002);
  CHECK(s[1].timestamp == 50.004);
  CHECK(s[1].q == kQ);
  CHECK(s[1].qd == qd);
  CHECK(s[1].tcp == tcp);
  CHECK(s[1].runtime_state == 2);
  CHECK(s[1].received == 1'002'000);
  // wrong recipe id, wrong size, NaN: counted, no sample
  Bytes short_one = data(50.006, kQ, qd, tcp, 2);
  short_one.pop_back();
  short_one[1] = static_cast<uint8_t>(short_one.size());
  Joints bad = kQ;
  bad[2] = std::nan("");
  feed(c, cat(cat(data(50.006, kQ, qd, tcp, 2, 9), short_one), data(50.008, bad, qd, tcp, 2)), 1'004'000);
  CHECK(c.take_samples().empty());
  CHECK(c.counters().bad_data_packages == 3);
  CHECK(c.phase() == Phase::Streaming);
  // a setup answer now is unexpected, counted, harmless
  feed(c, hex("00 04 53 01"), 1'004'000);
  CHECK(c.counters().unexpected_packets == 1);
}

TEST_CASE("unit: ARM_COMMAND becomes one input package: mode 1, the next sequence number, the joints") {
  Client c = streaming_client(1'000'000);
  CHECK(c.command(1'000'000, kQ) == Client::CommandResult::NotStreaming);  // no state yet
  feed(c, data(50.0, kQ, {}, {}, 2), 1'001'000);
  c.take_samples();
  REQUIRE(c.command(1'002'000, kQ) == Client::CommandResult::Sent);
  Bytes want = hex("00 3c 55 01 00 00 00 01 00 00 00 01");
  for (double x : kQ) put_f64(want, x);
  CHECK(c.take_rtde_bytes() == want);
  Joints far = kQ;
  far[3] += 0.6;  // beyond max_target_error_rad 0.5
  CHECK(c.command(1'003'000, far) == Client::CommandResult::TooFar);
  CHECK(c.take_rtde_bytes().empty());
  // the watchdog: nothing within command_timeout_s (0.1 s) -> mode 0 with the same sequence number
  c.tick(1'090'000);
  CHECK(c.take_rtde_bytes().empty());
  feed(c, data(50.1, kQ, {}, {}, 2), 1'100'000);
  c.tick(1'102'001);
  const Bytes stop = c.take_rtde_bytes();
  REQUIRE(stop.size() == 60);
  CHECK(Bytes(stop.begin(), stop.begin() + 12) == hex("00 3c 55 01 00 00 00 00 00 00 00 01"));
  CHECK(c.counters().watchdog_stops == 1);
  CHECK_FALSE(c.servoing());
  c.tick(1'200'000);
  CHECK(c.take_rtde_bytes().empty());  // once
  CHECK(c.command(1'201'000, kQ) == Client::CommandResult::Sent);
  CHECK(c.servoing());
}

TEST_CASE("unit: RTDE client failures close the link with a reason and retry with a doubling backoff") {
  SECTION("refused protocol version") {
    Client c = answered(0);
    feed(c, hex("00 04 56 00"), 1000);
    CHECK(c.phase() == Phase::Idle);
    CHECK(c.take_close() == std::string("the controller refused RTDE protocol version 2"));
    CHECK_FALSE(c.take_close());
    CHECK_FALSE(c.want_connect(1000 + 99'999));
    CHECK(c.want_connect(1000 + 100'000));
    c.connecting(200'000);
    c.lost(250'000, "connect: Connection refused");
    CHECK_FALSE(c.take_close());  // the node reported it: nothing to close
    CHECK(c.retry_at() == 250'000 + 200'000);
    c.connecting(450'000);
    c.lost(460'000, "x");
    CHECK(c.retry_at() == 460'000 + 400'000);
  }
  SECTION("an output the controller does not know") {
    Client c = answered(2);
    feed(c, output_answer("DOUBLE,VECTOR6D,NOT_FOUND,VECTOR6D,UINT32"), 0);
    CHECK(c.take_close() == std::string("output recipe: actual_qd is NOT_FOUND"));
  }
  SECTION("an input another client holds") {
    Client c = answered(3);
    feed(c, input_answer(0, "IN_USE,INT32,DOUBLE,DOUBLE,DOUBLE,DOUBLE,DOUBLE,DOUBLE"), 0);
    CHECK(c.take_close() == std::string("input recipe: input_int_register_24 is IN_USE"));
  }
  SECTION("CB3 cannot give 500 Hz") {
    ClientParams p = params();
    p.frequency_hz = 500;
    Client c = answered(1, p);
    feed(c, hex("00 13 76 00 00 00 03 00 00 00 0f 00 00 00 00 00 00 00 00"), 0);
    CHECK(c.take_close() == std::string("frequency_hz 500.000000 above this controller's 125.000000 Hz"));
  }
  SECTION("a wrong answer, a handshake that stalls, a bad size, a stream that stops") {
    Client c = answered(0);
    feed(c, hex("00 04 53 01"), 0);
    CHECK(c.take_close() == std::string("expected REQUEST_PROTOCOL_VERSION while negotiating the protocol version, got "
                                        "CONTROL_PACKAGE_START"));
    Client d(params());
    d.connecting(0);
    d.tick(2'000'001);
    CHECK(d.take_close() == std::string("connect timed out after 2.000000 s"));
    Client e = streaming_client(0);
    feed(e, hex("00 01 55"), 1000);
    CHECK(e.take_close() == std::string("RTDE stream lost: a packet size outside 3..4096"));
    Client f = streaming_client(0);
    f.tick(500'000);
    CHECK(f.phase() == Phase::Streaming);
    f.tick(500'001);
    CHECK(f.take_close() == std::string("no data package for 0.500000 s"));
    CHECK(f.retry_at() == 500'001 + 100'000);  // a link that streamed retries after the shortest wait
  }
}

TEST_CASE("unit: a data package before the START answer counts as started (URCL)") {
  Client c = answered(4);
  feed(c, cat(data(50, kQ, {}, {}, 1), hex("00 04 53 01")), 0);
  CHECK(c.phase() == Phase::Streaming);
  CHECK(c.take_samples().size() == 1);
  CHECK(c.counters().unexpected_packets == 1);  // the late START answer
}

TEST_CASE("unit: the control program reads the registers, servoj's, and stops on the watchdog") {
  ScriptParams p;
  p.watchdog_s = 0.25;
  p.stop_decel = 3;
  const std::string s = control_script(p);
  CHECK(s.rfind("def tandem_servo():\n", 0) == 0);
  CHECK(s.size() > 5);
  CHECK(s.substr(s.size() - 5) == "\nend\n");
  CHECK(s.find("  watchdog_s = 0.250000\n") != std::string::npos);
  CHECK(s.find("  stop_decel = 3.000000\n") != std::string::npos);
  CHECK(s.find("read_input_integer_register(24)") != std::string::npos);
  CHECK(s.find("read_input_integer_register(25)") != std::string::npos);
  CHECK(s.find("read_input_float_register(29)") != std::string::npos);
  CHECK(s.find("servoj(q, t=steptime, lookahead_time=servo_lookahead, gain=servo_gain)") != std::string::npos);
  CHECK(s.find("stopj(stop_decel)") != std::string::npos);
  // every line but def/end indented (reference §5.2), no tabs, ASCII
  size_t lines = 0;
  for (size_t at = 0; at < s.size();) {
    const size_t nl = s.find('\n', at);
    REQUIRE(nl != std::string::npos);
    const std::string line = s.substr(at, nl - at);
    if (lines > 0 && nl + 1 < s.size()) CHECK(line.rfind("  ", 0) == 0);
    at = nl + 1;
    ++lines;
  }
  CHECK(s.find('\t') == std::string::npos);
}
