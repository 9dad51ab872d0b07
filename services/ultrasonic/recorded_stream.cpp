#include "ultrasonic/recorded_stream.hpp"

#include "ultrasonic/serial_port.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>

namespace tandem::ultrasonic {

bool RecordedStream::is_recording(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

RecordedStream::RecordedStream(const std::string& path, double bytes_per_s, Utime start)
    : path_(path), bytes_per_s_(bytes_per_s), start_(start) {
  if (!(bytes_per_s > 0)) throw SerialError(path + ": recording read at a byte rate that is not positive");
  fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd_ < 0) throw SerialError(path + ": cannot open the recording: " + std::strerror(errno));
}

RecordedStream::~RecordedStream() {
  if (fd_ >= 0) ::close(fd_);
}

int64_t RecordedStream::due(Utime now) const {
  if (now <= start_) return 0;
  return static_cast<int64_t>(std::floor(to_seconds(now - start_) * bytes_per_s_));
}

size_t RecordedStream::read_due(Utime now, uint8_t* buf, size_t size) {
  if (ended_) return 0;
  const int64_t want = std::min<int64_t>(due(now) - read_, static_cast<int64_t>(size));
  if (want <= 0) return 0;
  for (;;) {
    const ssize_t n = ::read(fd_, buf, static_cast<size_t>(want));
    if (n > 0) {
      read_ += n;
      return static_cast<size_t>(n);
    }
    if (n == 0) {
      ended_ = true;
      return 0;
    }
    if (errno == EINTR) continue;
    throw SerialError(path_ + ": reading the recording failed: " + std::strerror(errno));
  }
}

}  // namespace tandem::ultrasonic
