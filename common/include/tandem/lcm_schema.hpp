#pragma once
// The tandem lcmtypes as data: each type's members parsed from its lcmtypes/<type>.lcm (the text
// is compiled in, so tools need no source tree), its fingerprint computed as lcm-gen does, and a
// generic decoder. Tools that must know every type without code per type (tandem info, tandem
// export) use it, so a field added to a .lcm file shows up in them without a change here.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace tandem::lcm_schema {

enum class Prim { kInt8, kInt16, kInt32, kInt64, kByte, kFloat, kDouble, kBoolean, kString };

struct Dim {
  int fixed = 0;       // the size of a fixed dimension
  std::string member;  // the integer member holding the size of a variable one (else empty)
  bool variable() const { return !member.empty(); }
};

struct Member {
  std::string name, type;  // type as written (int32_t, double, string, ...)
  Prim prim = Prim::kInt8;
  std::vector<Dim> dims;  // empty: a scalar
  bool variable() const;  // some dimension is variable
};

struct Type {
  std::string package, name;
  std::vector<Member> members;
  int64_t fingerprint = 0;  // the 8 bytes every encoded message starts with, as lcm-gen computes it
};

// Parses one .lcm file holding one struct of primitive members (throws std::runtime_error naming
// the line: nested struct members are not used by tandem and not supported).
Type parse(const std::string& text);

// Every tandem lcmtype, as built.
const std::vector<Type>& types();
const Type* find_by_fingerprint(int64_t fingerprint);
const Type* find_by_name(const std::string& name);
// The type of an encoded message from its first 8 bytes; nullptr if unknown or too short.
const Type* type_of(const uint8_t* data, size_t size);

// Flat table form: fixed arrays expanded to one column per element ("state[0]", "corners[1][0]");
// a variable array is one column, its elements separated by ';' (bytes as hex); a string array
// followed by a numeric array over the same length member is one column of name=value pairs
// named "a=b" (STATUS's counter_names=counter_values: "in=3;out=2").
std::vector<std::string> columns(const Type& type);
// Decodes one message into cells matching columns(type). Numbers print so they read back to the
// same value (doubles with 17 digits). Returns false (and sets *error) if the bytes do not hold a
// message of this type (wrong fingerprint, too short, a negative length, bytes left over).
bool decode_row(const Type& type, const uint8_t* data, size_t size, std::vector<std::string>* cells,
                std::string* error);

}  // namespace tandem::lcm_schema
