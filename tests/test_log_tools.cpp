// tandem info and tandem export (tools/log_tools), and the lcm type table they use
// (common/lcm_schema) against lcm-gen's generated types.
#include "log_tools.hpp"
#include "test_support.hpp"

#include <tandem/arm_command_t.hpp>
#include <tandem/arm_state_t.hpp>
#include <tandem/ekf_state_t.hpp>
#include <tandem/image_t.hpp>
#include <tandem/imu_t.hpp>
#include <tandem/interaction_t.hpp>
#include <tandem/lcm_schema.hpp>
#include <tandem/log_io.hpp>
#include <tandem/marker_detection_t.hpp>
#include <tandem/mobile_command_t.hpp>
#include <tandem/pose_t.hpp>
#include <tandem/position_fix_t.hpp>
#include <tandem/rng.hpp>
#include <tandem/robot_position_t.hpp>
#include <tandem/status_t.hpp>
#include <tandem/wheel_ticks_t.hpp>

#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <sstream>

using namespace tandem;
using namespace tandem::test;

namespace {

const std::string kLiveLog = TANDEM_SOURCE_DIR "/logs/dynamic_live.lcm";

template <class T>
std::vector<uint8_t> encode(const T& m) {
  std::vector<uint8_t> b(static_cast<size_t>(m.getEncodedSize()));
  m.encode(b.data(), 0, static_cast<int>(b.size()));
  return b;
}

// a CSV line into cells (quotes as csv_cell writes them)
std::vector<std::string> split_csv(const std::string& line) {
  std::vector<std::string> out(1);
  bool quoted = false;
  for (size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        out.back() += '"';
        ++i;
      } else if (c == '"') {
        quoted = false;
      } else {
        out.back() += c;
      }
    } else if (c == '"') {
      quoted = true;
    } else if (c == ',') {
      out.emplace_back();
    } else {
      out.back() += c;
    }
  }
  return out;
}

std::string file_bytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

}  // namespace

TEST_CASE("lcm schema: every type parsed from its .lcm has lcm-gen's fingerprint") {
  const std::map<std::string, int64_t> generated = {{"arm_command_t", arm_command_t::getHash()},
                                                    {"arm_state_t", arm_state_t::getHash()},
                                                    {"ekf_state_t", ekf_state_t::getHash()},
                                                    {"image_t", image_t::getHash()},
                                                    {"imu_t", imu_t::getHash()},
                                                    {"interaction_t", interaction_t::getHash()},
                                                    {"marker_detection_t", marker_detection_t::getHash()},
                                                    {"mobile_command_t", mobile_command_t::getHash()},
                                                    {"pose_t", pose_t::getHash()},
                                                    {"position_fix_t", position_fix_t::getHash()},
                                                    {"robot_position_t", robot_position_t::getHash()},
                                                    {"status_t", status_t::getHash()},
                                                    {"wheel_ticks_t", wheel_ticks_t::getHash()}};
  REQUIRE(lcm_schema::types().size() == generated.size());
  for (const auto& [name, hash] : generated) {
    const lcm_schema::Type* t = lcm_schema::find_by_name(name);
    REQUIRE(t);
    INFO(name);
    CHECK(t->fingerprint == hash);
    CHECK(lcm_schema::find_by_fingerprint(hash) == t);
  }
}

