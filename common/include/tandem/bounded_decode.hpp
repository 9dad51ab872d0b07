#pragma once
// Decoding that no length field can turn into a crash or a multi-gigabyte allocation. lcm-gen's
// decode resizes each variable array to its length field before reading it, and LCM 1.3.1's
// array decoders compute `int total = elements * size`, which overflows for huge lengths and skips
// their bounds check: a 76-byte ARM_STATE with num_joints = 2^28 read past its buffer (SIGSEGV),
// a STATUS with 2^26 counters allocated 2 GB. The length fields of every type that has them are
// checked against the bytes that are really there (and a per-type limit) before decode runs;
// every string length too (lcm-gen computes length - 1 in int32: INT_MIN is undefined behaviour,
// found by tests/fuzz/fuzz_decode.cpp).
#include <tandem/arm_command_t.hpp>
#include <tandem/arm_state_t.hpp>
#include <tandem/image_t.hpp>
#include <tandem/interaction_t.hpp>
#include <tandem/pose_t.hpp>
#include <tandem/status_t.hpp>

#include <cstddef>
#include <cstdint>
#include <exception>
#include <type_traits>

namespace tandem {

// Per-type limits of the variable-length fields.
constexpr int32_t kMaxJoints = 16;
constexpr int32_t kMaxStatusCounters = 1024;
constexpr int64_t kMaxImageBytes = 64LL << 20;  // 4096 x 4096 x 4

namespace detail {
inline bool read_i32(const uint8_t* d, size_t n, size_t at, int32_t* v) {
  if (at + 4 > n) return false;
  *v = static_cast<int32_t>((uint32_t{d[at]} << 24) | (uint32_t{d[at + 1]} << 16) | (uint32_t{d[at + 2]} << 8) |
                            d[at + 3]);
  return true;
}
// A length field n_elems of elem_bytes each, followed by `after` fixed bytes, must fit in n.
inline bool fits(size_t at, int64_t n_elems, int64_t elem_bytes, int64_t after, size_t n) {
  return n_elems >= 0 && static_cast<int64_t>(at) + n_elems * elem_bytes + after <= static_cast<int64_t>(n);
}
// Walks an LCM string (int32 length incl. the NUL, then the bytes); false if it does not fit.
inline bool skip_string(const uint8_t* d, size_t n, size_t* at) {
  int32_t len = 0;
  if (!read_i32(d, n, *at, &len) || len < 1 || !fits(*at + 4, len, 1, 0, n)) return false;
  *at += 4 + static_cast<size_t>(len);
  return true;
}
}  // namespace detail

// True if every length field of the encoded T is within bounds. Offsets follow the lcm-gen
// encoding: an 8-byte fingerprint, then the fields in order, big-endian.
template <class T>
inline bool lengths_plausible(const uint8_t*, size_t) {
  return true;  // fixed-size types: decode checks the size itself
}
template <>
inline bool lengths_plausible<arm_state_t>(const uint8_t* d, size_t n) {
  int32_t j = 0;  // after fingerprint and utime
  return detail::read_i32(d, n, 16, &j) && j <= kMaxJoints && detail::fits(20, j, 16, 7 * int64_t{8}, n);
}
template <>
inline bool lengths_plausible<arm_command_t>(const uint8_t* d, size_t n) {
  int32_t j = 0;
  return detail::read_i32(d, n, 16, &j) && j <= kMaxJoints && detail::fits(20, j, 8, 3 * int64_t{8}, n);
}
template <>
inline bool lengths_plausible<image_t>(const uint8_t* d, size_t n) {
  int32_t size = 0;  // after utime, width, height, row_stride, pixelformat
  return detail::read_i32(d, n, 32, &size) && size <= kMaxImageBytes && detail::fits(36, size, 1, 0, n);
}
template <>
inline bool lengths_plausible<interaction_t>(const uint8_t* d, size_t n) {
  size_t at = 16 + 1 + 8;  // after fingerprint, utime, mode, relative_distance
  // lcm-gen reads the string length as int32 and computes length - 1: INT_MIN overflows
  return detail::skip_string(d, n, &at) && detail::fits(at, 1, 4, 0, n);  // then grasps
}
template <>
inline bool lengths_plausible<status_t>(const uint8_t* d, size_t n) {
  size_t at = 16;                                     // after fingerprint and utime
  if (!detail::skip_string(d, n, &at)) return false;  // service
  at += 1;                                            // state
  if (!detail::skip_string(d, n, &at)) return false;  // message
  at += size_t{3} * 8;                                // in, out, dropped
  int32_t k = 0;
  // each counter needs at least a 5-byte string and an int64
  if (!detail::read_i32(d, n, at, &k) || k > kMaxStatusCounters || !detail::fits(at + 4, k, 5 + 8, 0, n)) return false;
  at += 4;
  for (int32_t i = 0; i < k; ++i)
    if (!detail::skip_string(d, n, &at)) return false;  // counter_names
  return detail::fits(at, k, 8, 0, n);                  // counter_values
}

// Decodes `size` bytes into m: false (m unspecified) for bytes that are not exactly one T, whose
// length fields are out of bounds, or whose decode throws (lcm-gen throws on negative lengths).
template <class T>
bool decode_bounded(T& m, const uint8_t* data, size_t size) {
  if (!lengths_plausible<T>(data, size)) return false;
  try {
    return m.decode(data, 0, static_cast<int>(size)) == static_cast<int>(size);
  } catch (const std::exception&) {
    return false;
  }
}

// Types whose every field is a number or a fixed-size array: one encoded size for every message,
// so decoding fails only on the fingerprint or the length (listed by hand: lcm-gen says nothing
// of it; a type with a string or a variable array must not be listed).
template <class T>
struct fixed_size_message : std::false_type {};
template <>
struct fixed_size_message<pose_t> : std::true_type {};

// For a fixed-size T: whether decode_bounded would take these bytes, found without decoding the
// fields (the fingerprint, big-endian, and the one length).
template <class T>
bool decodes_whole(const uint8_t* data, size_t size) {
  static_assert(fixed_size_message<T>::value, "only a fixed-size type is told by its fingerprint and length");
  static const size_t kSize = static_cast<size_t>(T().getEncodedSize());
  if (size != kSize) return false;
  uint64_t hash = 0;
  for (int i = 0; i < 8; ++i) hash = (hash << 8) | data[i];
  return static_cast<int64_t>(hash) == T::getHash();
}

}  // namespace tandem
