#pragma once
// Test generator of Marvelmind hedgehog byte streams (test code): frames written independently of
// the parser (its own CRC, MSB-first on reflected bytes), and a stream builder that mixes valid
// packets of every code with the damage a serial line sees — corrupted CRCs, cut frames, noise,
// wrong lengths, other codes, fixes without coordinates — and keeps the count each drop reason
// must come to. Layouts: ../shared/reference/marvelmind.md.
#include <tandem/rng.hpp>

#include <array>
#include <cstdint>
#include <initializer_list>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace tandem::test::marvelmind_gen {

using Bytes = std::vector<uint8_t>;

constexpr uint16_t kPositionCm = 0x0001, kRawImu = 0x0003, kFusedImu = 0x0005, kPositionMm = 0x0011,
                   kPositionMm64 = 0x0081;

inline uint16_t reflect(uint16_t v, int bits) {
  uint16_t r = 0;
  for (int i = 0; i < bits; ++i) r = static_cast<uint16_t>(r | (((v >> i) & 1) << (bits - 1 - i)));
  return r;
}
// CRC-16/MODBUS written the other way round from the parser's: MSB first with the normal
// polynomial 0x8005 on bit-reversed bytes, the result bit-reversed.
inline uint16_t generator_crc(const Bytes& bytes) {
  uint16_t crc = 0xFFFF;
  for (uint8_t b : bytes) {
    crc ^= static_cast<uint16_t>(reflect(b, 8) << 8);
    for (int bit = 0; bit < 8; ++bit) crc = (crc & 0x8000) ? static_cast<uint16_t>((crc << 1) ^ 0x8005) : crc << 1;
  }
  return reflect(crc, 16);
}

inline void put(Bytes& b, uint64_t v, int bytes) {
  for (int i = 0; i < bytes; ++i) b.push_back(static_cast<uint8_t>(v >> (8 * i)));
}
inline Bytes frame(uint16_t code, const Bytes& payload) {
  Bytes f = {0xFF, 0x47};
  put(f, code, 2);
  put(f, payload.size(), 1);
  f.insert(f.end(), payload.begin(), payload.end());
  put(f, generator_crc(f), 2);
  return f;
}
inline Bytes concat(std::initializer_list<Bytes> parts) {
  Bytes all;
  for (const auto& p : parts) all.insert(all.end(), p.begin(), p.end());
  return all;
}

// what a generated position should decode to, in the device's units
struct PositionSpec {
  uint16_t code;
  int64_t ts;
  int32_t x, y, z;  // cm for 0x0001, else mm
  uint8_t flags, address;
  uint16_t angle;
};
inline Bytes position_frame(const PositionSpec& s, int payload_size_81 = 26) {
  Bytes p;
  const int coordinate_bytes = s.code == kPositionCm ? 2 : 4;
  put(p, static_cast<uint64_t>(s.ts), s.code == kPositionMm64 ? 8 : 4);
  for (int32_t v : {s.x, s.y, s.z}) put(p, static_cast<uint32_t>(v), coordinate_bytes);
  put(p, s.flags, 1);
  put(p, s.address, 1);
  put(p, s.angle, 2);
  const size_t size = s.code == kPositionCm ? 0x10 : s.code == kPositionMm ? 0x16 : payload_size_81;
  p.resize(size, 0);  // reserved
  return frame(s.code, p);
}
// 0x0003: accel, gyro, mag counts; timestamp at +24
inline Bytes raw_imu_frame(const std::array<int16_t, 9>& counts, uint32_t ts) {
  Bytes p;
  for (int16_t v : counts) put(p, static_cast<uint16_t>(v), 2);
  p.resize(24, 0);
  put(p, ts, 4);
  p.resize(0x20, 0);
  return frame(kRawImu, p);
}
// 0x0005: position mm, quaternion × 10000, velocity mm/s, acceleration mm/s²; timestamp at +34
inline Bytes fused_imu_frame(const std::array<int32_t, 3>& mm, const std::array<int16_t, 4>& q,
                             const std::array<int16_t, 3>& v, const std::array<int16_t, 3>& a, uint32_t ts) {
  Bytes p;
  for (int32_t x : mm) put(p, static_cast<uint32_t>(x), 4);
  for (int16_t x : q) put(p, static_cast<uint16_t>(x), 2);
  for (int16_t x : v) put(p, static_cast<uint16_t>(x), 2);
  for (int16_t x : a) put(p, static_cast<uint16_t>(x), 2);
  p.resize(34, 0);
  put(p, ts, 4);
  p.resize(0x2A, 0);
  return frame(kFusedImu, p);
}

