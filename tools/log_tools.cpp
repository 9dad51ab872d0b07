#include "log_tools.hpp"

#include <tandem/lcm_schema.hpp>

#include <algorithm>
#include <cinttypes>
#include <cstdio>
#include <ctime>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>

namespace tandem {
namespace {

struct ChannelAcc {
  ChannelInfo info;
  std::set<int64_t> fingerprints;
  std::vector<float> intervals_s;  // 4 bytes an event: the median needs them (the log is not held)
  Utime largest_gap_end = 0;
};

std::string fingerprint_hex(int64_t fp) {
  char b[32];
  std::snprintf(b, sizeof b, "0x%016" PRIx64, static_cast<uint64_t>(fp));
  return b;
}

std::string type_name(int64_t fp) {
  const lcm_schema::Type* t = lcm_schema::find_by_fingerprint(fp);
  return t ? t->name : "unknown (fingerprint " + fingerprint_hex(fp) + ")";
}

std::string human_bytes(int64_t b) {
  char s[32];
  if (b >= 1000000)
    std::snprintf(s, sizeof s, "%.1f MB", static_cast<double>(b) / 1e6);
  else if (b >= 1000)
    std::snprintf(s, sizeof s, "%.1f kB", static_cast<double>(b) / 1e3);
  else
    std::snprintf(s, sizeof s, "%lld B", static_cast<long long>(b));
  return s;
}

std::string utc(Utime t) {
  const std::time_t secs = static_cast<std::time_t>(t / kMicrosPerSecond);
  std::tm tm{};
  gmtime_r(&secs, &tm);
  char b[64];
  std::strftime(b, sizeof b, "%Y-%m-%d %H:%M:%S", &tm);
  char out[96];
  std::snprintf(out, sizeof out, "%s.%06lld UTC", b,
                static_cast<long long>(((t % kMicrosPerSecond) + kMicrosPerSecond) % kMicrosPerSecond));
  return out;
}

}  // namespace

LogInfo log_info(const std::string& path, double gap_s) {
  LogInfo r;
  r.path = path;
  std::map<std::string, ChannelAcc> acc;
  bool any = false;
  read_log(
      path,
      [&](const LogEvent& e) {
        ++r.events;
        if (!any || e.timestamp < r.start) r.start = e.timestamp;
        if (!any || e.timestamp > r.end) r.end = e.timestamp;
        any = true;
        ChannelAcc& c = acc[e.channel];
        if (c.info.count > 0) {
          const double dt = to_seconds(e.timestamp - c.info.last);
          c.intervals_s.push_back(static_cast<float>(dt));
          if (dt > c.info.largest_gap_s) {
            c.info.largest_gap_s = dt;
            c.largest_gap_end = e.timestamp;
          }
        } else {
          c.info.first = e.timestamp;
        }
        ++c.info.count;
        c.info.last = e.timestamp;
        c.info.bytes += e.file_bytes();
        if (e.data.size() >= 8 && c.fingerprints.size() < 8) {
          int64_t fp = 0;
          for (int i = 0; i < 8; ++i) fp = static_cast<int64_t>((static_cast<uint64_t>(fp) << 8) | e.data[i]);
          c.fingerprints.insert(fp);
        }
      },
      &r.read);
  for (auto& [name, c] : acc) {
    ChannelInfo& ci = c.info;
    ci.channel = name;
    if (c.fingerprints.empty()) {
      ci.type = "unknown (messages shorter than a fingerprint)";
    } else if (c.fingerprints.size() == 1) {
      ci.type = type_name(*c.fingerprints.begin());
    } else {
      ci.type = "mixed:";
      for (int64_t fp : c.fingerprints) ci.type += " " + type_name(fp);
    }
    const double span = to_seconds(ci.last - ci.first);
    ci.rate_hz = ci.count > 1 && span > 0 ? static_cast<double>(ci.count - 1) / span : 0;
    if (!c.intervals_s.empty()) {
      // the median of the intervals that are not 0 (several publishers on one channel, such as
      // STATUS, send in bursts)
      std::vector<float> sorted;
      for (float dt : c.intervals_s)
        if (dt > 0) sorted.push_back(dt);
      double median = 0;
      if (!sorted.empty()) {
        std::nth_element(sorted.begin(), sorted.begin() + static_cast<long>(sorted.size() / 2), sorted.end());
        median = sorted[sorted.size() / 2];
      }
      ci.gap_threshold_s = gap_s > 0 ? gap_s : 5 * median;
      for (float dt : c.intervals_s) ci.gaps += dt > ci.gap_threshold_s;
      ci.largest_gap_at_s = to_seconds(c.largest_gap_end - r.start);
    }
    r.channels.push_back(ci);
  }
  return r;
}

std::string to_text(const LogInfo& r) {
  std::ostringstream o;
  char b[512];
  const LogReadStats& st = r.read;
  o << "path:      " << r.path << "\n";
  o << "size:      " << human_bytes(st.file_bytes) << " (" << st.file_bytes << " bytes)\n";
  if (!st.damaged()) {
    o << "state:     complete (every byte is part of an event)\n";
  } else {
    o << "state:     DAMAGED: " << st.bytes_skipped << " bytes skipped in " << st.damaged_regions
      << (st.damaged_regions == 1 ? " region" : " regions") << ", " << st.repaired_headers
      << " event headers repaired (magic word with one bad byte)"
      << (st.truncated ? "; the file ends inside an event (truncated: a recorder stopped mid-write)" : "") << "\n";
    for (const auto& g : st.regions) {
      const bool at_end = g.offset + g.bytes == st.file_bytes;
      std::snprintf(b, sizeof b, "  damaged: bytes %lld-%lld (%lld bytes%s)\n", static_cast<long long>(g.offset),
                    static_cast<long long>(g.offset + g.bytes - 1), static_cast<long long>(g.bytes),
                    at_end ? ", to the end of the file" : "");
      o << b;
    }
    if (st.damaged_regions > static_cast<int64_t>(st.regions.size()))
      o << "  ... and " << st.damaged_regions - static_cast<int64_t>(st.regions.size()) << " more regions\n";
    for (int64_t off : st.repaired_offsets) o << "  repaired: event header at byte " << off << "\n";
  }
  o << "events:    " << r.events << "\n";
  o << "start:     " << utc(r.start) << " (" << r.start << " us)\n";
  o << "end:       " << utc(r.end) << " (" << r.end << " us)\n";
  std::snprintf(b, sizeof b, "duration:  %.3f s\n", to_seconds(r.end - r.start));
  o << b;
  size_t w = 7, tw = 4;
  for (const auto& c : r.channels) {
    w = std::max(w, c.channel.size());
    tw = std::max(tw, c.type.size());
  }
  std::snprintf(b, sizeof b, "%-*s  %-*s  %9s  %9s  %20s  %14s  %9s\n", static_cast<int>(w), "channel",
                static_cast<int>(tw), "type", "count", "rate Hz", "largest gap s (at s)", "gaps (over s)", "size");
  o << b;
  for (const auto& c : r.channels) {
    char gap[64], gaps[64];
    std::snprintf(gap, sizeof gap, "%.3f (%.1f)", c.largest_gap_s, c.largest_gap_at_s);
    std::snprintf(gaps, sizeof gaps, "%lld (%.3f)", static_cast<long long>(c.gaps), c.gap_threshold_s);
    std::snprintf(b, sizeof b, "%-*s  %-*s  %9lld  %9.2f  %20s  %14s  %9s\n", static_cast<int>(w), c.channel.c_str(),
                  static_cast<int>(tw), c.type.c_str(), static_cast<long long>(c.count), c.rate_hz, gap, gaps,
                  human_bytes(c.bytes).c_str());
    o << b;
  }
  return o.str();
}

std::string csv_cell(const std::string& s) {
  if (s.find_first_of(",\"\r\n") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) {
    if (c == '"') q += '"';
    q += c;
  }
  return q + "\"";
}

ExportSummary export_csv(const std::string& path, const std::string& channel, std::ostream& out) {
  ExportSummary sum;
  const lcm_schema::Type* type = nullptr;
  std::set<std::string> channels;
  std::vector<std::string> cells;
  std::string line, error;
  read_log(
      path,
      [&](const LogEvent& e) {
        if (e.channel != channel) {
          if (channels.size() < 100) channels.insert(e.channel);
          return;
        }
        if (!type) {
          type = lcm_schema::type_of(e.data.data(), e.data.size());
          if (!type) {
            ++sum.skipped;
            return;
          }
          sum.type = type->name;
          line = "log_timestamp";
          for (const std::string& c : lcm_schema::columns(*type)) line += "," + csv_cell(c);
          out << line << "\n";
        }
        if (!lcm_schema::decode_row(*type, e.data.data(), e.data.size(), &cells, &error)) {
          ++sum.skipped;
          return;
        }
        line = std::to_string(e.timestamp);
        for (const std::string& c : cells) {
          line += ',';
          line += csv_cell(c);
        }
        out << line << "\n";
        ++sum.rows;
      },
      &sum.read);
  if (!out) throw std::runtime_error("writing the CSV failed");
  if (sum.rows == 0) {
    std::string names;
    for (const auto& c : channels) names += (names.empty() ? "" : ", ") + c;
    if (sum.skipped > 0)
      throw std::runtime_error("no message on " + channel + " in " + path + " decodes as a tandem type (" +
                               std::to_string(sum.skipped) + " skipped)");
    throw std::runtime_error("no channel " + channel + " in " + path + " (it has: " + names + ")");
  }
  return sum;
}

}  // namespace tandem