TEST_CASE("export: every field of EKF_STATE round-trips through the CSV") {
  Rng rng(7);
  std::vector<ekf_state_t> sent;
  const std::string log = out_path("export_ekf.lcm");
  std::filesystem::remove(log);
  {
    LogWriter w(log);
    for (int k = 0; k < 50; ++k) {
      ekf_state_t m{};
      m.utime = 1700000000000000 + 5000 * k + rng.index(1000);
      m.status = static_cast<int8_t>(k % 3);
      for (double& v : m.state) v = rng.uniform(-2, 2) * std::pow(10.0, rng.uniform(-12, 3));
      for (double& v : m.covariance) v = rng.uniform(-1, 1) / 3.0 * std::pow(10.0, rng.uniform(-20, 5));
      m.last_fix_utime = k % 7 ? m.utime - 1000 * rng.index(500) : 0;
      m.fixes_accepted = static_cast<int32_t>(rng.index(100000));
      m.fixes_rejected_outlier = -static_cast<int32_t>(rng.index(1000));  // counters are signed in the type
      m.fixes_rejected_stale = static_cast<int32_t>(rng.index(2147483647));
      m.fixes_rejected_late = static_cast<int32_t>(rng.index(50));
      m.reacquisitions = static_cast<int32_t>(rng.index(5));
      for (double& v : m.bias_body) v = rng.uniform(-0.3, 0.3);
      sent.push_back(m);
      w.write(channel::kEkfState, encode(m), m.utime + 17);
      pose_t other{};  // another channel in between is not exported
      other.utime = m.utime;
      w.write(channel::kGroundTruth, encode(other), m.utime);
    }
  }
  std::ostringstream csv;
  const ExportSummary s = export_csv(log, channel::kEkfState, csv);
  CHECK(s.rows == 50);
  CHECK(s.skipped == 0);
  CHECK(s.type == "ekf_state_t");
  std::istringstream in(csv.str());
  std::string line;
  REQUIRE(std::getline(in, line));
  const std::vector<std::string> header = split_csv(line);
  std::map<std::string, size_t> col;
  for (size_t i = 0; i < header.size(); ++i) col[header[i]] = i;
  // log_timestamp, utime, status, state[4], covariance[16], last_fix_utime, five counters, bias_body[3]
  CHECK(header.size() == 1 + 1 + 1 + 4 + 16 + 1 + 5 + 3);
  CHECK(col.size() == header.size());
  size_t row = 0;
  while (std::getline(in, line)) {
    REQUIRE(row < sent.size());
    const std::vector<std::string> c = split_csv(line);
    REQUIRE(c.size() == header.size());
    auto cell = [&](const std::string& name) -> const std::string& {
      INFO(name);
      REQUIRE(col.count(name));
      return c[col.at(name)];
    };
    auto i64 = [&](const std::string& name) { return std::stoll(cell(name)); };
    auto dbl = [&](const std::string& name) { return std::stod(cell(name)); };
    const ekf_state_t& m = sent[row];
    INFO("row " << row);
    CHECK(i64("log_timestamp") == m.utime + 17);
    CHECK(i64("utime") == m.utime);
    CHECK(i64("status") == m.status);
    for (int i = 0; i < 4; ++i) CHECK(dbl("state[" + std::to_string(i) + "]") == m.state[i]);
    for (int i = 0; i < 16; ++i) CHECK(dbl("covariance[" + std::to_string(i) + "]") == m.covariance[i]);
    CHECK(i64("last_fix_utime") == m.last_fix_utime);
    CHECK(i64("fixes_accepted") == m.fixes_accepted);
    CHECK(i64("fixes_rejected_outlier") == m.fixes_rejected_outlier);
    CHECK(i64("fixes_rejected_stale") == m.fixes_rejected_stale);
    CHECK(i64("fixes_rejected_late") == m.fixes_rejected_late);
    CHECK(i64("reacquisitions") == m.reacquisitions);
    for (int i = 0; i < 3; ++i) CHECK(dbl("bias_body[" + std::to_string(i) + "]") == m.bias_body[i]);
    ++row;
  }
  CHECK(row == sent.size());
}

