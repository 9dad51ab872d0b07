#include "tandem/config.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>

namespace tandem {

Config::Config(const YAML::Node& node, std::string path, std::shared_ptr<Shared> shared, const YAML::Node& out)
    : node_(node), path_(std::move(path)), shared_(std::move(shared)), out_(out) {}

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
  return Config(root, "", shared, shared->effective);
}

Config Config::describe() {
  auto shared = std::make_shared<Shared>();
  shared->file = "<describe>";
  shared->describing = true;
  return Config(YAML::Node(YAML::NodeType::Map), "", shared, shared->effective);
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
      // an omitted key (one with a default) may be set too; a key no service reads is refused
      // as an unknown key by the section's finish()
      if (dot == std::string::npos) {
        cur[part] = value;
        break;
      }
      if (!cur[part].IsDefined()) cur[part] = YAML::Node(YAML::NodeType::Map);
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

YAML::Node Config::require(const std::string& key, bool has_default) const {
  if (!has(key)) {
    if (!has_default && !describing()) fail(key, "missing");
    return YAML::Node(YAML::NodeType::Undefined);  // omitted (a default-constructed Node is a defined null)
  }
  shared_->used.insert(full(key));
  return node_[key];
}

namespace {
std::string num_text(double v) {
  char b[64];
  std::snprintf(b, sizeof b, "%.15g", v);
  return b;
}
std::string range_text(double lo, double hi) { return "[" + num_text(lo) + ", " + num_text(hi) + "]"; }
std::string list_text(const std::vector<double>& v) {
  std::string s = "[";
  for (size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + num_text(v[i]);
  return s + "]";
}
// "camera.occlusions[3].start_s" -> "camera.occlusions[].start_s": one row for every item
std::string schema_path(const std::string& p) {
  std::string out;
  for (size_t i = 0; i < p.size(); ++i) {
    out += p[i];
    if (p[i] == '[') {
      while (i + 1 < p.size() && p[i + 1] != ']') ++i;
    }
  }
  return out;
}
// A quoted scalar ("400") is a string in YAML: never taken as a number or a flag.
bool quoted(const YAML::Node& n) { return n.Tag() == "!"; }
YAML::Node flow_list(const std::vector<double>& v) {
  YAML::Node n(YAML::NodeType::Sequence);
  n.SetStyle(YAML::EmitterStyle::Flow);
  for (double x : v) n.push_back(YAML::Node(num_text(x)));
  return n;
}
}  // namespace

void Config::record(const std::string& key, const std::string& type, const KeyDoc& doc, const std::string& def,
                    const std::string& range) const {
  const std::string p = schema_path(full(key));
  if (shared_->schema_index.count(p)) return;
  shared_->schema_index[p] = shared_->schema.size();
  shared_->schema.push_back({p, type, doc.unit, doc.meaning, def, range});
}

void Config::check(bool ok, const std::string& key, const std::string& reason) const {
  if (!ok && !describing()) fail(key, reason);
}

void Config::skip(const std::string& key) const {
  if (has(key)) {
    shared_->used.insert(full(key));
    const YAML::Node read = out_;
    YAML::Node o = out_;
    if (!read[key].IsDefined()) o[key] = node_[key];  // as written: nothing here interprets it
  }
  // everything below it counts as read too
  std::string prefix = full(key) + ".";
  shared_->used.insert(prefix + "*");
}

Config Config::section(const std::string& key, const KeyDoc& doc) const {
  record(key, "section", path_.empty() ? KeyDoc("", profile_section_meaning(key).c_str()) : doc, "", "");
  YAML::Node n = require(key, true);
  if (n.IsDefined() && !n.IsMap()) fail(key, "must be a map");
  YAML::Node o = out_;
  YAML::Node child = o[key];
  if (!child.IsMap()) child = YAML::Node(YAML::NodeType::Map);
  return Config(n, full(key), shared_, child);
}

std::vector<Config> Config::sections(const std::string& key, const KeyDoc& doc) const {
  record(key, "list", doc, "[]", "list of maps");
  YAML::Node n = require(key, true);
  if (n.IsDefined() && !n.IsSequence()) fail(key, "must be a list");
  YAML::Node o = out_;
  YAML::Node seq(YAML::NodeType::Sequence);
  o[key] = seq;
  std::vector<Config> out;
  if (!n.IsDefined() || n.size() == 0) seq.SetStyle(YAML::EmitterStyle::Flow);  // "[]", not "\n  []"
  if (!n.IsDefined()) {
    // describe(): one item, so that the keys of an item are recorded
    if (describing())
      out.push_back(
          Config(YAML::Node(YAML::NodeType::Undefined), full(key) + "[]", shared_, YAML::Node(YAML::NodeType::Map)));
    return out;
  }
  for (size_t i = 0; i < n.size(); ++i) {
    std::string p = full(key) + "[" + std::to_string(i) + "]";
    if (!n[i].IsMap()) throw ConfigError(shared_->file + ": key '" + p + "': must be a map");
    YAML::Node item(YAML::NodeType::Map);
    item.SetStyle(YAML::EmitterStyle::Flow);
    seq.push_back(item);
    out.push_back(Config(n[i], p, shared_, item));
  }
  return out;
}

double Config::number(const std::string& key, double lo, double hi, const KeyDoc& doc,
                      std::optional<double> def) const {
  record(key, "number", doc, def ? num_text(*def) : "", range_text(lo, hi));
  if (def && !(*def >= lo && *def <= hi)) fail(key, "default " + num_text(*def) + " out of range (a bug)");
  YAML::Node n = require(key, def.has_value());
  YAML::Node o = out_;
  if (!n.IsDefined()) {
    const double v = def ? *def : std::clamp(0.0, lo, hi);
    o[key] = YAML::Node(num_text(v));
    return v;
  }
  double v = 0;
  if (!n.IsScalar() || !YAML::convert<double>::decode(n, v) || quoted(n)) {
    fail(key, "must be a number, got '" + (n.IsScalar() ? n.Scalar() : std::string("non-scalar")) + "'");
  }
  if (!std::isfinite(v) || v < lo || v > hi) fail(key, "value " + num_text(v) + " out of range " + range_text(lo, hi));
  o[key] = n;
  return v;
}

int64_t Config::integer(const std::string& key, int64_t lo, int64_t hi, const KeyDoc& doc,
                        std::optional<int64_t> def) const {
  const std::string range = "[" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
  record(key, "integer", doc, def ? std::to_string(*def) : "", range);
  if (def && !(*def >= lo && *def <= hi)) fail(key, "default " + std::to_string(*def) + " out of range (a bug)");
  YAML::Node n = require(key, def.has_value());
  YAML::Node o = out_;
  if (!n.IsDefined()) {
    const int64_t v = def ? *def : std::clamp<int64_t>(0, lo, hi);
    o[key] = YAML::Node(std::to_string(v));
    return v;
  }
  int64_t v = 0;
  if (!n.IsScalar() || !YAML::convert<int64_t>::decode(n, v) || quoted(n)) {
    fail(key, "must be an integer, got '" + (n.IsScalar() ? n.Scalar() : std::string("non-scalar")) + "'");
  }
  if (v < lo || v > hi) fail(key, "value " + std::to_string(v) + " out of range " + range);
  o[key] = n;
  return v;
}

bool Config::boolean(const std::string& key, const KeyDoc& doc, std::optional<bool> def) const {
  record(key, "boolean", doc, def ? (*def ? "true" : "false") : "", "true | false");
  YAML::Node n = require(key, def.has_value());
  YAML::Node o = out_;
  if (!n.IsDefined()) {
    const bool v = def.value_or(false);
    o[key] = YAML::Node(v ? "true" : "false");
    return v;
  }
  bool v = false;
  if (!n.IsScalar() || !YAML::convert<bool>::decode(n, v) || quoted(n)) fail(key, "must be true or false");
  o[key] = n;
  return v;
}

std::string Config::string(const std::string& key, const KeyDoc& doc, std::optional<std::string> def) const {
  record(key, "string", doc, def ? "\"" + *def + "\"" : "", "text");
  YAML::Node n = require(key, def.has_value());
  YAML::Node o = out_;
  if (!n.IsDefined()) {
    std::string v = def.value_or("");
    o[key] = YAML::Node(v);
    return v;
  }
  if (!n.IsScalar()) fail(key, "must be a string");
  o[key] = n;
  return n.Scalar();
}

std::string Config::choice(const std::string& key, const std::vector<std::string>& allowed, const KeyDoc& doc,
                           std::optional<std::string> def) const {
  std::string list;
  for (const auto& a : allowed) list += (list.empty() ? "" : " | ") + a;
  record(key, "choice", doc, def.value_or(""), list);
  if (def && std::find(allowed.begin(), allowed.end(), *def) == allowed.end())
    fail(key, "default '" + *def + "' is not a choice (a bug)");
  YAML::Node n = require(key, def.has_value());
  YAML::Node o = out_;
  std::string v;
  if (!n.IsDefined()) {
    v = def ? *def : allowed.front();
    o[key] = YAML::Node(v);
    return v;
  }
  if (!n.IsScalar()) fail(key, "must be a string");
  v = n.Scalar();
  if (std::find(allowed.begin(), allowed.end(), v) == allowed.end()) {
    std::string names;
    for (const auto& a : allowed) names += (names.empty() ? "" : ", ") + a;
    fail(key, "'" + v + "' is not one of: " + names);
  }
  o[key] = n;
  return v;
}

std::vector<double> Config::numbers(const std::string& key, size_t count, double lo, double hi, const KeyDoc& doc,
                                    std::optional<std::vector<double>> def) const {
  const std::string range =
      (count ? std::to_string(count) + " numbers" : std::string("numbers")) + ", each in " + range_text(lo, hi);
  record(key, "numbers", doc, def ? list_text(*def) : "", range);
  if (def) {
    bool ok = count == 0 || def->size() == count;
    for (double x : *def) ok = ok && x >= lo && x <= hi;
    if (!ok) fail(key, "default " + list_text(*def) + " does not fit (a bug)");
  }
  YAML::Node n = require(key, def.has_value());
  YAML::Node o = out_;
  if (!n.IsDefined()) {
    std::vector<double> v = def ? *def : std::vector<double>(count, std::clamp(0.0, lo, hi));
    o[key] = flow_list(v);
    return v;
  }
  if (!n.IsSequence()) fail(key, "must be a list of numbers");
  if (count != 0 && n.size() != count)
    fail(key, "must have " + std::to_string(count) + " numbers, has " + std::to_string(n.size()));
  std::vector<double> out;
  for (size_t i = 0; i < n.size(); ++i) {
    double v = 0;
    if (!n[i].IsScalar() || !YAML::convert<double>::decode(n[i], v) || quoted(n[i]))
      fail(key, "element " + std::to_string(i) + " must be a number");
    if (!std::isfinite(v) || v < lo || v > hi)
      fail(key, "element " + std::to_string(i) + " value " + num_text(v) + " out of range " + range_text(lo, hi));
    out.push_back(v);
  }
  o[key] = flow_list(out);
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

std::string profile_section_meaning(const std::string& section) {
  static const std::map<std::string, std::string> m{
      {"bus", "The LCM bus every service joins."},
      {"cell",
       "The cell's fixed geometry, shared by camera, vision and the arm's hover source: camera "
       "intrinsics, mount, hand-eye and marker (frames: DESIGN.md)."},
      {"arm_model", "The arm's kinematic model and joint limits, shared by the arm simulator and arm_control."},
      {"sim_world", "The simulated robot: its path, speed and wheels (GROUND_TRUTH, WHEEL_TICKS)."},
      {"imu", "The IMU source (IMU, 200 Hz): the simulated sensor's biases and noise."},
      {"ultrasonic",
       "The ultrasonic beacon source (ULTRASONIC): source sim, beacon geometry and the simulated "
       "sensor's noise, outliers, repeats and latency (~3.65 Hz); source marvelmind, a hedgehog on a "
       "serial port (marvelmind), at its packet rate. A source's keys are refused under the other."},
      {"wheel_odometry", "Dead reckoning from WHEEL_TICKS with the nominal wheel geometry (WHEEL_ODOMETRY)."},
      {"ekf",
       "The backup stage (Sect. 4.1): IMU prediction, ultrasonic correction, calibration of bias, Q "
       "and R, outlier gating (EKF_STATE)."},
      {"camera", "The camera source (CAMERA_IMAGE): the simulated renderer, a V4L2 device or a video file."},
      {"vision",
       "The primary stage (Sect. 4.2): ArUco detection, pose and its plausibility checks "
       "(MARKER_DETECTION)."},
      {"switcher", "The seamless switch (Sect. 4.3) between vision and the EKF (ROBOT_POSITION)."},
      {"arm", "The arm source (ARM_STATE): joints tracking ARM_COMMAND, or a Cartesian hover stand-in."},
      {"arm_control",
       "The interaction mode (Sect. 3.1, eq. 1) and the grasp cycle (ARM_COMMAND, INTERACTION, "
       "MOBILE_COMMAND)."}};
  auto it = m.find(section);
  return it == m.end() ? "" : it->second;
}

namespace {
std::string cell_text(const std::string& s) {
  std::string out;
  for (char ch : s) out += ch == '|' ? std::string("\\|") : std::string(1, ch);
  return out;
}
std::string top_of(const std::string& path) { return path.substr(0, path.find_first_of(".[")); }
}  // namespace

std::string schema_markdown(const std::vector<KeyInfo>& rows, const std::string& only) {
  std::string out;
  std::vector<std::string> order = profile_sections();
  for (const auto& r : rows)  // a section not in the list (tests) goes last
    if (std::find(order.begin(), order.end(), top_of(r.path)) == order.end()) order.push_back(top_of(r.path));
  for (const auto& section : order) {
    if (!only.empty() && section != only) continue;
    std::string table;
    for (const auto& r : rows) {
      if (top_of(r.path) != section || r.path == section) continue;
      const std::string key = r.path.substr(section.size() + 1);
      table += "| `" + key + "` | " + r.type + " | " + cell_text(r.unit) + " | " +
               (r.default_value.empty() ? (r.type == "section" ? std::string() : std::string("*required*"))
                                        : "`" + cell_text(r.default_value) + "`") +
               " | " + cell_text(r.range) + " | " + cell_text(r.meaning) + " |\n";
    }
    if (table.empty()) continue;
    out += "## `" + section + "`\n\n" + profile_section_meaning(section) + "\n\n";
    out += "| key | type | unit | default | range | meaning |\n|---|---|---|---|---|---|\n" + table + "\n";
  }
  return out;
}

std::vector<std::string> schema_problems(const std::vector<KeyInfo>& rows) {
  std::vector<std::string> out;
  for (const auto& r : rows) {
    if (r.meaning.empty()) out.push_back(r.path + ": no meaning");
    if ((r.type == "number" || r.type == "integer" || r.type == "numbers") && r.unit.empty())
      out.push_back(r.path + ": no unit");
  }
  return out;
}

}  // namespace tandem
