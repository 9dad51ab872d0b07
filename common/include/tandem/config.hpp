#pragma once
// Strict YAML configuration. Every key a service reads has the right type and range, or is
// omitted and has a default; every key present must be read: anything else is a ConfigError
// naming the file, the key path and the reason. Services load it before they touch the bus.
//
// The accessor calls are the schema: each names its key's range, unit, meaning and default, and
// the Config records them as it reads. Run the parse functions on describe() (an empty profile,
// every key its default or a placeholder) and schema() lists every key: that list is
// `tandem config describe` and docs/config.md, so the reference and the checks cannot drift.
#include <yaml-cpp/yaml.h>

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

namespace tandem {

class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// What a key means: its unit ("1" for a plain ratio or count; none for flags, names and choices)
// and one sentence.
struct KeyDoc {
  KeyDoc() = default;
  KeyDoc(const char* meaning_) : meaning(meaning_) {}  // NOLINT: a flag, a name, a choice
  KeyDoc(const char* unit_, const char* meaning_) : unit(unit_), meaning(meaning_) {}
  std::string unit, meaning;
};

// One key as the loader checks it: a row of docs/config.md.
struct KeyInfo {
  std::string path;  // "ekf.gate.rho"; keys of list items as "camera.occlusions[].start_s"
  std::string type;  // number, integer, boolean, string, choice, numbers, section, list
  std::string unit, meaning;
  std::string default_value;  // YAML text; empty: the key is required
  std::string range;
};

class Config {
 public:
  // Parses a YAML file whose top level is a map. Throws ConfigError.
  static Config load_file(const std::string& path);
  // Same, then applies overrides "section.key=value" (value in YAML, e.g. "[1, 2]", "true").
  static Config load_file(const std::string& path, const std::vector<std::string>& overrides);
  // Parses YAML text (tests); `origin` stands in for the file name in errors.
  static Config load_string(const std::string& text, const std::string& origin = "<string>");

  // An empty profile that records the schema: every key reads as its default or, without one,
  // a placeholder (0 clamped into the range, the first choice, "", false); an omitted list has
  // one item, so the keys of its items are recorded too. Cross-key checks (check()) are off.
  static Config describe();

  bool has(const std::string& key) const;
  // A map. An omitted section is empty: its keys take their defaults (or are missing). A
  // top-level section's meaning comes from profile_section_meaning().
  Config section(const std::string& key, const KeyDoc& doc = {}) const;
  // A list of maps; omitted: no items.
  std::vector<Config> sections(const std::string& key, const KeyDoc& doc) const;
  // Each accessor: the key's value, or `def` if the key is omitted (no default: "missing").
  double number(const std::string& key, double lo, double hi, const KeyDoc& doc,
                std::optional<double> def = std::nullopt) const;
  int64_t integer(const std::string& key, int64_t lo, int64_t hi, const KeyDoc& doc,
                  std::optional<int64_t> def = std::nullopt) const;
  bool boolean(const std::string& key, const KeyDoc& doc, std::optional<bool> def = std::nullopt) const;
  std::string string(const std::string& key, const KeyDoc& doc, std::optional<std::string> def = std::nullopt) const;
  // A string that must be one of `allowed`.
  std::string choice(const std::string& key, const std::vector<std::string>& allowed, const KeyDoc& doc,
                     std::optional<std::string> def = std::nullopt) const;
  // A list of exactly `n` numbers (n = 0: any length), each within [lo, hi].
  std::vector<double> numbers(const std::string& key, size_t n, double lo, double hi, const KeyDoc& doc,
                              std::optional<std::vector<double>> def = std::nullopt) const;

  // A check across keys (min <= max, geometry): fails naming `key` unless `ok`; off in describe().
  void check(bool ok, const std::string& key, const std::string& reason) const;
  bool describing() const { return shared_->describing; }
  // Every key read so far, in reading order, each once.
  const std::vector<KeyInfo>& schema() const { return shared_->schema; }
  // The values read so far (from the file or defaulted), as a YAML tree from the root.
  YAML::Node effective() const { return shared_->effective; }

  // Throws if this map holds a key no accessor read (recursively through read sections).
  void finish() const;
  // Throws naming the first key of this map that is not in `known` (a profile's top level).
  void refuse_unknown(const std::vector<std::string>& known) const;
  // Marks `key` as read without interpreting it (for keys another component reads).
  void skip(const std::string& key) const;

  const std::string& path() const { return path_; }
  const std::string& file() const { return shared_->file; }
  [[noreturn]] void fail(const std::string& key, const std::string& reason) const;

 private:
  struct Shared {
    std::string file;
    std::set<std::string> used;  // full key paths read
    bool describing = false;
    std::vector<KeyInfo> schema;
    std::map<std::string, size_t> schema_index;
    YAML::Node effective{YAML::NodeType::Map};
  };
  Config(const YAML::Node& node, std::string path, std::shared_ptr<Shared> shared, const YAML::Node& out);
  static Config make_root(const YAML::Node& root, const std::string& origin);
  // The key's node, or an undefined node if omitted (then `has_default` or fail "missing").
  YAML::Node require(const std::string& key, bool has_default) const;
  void record(const std::string& key, const std::string& type, const KeyDoc& doc, const std::string& def,
              const std::string& range) const;
  std::string full(const std::string& key) const;
  void check_used(const YAML::Node& node, const std::string& path) const;

  YAML::Node node_;
  std::string path_;
  std::shared_ptr<Shared> shared_;
  YAML::Node out_;  // this map in shared_->effective
};

// The top-level sections a tandem profile may have: the bus, the cell's shared geometry and the
// arm's model, and one per service. A section not in it is a typo.
const std::vector<std::string>& profile_sections();
// One sentence per top-level section (empty for a name not in profile_sections()).
std::string profile_section_meaning(const std::string& section);

// `rows` as markdown, one table per top-level section (`only`: that section alone).
std::string schema_markdown(const std::vector<KeyInfo>& rows, const std::string& only = "");
// Rows without a meaning, or numeric rows without a unit: "path: reason" each.
std::vector<std::string> schema_problems(const std::vector<KeyInfo>& rows);

}  // namespace tandem