// A stream and what the parser must make of it. Frames are checked to hold no 0xFF 0x47 but at
// their start and noise holds no 0xFF, so every damaged piece adds exactly one drop to its reason.
class StreamBuilder {
 public:
  explicit StreamBuilder(uint64_t seed) : rng_(seed) {}
  Bytes bytes;
  std::map<std::string, int64_t> dropped;  // by the parser's reason names
  int64_t positions = 0, raw_imu = 0, fused_imu = 0, noise_bytes = 0;

  void valid(const Bytes& f) {
    checked(f);
    append(f);
    if (f[2] == kRawImu)
      ++raw_imu;
    else if (f[2] == kFusedImu)
      ++fused_imu;
    else
      ++positions;
  }
  // one bit of the payload or CRC flipped: bad_crc
  void corrupted(Bytes f) {
    checked(f);
    const size_t at = 5 + static_cast<size_t>(rng_.index(static_cast<int>(f.size()) - 5));
    f[at] = static_cast<uint8_t>(f[at] ^ (1u << rng_.index(8)));
    if (f[at] == 0xFF || (f[at] == 0x47 && f[at - 1] == 0xFF)) f[at] ^= 0x03;  // still no false start
    append(f);
    ++dropped["bad_crc"];
  }
  // the frame cut after its header and some payload, the next frame follows: the cut frame's claimed
  // length runs into it, its CRC fails (bad_crc) and the next frame still decodes
  void cut(const Bytes& f) {
    checked(f);
    const size_t keep = 5 + static_cast<size_t>(rng_.index(static_cast<int>(f.size()) - 7));
    append(Bytes(f.begin(), f.begin() + static_cast<std::ptrdiff_t>(keep)));
    ++dropped["bad_crc"];
  }
  // bytes without 0xFF or 0x47, so no frame start with what is around them: garbage
  void noise(size_t n) {
    for (size_t i = 0; i < n; ++i) {
      const auto b = static_cast<uint8_t>(rng_.index(0xFD));
      bytes.push_back(b < 0x47 ? b : static_cast<uint8_t>(b + 1));
    }
    noise_bytes += static_cast<int64_t>(n);
  }
  // a known code with a length it cannot have: bad_length
  void bad_length() {
    append(checked(frame(kPositionMm, Bytes(0x10, 0x11))));
    ++dropped["bad_length"];
  }
  // a good frame of a code not decoded (raw distances): unknown_code
  void unknown_code() {
    append(checked(frame(0x0004, Bytes(0x20, 0x21))));
    ++dropped["unknown_code"];
  }
  // a position flagged "coordinates not available": coordinates_unavailable
  void unavailable(PositionSpec s) {
    s.flags |= 1;
    append(checked(position_frame(s)));
    ++dropped["coordinates_unavailable"];
  }
  // one piece of damage of a packet like `s` by `kind`: 0 corrupted, 1 cut, 2 bad_length,
  // 3 unknown_code, 4 unavailable; any other kind: none
  void damage(int kind, const PositionSpec& s) {
    if (kind == 0) corrupted(position_frame(s));
    if (kind == 1) cut(position_frame(s));
    if (kind == 2) bad_length();
    if (kind == 3) unknown_code();
    if (kind == 4) unavailable(s);
  }

 private:
  static const Bytes& checked(const Bytes& f) {
    for (size_t i = 1; i + 1 < f.size(); ++i)
      if (f[i] == 0xFF && f[i + 1] == 0x47) throw std::logic_error("generated frame holds a false frame start");
    return f;
  }
  void append(const Bytes& f) { bytes.insert(bytes.end(), f.begin(), f.end()); }
  Rng rng_;
};

}  // namespace tandem::test::marvelmind_gen
