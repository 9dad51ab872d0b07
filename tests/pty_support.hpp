#pragma once
// A pseudo-terminal pair standing in for a USB serial device (test code): the test writes the
// device's bytes into the master, the code under test opens the slave by its path. Closing the
// master hangs the slave up, as pulling the adapter does.
#include <fcntl.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <vector>

namespace tandem::test {

class Pty {
 public:
  Pty() {
    master_ = ::posix_openpt(O_RDWR | O_NOCTTY | O_CLOEXEC);
    if (master_ < 0 || ::grantpt(master_) != 0 || ::unlockpt(master_) != 0) throw std::runtime_error("posix_openpt");
    char name[128];
    if (::ptsname_r(master_, name, sizeof name) != 0) throw std::runtime_error("ptsname_r");
    slave_path_ = name;
    // raw from the start, so nothing written before the reader configures it is echoed or edited
    const int s = ::open(name, O_RDWR | O_NOCTTY | O_CLOEXEC);
    if (s < 0) throw std::runtime_error("open " + slave_path_);
    termios t{};
    ::tcgetattr(s, &t);
    ::cfmakeraw(&t);
    ::tcsetattr(s, TCSANOW, &t);
    ::close(s);
    ::fcntl(master_, F_SETFL, ::fcntl(master_, F_GETFL) | O_NONBLOCK);
  }
  ~Pty() { close_master(); }
  Pty(const Pty&) = delete;
  Pty& operator=(const Pty&) = delete;

  const std::string& slave_path() const { return slave_path_; }
  int master() const { return master_; }
  // Writes all of `bytes` (waiting while the slave's buffer is full); false if it never drained.
  bool write(const std::vector<uint8_t>& bytes) {
    size_t done = 0;
    for (int spins = 0; done < bytes.size() && spins < 2000; ++spins) {
      const ssize_t n = ::write(master_, bytes.data() + done, bytes.size() - done);
      if (n > 0) {
        done += static_cast<size_t>(n);
        spins = 0;
      } else if (n < 0 && errno != EAGAIN && errno != EINTR) {
        return false;
      } else {
        ::usleep(500);
      }
    }
    return done == bytes.size();
  }
  // the device unplugged: the slave sees a hang-up
  void close_master() {
    if (master_ >= 0) ::close(master_);
    master_ = -1;
  }

 private:
  int master_ = -1;
  std::string slave_path_;
};

}  // namespace tandem::test
