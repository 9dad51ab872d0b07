#include "tandem/config.hpp"
#include <algorithm>

#include <cmath>
#include <set>
#include <sstream>

namespace tandem {

Config::Config(YAML::Node node, std::string path, std::shared_ptr<Shared> shared)
    : node_(std::move(node)), path_(std::move(path)), shared_(std::move(shared)) {}

namespace {
// yaml-cpp keeps both entries of a repeated key and answers with the first: `r_sigma: 50` then
// `r_sigma: 0.007` would silently mean 50. Every map of the file is checked for repeats.
void refuse_duplicate_keys(const YAML::Node& n, const std::string& path, const std::string& origin) {
  if (n.IsMap()) {
    std::set<std::string> seen;
    for (const auto& kv : n) {
      const std::string key = kv.first.IsScalar() ? kv.first.Scalar() : "?";
      const std::string full = path.empty() ? key : path + "." + key;
      if (!seen.insert(key).second) throw ConfigError(origin + ": key '" + full + "': appears twice");
      refuse_duplicate_keys(kv.second, full, origin);
    }
  } else if (n.IsSequence()) {
    for (size_t i = 0; i < n.size(); ++i) refuse_duplicate_keys(n[i], path + "[" + std::to_string(i) + "]", origin);
  }
}
}  // namespace

Config Config::make_root(const YAML::Node& root, const std::string& origin) {
  if (!root.IsMap()) throw ConfigError(origin + ": top level must be a map of sections");
  refuse_duplicate_keys(root, "", origin);
  auto shared = std::make_shared<Shared>();
  shared->file = origin;
  return Config(root, "", shared);
}

Config Config::load_file(const std::string& path) { return load_file(path, {}); }

Config Config::load_file(const std::string& path, const std::vector<std::string>& overrides) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    throw ConfigError(path + ": cannot open file");
  } catch (const YAML::Exception& e) {
    throw ConfigError(path + ": YAML syntax error: " + e.what());
  }
  if (!root.IsMap()) throw ConfigError(path + ": top level must be a map of sections");
  for (const auto& o : overrides) {
    const auto eq = o.find('=');
    if (eq == std::string::npos || eq == 0) throw ConfigError("override '" + o + "': expected key.path=value");
    const std::string key = o.substr(0, eq);
    YAML::Node value;
    try {
      value = YAML::Load(o.substr(eq + 1));
    } catch (const YAML::Exception& e) {
      throw ConfigError("override '" + o + "': bad YAML value: " + e.what());
    }
    YAML::Node cur = root;
    size_t start = 0;
    while (true) {
      const size_t dot = key.find('.', start);
      const std::string part = key.substr(start, dot == std::string::npos ? std::string::npos : dot - start);
      if (dot == std::string::npos) {
        if (!cur[part].IsDefined()) throw ConfigError(path + ": override key '" + key + "': unknown key");
        cur[part] = value;
        break;
      }
      if (!cur[part].IsMap()) throw ConfigError(path + ": override key '" + key + "': '" + part + "' is not a section");
      YAML::Node next = cur[part];
      cur.reset(next);
      start = dot + 1;
    }
  }
  return make_root(root, path);
}

Config Config::load_string(const std::string& text, const std::string& origin) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw ConfigError(origin + ": YAML syntax error: " + e.what());
  }
  return make_root(root, origin);
}

std::string Config::full(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }

void Config::fail(const std::string& key, const std::string& reason) const {
  throw ConfigError(shared_->file + ": key '" + full(key) + "': " + reason);
}

bool Config::has(const std::string& key) const { return node_.IsMap() && node_[key].IsDefined(); }

YAML::Node Config::require(const std::string& key) const {
  if (!has(key)) fail(key, "missing");
  shared_->used.insert(full(key));
  return node_[key];
}

void Config::skip(const std::string& key) const {
  if (has(key)) shared_->used.insert(full(key));
  // everything below it counts as read too
  std::string prefix = full(key) + ".";
  shared_->used.insert(prefix + "*");
}

Config Config::section(const std::string& key) const {
  YAML::Node n = require(key);
  if (!n.IsMap()) fail(key, "must be a map");
  return Config(n, full(key), shared_);
}

std::vector<Config> Config::sections(const std::string& key) const {
  YAML::Node n = require(key);
  if (!n.IsSequence()) fail(key, "must be a list");
  std::vector<Config> out;
  for (size_t i = 0; i < n.size(); ++i) {
    std::string p = full(key) + "[" + std::to_string(i) + "]";
    if (!n[i].IsMap()) throw ConfigError(shared_->file + ": key '" + p + "': must be a map");
    out.push_back(Config(n[i], p, shared_));
  }
  return out;
}

