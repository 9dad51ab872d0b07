#pragma once
// The RTDE protocol (Universal Robots' Real-Time Data Exchange, TCP 30004), version 2, as bytes:
// framing, the setup requests and their answers, data packages and text messages. Pure: no
// sockets, no clock. Facts from ../shared/reference/ur-rtde.md (§1, §6: the byte examples).
//
//   packet = uint16 size (big-endian, the whole packet with its 3 header bytes) · uint8 type · payload
//
// Everything on the wire is big-endian; doubles are IEEE-754 binary64.
#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace tandem::arm::rtde {

// Command codes (reference §1.2).
enum class Type : uint8_t {
  RequestProtocolVersion = 86,  // 'V'
  GetUrcontrolVersion = 118,    // 'v'
  TextMessage = 77,             // 'M'
  DataPackage = 85,             // 'U'
  SetupOutputs = 79,            // 'O'
  SetupInputs = 73,             // 'I'
  Start = 83,                   // 'S'
  Pause = 80,                   // 'P'
};
bool known_type(uint8_t t);
const char* type_name(uint8_t t);

constexpr size_t kHeaderSize = 3;
// A packet's size field counts its header, so anything below 3 is malformed; RTDE packets are
// far below this (the largest here is a setup request, names limited to 2048 bytes, §1.3).
constexpr size_t kMaxPacketSize = 4096;

struct Packet {
  uint8_t type = 0;
  std::vector<uint8_t> payload;
};

// Big-endian building blocks.
void put_u8(std::vector<uint8_t>& b, uint8_t v);
void put_u16(std::vector<uint8_t>& b, uint16_t v);
void put_u32(std::vector<uint8_t>& b, uint32_t v);
void put_i32(std::vector<uint8_t>& b, int32_t v);
void put_f64(std::vector<uint8_t>& b, double v);
uint16_t get_u16(const uint8_t* p);
uint32_t get_u32(const uint8_t* p);
uint64_t get_u64(const uint8_t* p);
double get_f64(const uint8_t* p);

// A whole packet: header + payload. Throws std::length_error if it would exceed 65535 bytes.
std::vector<uint8_t> frame(Type type, const std::vector<uint8_t>& payload);

// Incremental reader: feed bytes as read(2) returns them (any split); complete packets come out.
// A size field below 3 or above kMaxPacketSize cannot be resynchronised on (RTDE has no sync
// word), so it poisons the stream: counted, and failed() until reset() (the client reconnects).
// Packets of a type outside the table are counted and skipped.
class Framer {
 public:
  struct Counters {
    int64_t bytes_in = 0, packets = 0, unknown_type = 0, bad_size = 0;
  };
  // Appends the complete known-type packets in data to `out`.
  void feed(const uint8_t* data, size_t size, std::vector<Packet>& out);
  bool failed() const { return failed_; }
  size_t pending_bytes() const { return buf_.size(); }
  void reset();
  const Counters& counters() const { return counters_; }

 private:
  std::vector<uint8_t> buf_;
  bool failed_ = false;
  Counters counters_;
};

// Field types of a recipe (reference §1.3, "Type tokens").
enum class FieldType { Bool, Uint8, Uint32, Int32, Uint64, Double, Vector3d, Vector6d, Vector6int32, Vector6uint32 };
std::optional<FieldType> parse_field_type(const std::string& token);
size_t field_size(FieldType t);   // bytes on the wire
size_t field_count(FieldType t);  // values (1, 3 or 6)

// ---- requests (client -> controller)
std::vector<uint8_t> request_protocol_version(uint16_t version);  // 00 05 56 00 02 for v2
std::vector<uint8_t> request_urcontrol_version();                 // 00 03 76
// v2: double frequency, then the comma-separated names (no trailing comma)
std::vector<uint8_t> request_setup_outputs(double frequency_hz, const std::vector<std::string>& names);
std::vector<uint8_t> request_setup_inputs(const std::vector<std::string>& names);
std::vector<uint8_t> request_start();  // 00 03 53
std::vector<uint8_t> request_pause();  // 00 03 50
// v2 text message: len, message, len, source, warning level (0 exception .. 3 info)
std::vector<uint8_t> text_message(const std::string& message, const std::string& source, uint8_t level);

// ---- answers (controller -> client); nullopt: the payload has the wrong size or content
std::optional<bool> parse_accepted(const Packet& p);  // 'V', 'S', 'P': uint8 accepted
struct ControllerVersion {
  uint32_t major = 0, minor = 0, bugfix = 0, build = 0;
};
std::optional<ControllerVersion> parse_urcontrol_version(const Packet& p);  // exactly 16 bytes
// 'O' / 'I' v2: uint8 recipe id, then the types, comma-separated. Tokens are kept as sent (an
// unknown token, NOT_FOUND or IN_USE are for the caller to judge).
struct SetupAnswer {
  uint8_t recipe_id = 0;
  std::vector<std::string> types;
};
std::optional<SetupAnswer> parse_setup_answer(const Packet& p);
struct TextMessage {
  std::string message, source;
  uint8_t level = 0;
};
std::optional<TextMessage> parse_text_message(const Packet& p);  // v2 layout, exact length

// ---- data packages
// A recipe: its id and field types, in order.
struct Recipe {
  uint8_t id = 0;
  std::vector<FieldType> types;
  size_t payload_size() const;  // 1 (the id) + the fields
};
// A recipe from a setup answer; nullopt (and `why`) if any token is not a usable type.
std::optional<Recipe> make_recipe(const SetupAnswer& a, std::string* why = nullptr);
// A data package for `recipe`: every field's values as doubles (integers are exact up to 2^53).
// nullopt if the id is not the recipe's or the size is not the recipe's.
std::optional<std::vector<std::vector<double>>> parse_data(const Packet& p, const Recipe& recipe);
// An input data package: the recipe id, then each field from `values` (one vector per field,
// field_count() values each; integers rounded). Throws std::invalid_argument on a shape mismatch.
std::vector<uint8_t> data_package(const Recipe& recipe, const std::vector<std::vector<double>>& values);

}  // namespace tandem::arm::rtde
