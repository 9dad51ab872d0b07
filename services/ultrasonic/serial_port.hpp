#pragma once
// A serial device (a USB-serial adapter, a pseudo-terminal) opened raw with plain termios: 8N1, no
// flow control, no echo or line editing, the configured baud rate, non-blocking reads. What the
// Marvelmind source reads its hedgehog through; the bytes go to the pure parser core. Every failure
// is a SerialError naming the device path.
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>

namespace tandem::ultrasonic {

class SerialError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class SerialPort {
 public:
  // Opens and configures `path` (O_NOCTTY, close-on-exec); throws SerialError.
  SerialPort(const std::string& path, int baud);
  ~SerialPort();
  SerialPort(const SerialPort&) = delete;
  SerialPort& operator=(const SerialPort&) = delete;

  int fd() const { return fd_; }
  const std::string& path() const { return path_; }
  // Reads what is there, up to `size` bytes: the count, 0 when nothing is waiting. Throws
  // SerialError when the device is gone: end of file (a hang-up) or a read error (EIO when a USB
  // adapter is pulled or a pseudo-terminal's master closes).
  size_t read_some(uint8_t* buf, size_t size);
  // The descriptor reports a hang-up or an error (poll: POLLHUP, POLLERR, POLLNVAL) without data.
  bool hung_up() const;

  // The rates termios can set (50 … 4000000 baud).
  static bool baud_supported(int baud);

 private:
  [[noreturn]] void fail(const std::string& what, int err) const;
  std::string path_;
  int fd_ = -1;
};

}  // namespace tandem::ultrasonic
