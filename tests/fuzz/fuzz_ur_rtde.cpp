// libFuzzer target: the RTDE framer, every answer parser and the client state machine on any
// byte stream. The first byte picks the read sizes and the client's phase; the rest is what the
// controller sent. A stream read in chunks must frame exactly as read at once; nothing may
// crash; the client publishes only finite samples and never leaves a failure unclosed.
#include "arm/ur_rtde_client.hpp"
#include "arm/ur_rtde_protocol.hpp"

#include <cmath>
#include <cstdlib>
#include <vector>

using namespace tandem::arm::rtde;

namespace {
void check(bool ok) {
  if (!ok) std::abort();
}
std::vector<uint8_t> answer(Type t, const std::string& body, uint8_t id) {
  std::vector<uint8_t> p = {id};
  p.insert(p.end(), body.begin(), body.end());
  return frame(t, p);
}
// the client after `steps` canned controller answers (0: just connected .. 5: streaming)
Client client_at(int steps) {
  Client c{ClientParams{}};
  c.connecting(0);
  c.connected(0);
  const std::vector<std::vector<uint8_t>> replies = {
      frame(Type::RequestProtocolVersion, {1}),
      frame(Type::GetUrcontrolVersion, {0, 0, 0, 5, 0, 0, 0, 12, 0, 0, 0, 2, 0, 0, 0, 0}),
      answer(Type::SetupOutputs, "DOUBLE,VECTOR6D,VECTOR6D,VECTOR6D,UINT32", 1),
      answer(Type::SetupInputs, "INT32,INT32,DOUBLE,DOUBLE,DOUBLE,DOUBLE,DOUBLE,DOUBLE", 1), frame(Type::Start, {1})};
  for (int i = 0; i < steps && i < 5; ++i) c.received(replies[size_t(i)].data(), replies[size_t(i)].size(), 0);
  c.take_rtde_bytes();
  return c;
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const uint8_t ctl = data[0];
  ++data, --size;

  Framer whole, split;
  std::vector<Packet> a, b;
  whole.feed(data, size, a);
  const size_t chunk = 1 + (ctl & 0x0f);
  for (size_t i = 0; i < size; i += chunk) split.feed(data + i, std::min(chunk, size - i), b);
  check(a.size() == b.size());
  for (size_t i = 0; i < a.size(); ++i) check(a[i].type == b[i].type && a[i].payload == b[i].payload);
  check(whole.failed() == split.failed());
  check(whole.counters().packets == int64_t(a.size()));

  const Recipe r{1, {FieldType::Double, FieldType::Vector6d, FieldType::Uint32, FieldType::Bool, FieldType::Int32}};
  for (const Packet& p : a) {
    check(p.payload.size() + kHeaderSize <= kMaxPacketSize);
    parse_accepted(p);
    parse_urcontrol_version(p);
    if (auto s = parse_setup_answer(p)) make_recipe(*s);
    parse_text_message(p);
    if (auto v = parse_data(p, r)) check(v->size() == r.types.size());
  }

  // the six phases built once, copied per input
  static const std::vector<Client> phases = [] {
    std::vector<Client> v;
    for (int i = 0; i <= 5; ++i) v.push_back(client_at(i));
    return v;
  }();
  Client c = phases[ctl >> 4 > 5 ? 5 : ctl >> 4];
  tandem::Utime t = 1000;
  size_t n = 0;
  for (size_t i = 0; i < size; i += chunk, ++n) {
    c.received(data + i, std::min(chunk, size - i), t);
    if (n % 8 == 0) {  // the node's tick and a command now and then
      c.tick(t);
      c.command(t, Joints{});
      c.take_rtde_bytes();
    }
    t += 1000;
  }
  for (const ArmSample& s : c.take_samples()) {
    check(std::isfinite(s.timestamp));
    for (int j = 0; j < 6; ++j) check(std::isfinite(s.q[j]) && std::isfinite(s.qd[j]) && std::isfinite(s.tcp[j]));
  }
  if (c.phase() == Phase::Idle) check(c.counters().failures > 0);
  return 0;
}
