#pragma once
// Strict YAML configuration. Every key a service reads must be present with the right type
// and range, and every key present must be read: anything else is a ConfigError naming the
// file, the key path and the reason. Services load it before they touch the bus.
#include <yaml-cpp/yaml.h>

#include <memory>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

namespace tandem {

class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Config {
 public:
  // Parses a YAML file whose top level is a map. Throws ConfigError.
  static Config load_file(const std::string& path);
  // Same, then applies overrides "section.key=value" (value in YAML, e.g. "[1, 2]", "true").
  static Config load_file(const std::string& path, const std::vector<std::string>& overrides);
  // Parses YAML text (tests); `origin` stands in for the file name in errors.
  static Config load_string(const std::string& text, const std::string& origin = "<string>");

  bool has(const std::string& key) const;
  Config section(const std::string& key) const;
  std::vector<Config> sections(const std::string& key) const;  // a list of maps
  double number(const std::string& key, double lo, double hi) const;
  int64_t integer(const std::string& key, int64_t lo, int64_t hi) const;
  bool boolean(const std::string& key) const;
  std::string string(const std::string& key) const;
  // A string that must be one of `allowed`.
  std::string choice(const std::string& key, const std::vector<std::string>& allowed) const;
  // A list of exactly `n` numbers (n = 0: any length), each within [lo, hi].
  std::vector<double> numbers(const std::string& key, size_t n, double lo, double hi) const;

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
  };
  Config(YAML::Node node, std::string path, std::shared_ptr<Shared> shared);
  static Config make_root(const YAML::Node& root, const std::string& origin);
  YAML::Node require(const std::string& key) const;
  std::string full(const std::string& key) const;
  void check_used(const YAML::Node& node, const std::string& path) const;

  YAML::Node node_;
  std::string path_;
  std::shared_ptr<Shared> shared_;
};

// The top-level sections a tandem profile may have: the bus, the cell's shared geometry and the
// arm's model, and one per service. A section not in it is a typo.
const std::vector<std::string>& profile_sections();

}  // namespace tandem
