// tandem_marvelmind_decode: a captured Marvelmind hedgehog byte stream (a serial dump, or stdin)
// through the ultrasonic service's parser core: one JSON object per published position on
// stdout, the packets and the dropped counts by reason on stderr.
#include "ultrasonic/marvelmind_parser.hpp"

#include <tandem/cli.hpp>

#include <CLI/CLI.hpp>

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cinttypes>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

namespace mm = tandem::ultrasonic::marvelmind;

namespace {
constexpr const char* kName = "tandem_marvelmind_decode";

void print_positions(const std::vector<mm::Packet>& packets) {
  for (const mm::Packet& packet : packets) {
    const auto* fix = std::get_if<mm::Position>(&packet);
    if (!fix) continue;
    const auto utime_device = mm::device_time_us(fix->device_time, fix->timestamp_ms);
    const std::string utime = utime_device ? std::to_string(*utime_device) : "null";
    std::printf("{\"utime_device\": %s, \"x\": %.3f, \"y\": %.3f, \"z\": %.3f, \"address\": %u, \"code\": %u}\n",
                utime.c_str(), fix->x, fix->y, fix->z, static_cast<unsigned>(fix->address),
                static_cast<unsigned>(fix->code));
  }
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "Decode a captured Marvelmind hedgehog byte stream (serial dump) with the ultrasonic service's parser:\n"
      "one JSON object per position on stdout (utime_device: the device's timestamp in us; x, y, z in m),\n"
      "the decoded packets and the dropped ones by reason on stderr. Exit 1 if no position decoded."};
  std::string input;
  app.add_option("FILE", input, "the captured bytes, or - for stdin")
      ->required()
      ->check(CLI::Validator([](std::string& s) { return s == "-" ? std::string() : CLI::ExistingFile(s); }, "FILE"));
  tandem::cli::parse(app, argc, argv);

  const bool from_stdin = input == "-";
  const int fd = from_stdin ? STDIN_FILENO : ::open(input.c_str(), O_RDONLY);
  if (fd < 0) {
    std::fprintf(stderr, "%s: cannot open %s: %s\n", kName, input.c_str(), std::strerror(errno));
    return tandem::cli::kUsageExit;
  }
  mm::Parser parser;
  std::vector<mm::Packet> packets;
  std::vector<uint8_t> chunk(4096);
  for (;;) {
    // as the service will: whatever one read returns, however it splits the frames
    const ssize_t n = ::read(fd, chunk.data(), chunk.size());
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      std::fprintf(stderr, "%s: reading %s: %s\n", kName, input.c_str(), std::strerror(errno));
      return 1;
    }
    if (n == 0) break;
    packets.clear();
    parser.feed(chunk.data(), static_cast<size_t>(n), packets);
    print_positions(packets);
    std::fflush(stdout);  // a live pipe (cat /dev/ttyACM0 | ...) shows each fix as it comes
  }
  if (!from_stdin) ::close(fd);
  packets.clear();
  parser.finish(packets);
  print_positions(packets);

  const mm::ParserCounters& c = parser.counters();
  std::string dropped;
  for (const auto& [reason, count] : c.dropped()) dropped += " " + reason + " " + std::to_string(count);
  std::fprintf(stderr,
               "%s: %" PRId64 " bytes: %" PRId64 " positions, %" PRId64 " raw IMU, %" PRId64 " fused IMU; dropped:%s\n",
               kName, c.bytes_in, c.positions, c.raw_imu, c.fused_imu, dropped.c_str());
  if (c.positions == 0) {
    std::fprintf(stderr, "%s: no position decoded from %s\n", kName, input.c_str());
    return 1;
  }
  return 0;
}
