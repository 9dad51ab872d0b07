#pragma once
// A recording of the hedgehog's serial output (a regular file: `cat /dev/ttyACM0 > dump.bin`, or
// what tests/marvelmind_generator.hpp writes) read as the serial line would deliver it: paced at a
// byte rate from the host's timers, no descriptor to watch, so the Marvelmind node runs the same
// bytes live, in replay and in simulated time. A capture holds no inter-byte timing: the pace is
// the line's (baud / 10 bytes per second, 8N1) unless a rate is given. Every failure is a
// SerialError naming the path, as the serial port's are.
#include <tandem/time.hpp>

#include <cstddef>
#include <cstdint>
#include <string>

namespace tandem::ultrasonic {

class RecordedStream {
 public:
  // A regular file (symlinks followed) is a recording; anything else (a tty, a missing path) is not.
  static bool is_recording(const std::string& path);

  // Opens `path` read-only; its bytes become due at `bytes_per_s` from `start`. Throws SerialError.
  RecordedStream(const std::string& path, double bytes_per_s, Utime start);
  ~RecordedStream();
  RecordedStream(const RecordedStream&) = delete;
  RecordedStream& operator=(const RecordedStream&) = delete;

  // Bytes of the recording due by `now`: floor((now - start) * bytes_per_s) in all since start.
  int64_t due(Utime now) const;
  // Reads up to `size` of the bytes due by `now` and not yet read: the count, 0 when none is due or
  // the end of the file was reached (then ended()).
  size_t read_due(Utime now, uint8_t* buf, size_t size);
  bool ended() const { return ended_; }
  int64_t bytes_read() const { return read_; }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  double bytes_per_s_;
  Utime start_;
  int fd_ = -1;
  int64_t read_ = 0;
  bool ended_ = false;
};

}  // namespace tandem::ultrasonic
