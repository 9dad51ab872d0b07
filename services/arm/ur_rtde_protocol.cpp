#include "ur_rtde_protocol.hpp"

#include <cmath>
#include <cstring>
#include <stdexcept>

namespace tandem::arm::rtde {

bool known_type(uint8_t t) { return type_name(t)[0] != '?'; }

const char* type_name(uint8_t t) {
  switch (static_cast<Type>(t)) {
    case Type::RequestProtocolVersion:
      return "REQUEST_PROTOCOL_VERSION";
    case Type::GetUrcontrolVersion:
      return "GET_URCONTROL_VERSION";
    case Type::TextMessage:
      return "TEXT_MESSAGE";
    case Type::DataPackage:
      return "DATA_PACKAGE";
    case Type::SetupOutputs:
      return "CONTROL_PACKAGE_SETUP_OUTPUTS";
    case Type::SetupInputs:
      return "CONTROL_PACKAGE_SETUP_INPUTS";
    case Type::Start:
      return "CONTROL_PACKAGE_START";
    case Type::Pause:
      return "CONTROL_PACKAGE_PAUSE";
  }
  return "?";
}

void put_u8(std::vector<uint8_t>& b, uint8_t v) { b.push_back(v); }
void put_u16(std::vector<uint8_t>& b, uint16_t v) {
  b.push_back(static_cast<uint8_t>(v >> 8));
  b.push_back(static_cast<uint8_t>(v));
}
void put_u32(std::vector<uint8_t>& b, uint32_t v) {
  for (int s = 24; s >= 0; s -= 8) b.push_back(static_cast<uint8_t>(v >> s));
}
void put_i32(std::vector<uint8_t>& b, int32_t v) { put_u32(b, static_cast<uint32_t>(v)); }
void put_f64(std::vector<uint8_t>& b, double v) {
  uint64_t u;
  std::memcpy(&u, &v, 8);
  for (int s = 56; s >= 0; s -= 8) b.push_back(static_cast<uint8_t>(u >> s));
}
uint16_t get_u16(const uint8_t* p) { return static_cast<uint16_t>((p[0] << 8) | p[1]); }
uint32_t get_u32(const uint8_t* p) {
  return (uint32_t(p[0]) << 24) | (uint32_t(p[1]) << 16) | (uint32_t(p[2]) << 8) | uint32_t(p[3]);
}
uint64_t get_u64(const uint8_t* p) { return (uint64_t(get_u32(p)) << 32) | get_u32(p + 4); }
double get_f64(const uint8_t* p) {
  const uint64_t u = get_u64(p);
  double v;
  std::memcpy(&v, &u, 8);
  return v;
}

std::vector<uint8_t> frame(Type type, const std::vector<uint8_t>& payload) {
  if (payload.size() + kHeaderSize > 0xFFFF) throw std::length_error("RTDE packet larger than 65535 bytes");
  std::vector<uint8_t> b;
  b.reserve(payload.size() + kHeaderSize);
  put_u16(b, static_cast<uint16_t>(payload.size() + kHeaderSize));
  put_u8(b, static_cast<uint8_t>(type));
  b.insert(b.end(), payload.begin(), payload.end());
  return b;
}

void Framer::feed(const uint8_t* data, size_t size, std::vector<Packet>& out) {
  counters_.bytes_in += static_cast<int64_t>(size);
  if (failed_) return;
  buf_.insert(buf_.end(), data, data + size);
  size_t pos = 0;
  while (buf_.size() - pos >= kHeaderSize) {
    const size_t n = get_u16(&buf_[pos]);
    if (n < kHeaderSize || n > kMaxPacketSize) {
      ++counters_.bad_size;
      failed_ = true;
      buf_.clear();
      return;
    }
    if (buf_.size() - pos < n) break;
    const uint8_t type = buf_[pos + 2];
    if (known_type(type)) {
      ++counters_.packets;
      out.push_back(
          Packet{type, std::vector<uint8_t>(buf_.begin() + long(pos + kHeaderSize), buf_.begin() + long(pos + n))});
    } else {
      ++counters_.unknown_type;
    }
    pos += n;
  }
  buf_.erase(buf_.begin(), buf_.begin() + long(pos));
}

void Framer::reset() {
  buf_.clear();
  failed_ = false;
}

std::optional<FieldType> parse_field_type(const std::string& t) {
  if (t == "BOOL") return FieldType::Bool;
  if (t == "UINT8") return FieldType::Uint8;
  if (t == "UINT32") return FieldType::Uint32;
  if (t == "INT32") return FieldType::Int32;
  if (t == "UINT64") return FieldType::Uint64;
  if (t == "DOUBLE") return FieldType::Double;
  if (t == "VECTOR3D") return FieldType::Vector3d;
  if (t == "VECTOR6D") return FieldType::Vector6d;
  if (t == "VECTOR6INT32") return FieldType::Vector6int32;
  if (t == "VECTOR6UINT32") return FieldType::Vector6uint32;
  return std::nullopt;
}

size_t field_count(FieldType t) {
  switch (t) {
    case FieldType::Vector3d:
      return 3;
    case FieldType::Vector6d:
    case FieldType::Vector6int32:
    case FieldType::Vector6uint32:
      return 6;
    default:
      return 1;
  }
}

namespace {
size_t scalar_size(FieldType t) {
  switch (t) {
    case FieldType::Bool:
    case FieldType::Uint8:
      return 1;
    case FieldType::Uint32:
    case FieldType::Int32:
    case FieldType::Vector6int32:
    case FieldType::Vector6uint32:
      return 4;
    default:
      return 8;
  }
}
std::vector<uint8_t> names_payload(const std::vector<std::string>& names) {
  std::vector<uint8_t> b;
  for (size_t i = 0; i < names.size(); ++i) {
    if (i) b.push_back(',');
    b.insert(b.end(), names[i].begin(), names[i].end());
  }
  return b;
}
std::vector<std::string> split_commas(const uint8_t* p, size_t n) {
  std::vector<std::string> out(1);
  for (size_t i = 0; i < n; ++i) {
    if (p[i] == ',')
      out.emplace_back();
    else
      out.back().push_back(static_cast<char>(p[i]));
  }
  if (out.size() > 1 && out.back().empty()) out.pop_back();  // a trailing comma (ur_rtde sends one, §1.3)
  return out;
}
}  // namespace

size_t field_size(FieldType t) { return scalar_size(t) * field_count(t); }

std::vector<uint8_t> request_protocol_version(uint16_t version) {
  std::vector<uint8_t> p;
  put_u16(p, version);
  return frame(Type::RequestProtocolVersion, p);
}
std::vector<uint8_t> request_urcontrol_version() { return frame(Type::GetUrcontrolVersion, {}); }
std::vector<uint8_t> request_setup_outputs(double frequency_hz, const std::vector<std::string>& names) {
  std::vector<uint8_t> p;
  put_f64(p, frequency_hz);
  const std::vector<uint8_t> n = names_payload(names);
  p.insert(p.end(), n.begin(), n.end());
  return frame(Type::SetupOutputs, p);
}
std::vector<uint8_t> request_setup_inputs(const std::vector<std::string>& names) {
  return frame(Type::SetupInputs, names_payload(names));
}
std::vector<uint8_t> request_start() { return frame(Type::Start, {}); }
std::vector<uint8_t> request_pause() { return frame(Type::Pause, {}); }
std::vector<uint8_t> text_message(const std::string& message, const std::string& source, uint8_t level) {
  std::vector<uint8_t> p;
  const std::string m = message.substr(0, 255), s = source.substr(0, 255);
  put_u8(p, static_cast<uint8_t>(m.size()));
  p.insert(p.end(), m.begin(), m.end());
  put_u8(p, static_cast<uint8_t>(s.size()));
  p.insert(p.end(), s.begin(), s.end());
  put_u8(p, level);
  return frame(Type::TextMessage, p);
}

std::optional<bool> parse_accepted(const Packet& p) {
  if (p.payload.size() != 1) return std::nullopt;
  if (p.payload[0] > 1) return std::nullopt;
  return p.payload[0] == 1;
}

std::optional<ControllerVersion> parse_urcontrol_version(const Packet& p) {
  if (p.type != static_cast<uint8_t>(Type::GetUrcontrolVersion) || p.payload.size() != 16) return std::nullopt;
  const uint8_t* b = p.payload.data();
  return ControllerVersion{get_u32(b), get_u32(b + 4), get_u32(b + 8), get_u32(b + 12)};
}

std::optional<SetupAnswer> parse_setup_answer(const Packet& p) {
  if (p.payload.size() < 2) return std::nullopt;  // an id and at least one type character
  SetupAnswer a;
  a.recipe_id = p.payload[0];
  a.types = split_commas(p.payload.data() + 1, p.payload.size() - 1);
  return a;
}

std::optional<TextMessage> parse_text_message(const Packet& p) {
  const std::vector<uint8_t>& b = p.payload;
  if (b.empty()) return std::nullopt;
  const size_t ml = b[0];
  if (b.size() < 1 + ml + 1) return std::nullopt;
  const size_t sl = b[1 + ml];
  if (b.size() != 1 + ml + 1 + sl + 1) return std::nullopt;
  TextMessage m;
  m.message.assign(b.begin() + 1, b.begin() + long(1 + ml));
  m.source.assign(b.begin() + long(2 + ml), b.begin() + long(2 + ml + sl));
  m.level = b.back();
  return m;
}

size_t Recipe::payload_size() const {
  size_t n = 1;
  for (FieldType t : types) n += field_size(t);
  return n;
}

std::optional<Recipe> make_recipe(const SetupAnswer& a, std::string* why) {
  Recipe r;
  r.id = a.recipe_id;
  for (const std::string& token : a.types) {
    auto t = parse_field_type(token);
    if (!t) {
      if (why) *why = token.empty() ? std::string("an empty type") : token;
      return std::nullopt;
    }
    r.types.push_back(*t);
  }
  return r;
}

std::optional<std::vector<std::vector<double>>> parse_data(const Packet& p, const Recipe& recipe) {
  if (p.type != static_cast<uint8_t>(Type::DataPackage)) return std::nullopt;
  if (p.payload.size() != recipe.payload_size() || p.payload[0] != recipe.id) return std::nullopt;
  std::vector<std::vector<double>> out;
  out.reserve(recipe.types.size());
  const uint8_t* b = p.payload.data() + 1;
  for (FieldType t : recipe.types) {
    std::vector<double> v(field_count(t));
    for (double& x : v) {
      switch (t) {
        case FieldType::Bool:
        case FieldType::Uint8:
          x = *b;
          break;
        case FieldType::Uint32:
        case FieldType::Vector6uint32:
          x = get_u32(b);
          break;
        case FieldType::Int32:
        case FieldType::Vector6int32:
          x = static_cast<int32_t>(get_u32(b));
          break;
        case FieldType::Uint64:
          x = static_cast<double>(get_u64(b));
          break;
        default:
          x = get_f64(b);
          break;
      }
      b += scalar_size(t);
    }
    out.push_back(std::move(v));
  }
  return out;
}

std::vector<uint8_t> data_package(const Recipe& recipe, const std::vector<std::vector<double>>& values) {
  if (values.size() != recipe.types.size()) throw std::invalid_argument("data_package: one value list per field");
  std::vector<uint8_t> p;
  p.reserve(recipe.payload_size());
  put_u8(p, recipe.id);
  for (size_t i = 0; i < values.size(); ++i) {
    const FieldType t = recipe.types[i];
    if (values[i].size() != field_count(t)) throw std::invalid_argument("data_package: wrong number of values");
    for (double x : values[i]) {
      switch (t) {
        case FieldType::Bool:
          put_u8(p, x != 0 ? 1 : 0);
          break;
        case FieldType::Uint8:
          put_u8(p, static_cast<uint8_t>(std::lround(x)));
          break;
        case FieldType::Uint32:
        case FieldType::Vector6uint32:
          put_u32(p, static_cast<uint32_t>(std::llround(x)));
          break;
        case FieldType::Int32:
        case FieldType::Vector6int32:
          put_i32(p, static_cast<int32_t>(std::llround(x)));
          break;
        case FieldType::Uint64: {
          const auto u = static_cast<uint64_t>(std::llround(x));
          put_u32(p, static_cast<uint32_t>(u >> 32));
          put_u32(p, static_cast<uint32_t>(u));
          break;
        }
        default:
          put_f64(p, x);
          break;
      }
    }
  }
  return frame(Type::DataPackage, p);
}

}  // namespace tandem::arm::rtde