static std::string range_text(double lo, double hi) {
  std::ostringstream s;
  s << "[" << lo << ", " << hi << "]";
  return s.str();
}

namespace {
// A quoted scalar ("400") is a string in YAML: never taken as a number or a flag.
bool quoted(const YAML::Node& n) { return n.Tag() == "!"; }
}  // namespace

double Config::number(const std::string& key, double lo, double hi) const {
  YAML::Node n = require(key);
  double v = 0;
  if (!n.IsScalar() || !YAML::convert<double>::decode(n, v) || quoted(n)) {
    fail(key, "must be a number, got '" + (n.IsScalar() ? n.Scalar() : std::string("non-scalar")) + "'");
  }
  if (!std::isfinite(v) || v < lo || v > hi) {
    std::ostringstream s;
    s << "value " << v << " out of range " << range_text(lo, hi);
    fail(key, s.str());
  }
  return v;
}

int64_t Config::integer(const std::string& key, int64_t lo, int64_t hi) const {
  YAML::Node n = require(key);
  int64_t v = 0;
  if (!n.IsScalar() || !YAML::convert<int64_t>::decode(n, v) || quoted(n)) {
    fail(key, "must be an integer, got '" + (n.IsScalar() ? n.Scalar() : std::string("non-scalar")) + "'");
  }
  if (v < lo || v > hi) {
    fail(key, "value " + std::to_string(v) + " out of range [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
  }
  return v;
}

bool Config::boolean(const std::string& key) const {
  YAML::Node n = require(key);
  bool v = false;
  if (!n.IsScalar() || !YAML::convert<bool>::decode(n, v) || quoted(n)) fail(key, "must be true or false");
  return v;
}

std::string Config::string(const std::string& key) const {
  YAML::Node n = require(key);
  if (!n.IsScalar()) fail(key, "must be a string");
  return n.Scalar();
}

std::string Config::choice(const std::string& key, const std::vector<std::string>& allowed) const {
  std::string v = string(key);
  for (const auto& a : allowed)
    if (a == v) return v;
  std::string list;
  for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
  fail(key, "'" + v + "' is not one of: " + list);
}

std::vector<double> Config::numbers(const std::string& key, size_t count, double lo, double hi) const {
  YAML::Node n = require(key);
  if (!n.IsSequence()) fail(key, "must be a list of numbers");
  if (count != 0 && n.size() != count)
    fail(key, "must have " + std::to_string(count) + " numbers, has " + std::to_string(n.size()));
  std::vector<double> out;
  for (size_t i = 0; i < n.size(); ++i) {
    double v = 0;
    if (!n[i].IsScalar() || !YAML::convert<double>::decode(n[i], v) || quoted(n[i]))
      fail(key, "element " + std::to_string(i) + " must be a number");
    if (!std::isfinite(v) || v < lo || v > hi) {
      std::ostringstream s;
      s << "element " << i << " value " << v << " out of range " << range_text(lo, hi);
      fail(key, s.str());
    }
    out.push_back(v);
  }
  return out;
}

void Config::check_used(const YAML::Node& node, const std::string& path) const {
  if (!node.IsMap()) return;
  for (const auto& kv : node) {
    const std::string key = kv.first.as<std::string>();
    const std::string p = path.empty() ? key : path + "." + key;
    if (shared_->used.count(p + ".*")) continue;
    if (!shared_->used.count(p)) throw ConfigError(shared_->file + ": key '" + p + "': unknown key");
    if (kv.second.IsMap()) check_used(kv.second, p);
    if (kv.second.IsSequence()) {
      for (size_t i = 0; i < kv.second.size(); ++i) check_used(kv.second[i], p + "[" + std::to_string(i) + "]");
    }
  }
}

void Config::finish() const { check_used(node_, path_); }

void Config::refuse_unknown(const std::vector<std::string>& known) const {
  if (!node_.IsMap()) return;
  for (const auto& kv : node_) {
    // a key that is a list or a map (`? [a]: 1`) names no section (found by tests/fuzz/fuzz_config.cpp)
    if (!kv.first.IsScalar()) fail("?", "a section name must be a plain word, not a list or a map");
    const std::string k = kv.first.Scalar();
    if (std::find(known.begin(), known.end(), k) != known.end()) continue;
    std::string list;
    for (const auto& s : known) list += (list.empty() ? "" : ", ") + s;
    fail(k, "unknown section (known: " + list + ")");
  }
}

const std::vector<std::string>& profile_sections() {
  static const std::vector<std::string> s{
      "bus", "cell",   "arm_model", "sim_world", "imu", "ultrasonic", "wheel_odometry",
      "ekf", "camera", "vision",    "switcher",  "arm", "arm_control"};
  return s;
}

}  // namespace tandem