TEST_CASE("export: STATUS counters as name=value pairs, strings with commas quoted, a missing channel is an error") {
  const std::string log = out_path("export_status.lcm");
  std::filesystem::remove(log);
  {
    LogWriter w(log);
    status_t s{};
    s.utime = 1700000000000000;
    s.service = "ekf";
    s.state = status_t::DEGRADED;
    s.message = "late fixes, \"many\"";
    s.messages_in = 12;
    s.messages_out = 34;
    s.dropped_bad_input = 5;
    s.num_counters = 2;
    s.counter_names = {"fixes_accepted", "dropped_stale"};
    s.counter_values = {41, -3};
    w.write(channel::kStatus, encode(s), s.utime);
  }
  std::ostringstream csv;
  CHECK(export_csv(log, channel::kStatus, csv).rows == 1);
  std::istringstream in(csv.str());
  std::string h, r;
  std::getline(in, h);
  std::getline(in, r);
  const auto header = split_csv(h), row = split_csv(r);
  REQUIRE(header.size() == row.size());
  std::map<std::string, std::string> v;
  for (size_t i = 0; i < header.size(); ++i) v[header[i]] = row[i];
  CHECK(v["service"] == "ekf");
  CHECK(v["state"] == "1");
  CHECK(v["message"] == "late fixes, \"many\"");
  CHECK(v["messages_out"] == "34");
  CHECK(v["num_counters"] == "2");
  CHECK(v["counter_names=counter_values"] == "fixes_accepted=41;dropped_stale=-3");
  std::ostringstream none;
  CHECK_THROWS_WITH(export_csv(log, "NO_SUCH", none), Catch::Contains("no channel NO_SUCH"));
}

TEST_CASE("info: the committed recording is complete, every channel typed, counts as read") {
  std::map<std::string, int64_t> counts;
  read_log(kLiveLog, [&](const LogEvent& e) { ++counts[e.channel]; });
  const LogInfo info = log_info(kLiveLog);
  CHECK_FALSE(info.read.damaged());
  CHECK_FALSE(info.read.truncated);
  CHECK(info.read.file_bytes == static_cast<int64_t>(std::filesystem::file_size(kLiveLog)));
  REQUIRE(info.channels.size() == counts.size());
  int64_t bytes = 0;
  for (const ChannelInfo& c : info.channels) {
    INFO(c.channel);
    CHECK(c.count == counts[c.channel]);
    CHECK(c.type.find("unknown") == std::string::npos);
    bytes += c.bytes;
  }
  CHECK(bytes == info.read.file_bytes);  // every byte belongs to a channel's event
  for (const ChannelInfo& c : info.channels) {
    if (c.channel == channel::kImu) {
      CHECK(c.type == "imu_t");
      CHECK(c.rate_hz == Approx(200).margin(5));
    }
    if (c.channel == channel::kUltrasonic) CHECK(c.type == "position_fix_t");
  }
  const std::string text = to_text(info);
  CHECK(text.find("complete") != std::string::npos);
  CHECK(text.find("imu_t") != std::string::npos);
}

TEST_CASE("info: a truncated log and one with garbage inside say where the damage is") {
  const std::string bytes = file_bytes(kLiveLog).substr(0, 300000);
  const std::string cut = out_path("info_cut.lcm");
  std::ofstream(cut, std::ios::binary) << bytes;
  const LogInfo a = log_info(cut);
  CHECK(a.read.truncated);
  REQUIRE(a.read.regions.size() == 1);
  CHECK(a.read.regions[0].offset + a.read.regions[0].bytes == 300000);  // to the end of the file
  // the cut event began where the region begins: every byte before it is a whole event
  int64_t whole = 0;
  for (const ChannelInfo& c : a.channels) whole += c.bytes;
  CHECK(whole == a.read.regions[0].offset);
  CHECK(to_text(a).find("truncated") != std::string::npos);

  std::string g = bytes;
  g.insert(100000, "some garbage in the middle");
  const std::string garbled = out_path("info_garbage.lcm");
  std::ofstream(garbled, std::ios::binary) << g;
  const LogInfo b = log_info(garbled);
  REQUIRE(b.read.regions.size() == 2);
  CHECK(b.read.regions[0].offset <= 100000);
  CHECK(b.read.regions[0].offset + b.read.regions[0].bytes >= 100000 + 26);
  CHECK(to_text(b).find("DAMAGED") != std::string::npos);
}

TEST_CASE("info: a file that is not a log is refused as such") {
  CHECK_THROWS_AS(log_info(TANDEM_SOURCE_DIR "/README.md"), NotALogError);
}
