#include "ultrasonic/serial_port.hpp"

#include <fcntl.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <utility>

namespace tandem::ultrasonic {
namespace {

speed_t speed_of(int baud) {
  static const std::pair<int, speed_t> kSpeeds[] = {
      {50, B50},           {75, B75},           {110, B110},         {134, B134},         {150, B150},
      {200, B200},         {300, B300},         {600, B600},         {1200, B1200},       {1800, B1800},
      {2400, B2400},       {4800, B4800},       {9600, B9600},       {19200, B19200},     {38400, B38400},
      {57600, B57600},     {115200, B115200},   {230400, B230400},   {460800, B460800},   {500000, B500000},
      {576000, B576000},   {921600, B921600},   {1000000, B1000000}, {1152000, B1152000}, {1500000, B1500000},
      {2000000, B2000000}, {2500000, B2500000}, {3000000, B3000000}, {3500000, B3500000}, {4000000, B4000000}};
  for (const auto& [rate, speed] : kSpeeds)
    if (rate == baud) return speed;
  return B0;
}

}  // namespace

bool SerialPort::baud_supported(int baud) { return speed_of(baud) != B0; }

SerialPort::SerialPort(const std::string& path, int baud) : path_(path) {
  const speed_t speed = speed_of(baud);
  if (speed == B0) throw SerialError(path + ": baud rate " + std::to_string(baud) + " is not one termios can set");
  fd_ = ::open(path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd_ < 0) fail("cannot open", errno);
  termios t{};
  if (::tcgetattr(fd_, &t) != 0) fail("not a terminal (tcgetattr)", errno);
  // one reader: a second process (another service, a modem prober) would take part of the bytes
  if (::ioctl(fd_, TIOCEXCL) != 0) fail("cannot take exclusive use (TIOCEXCL)", errno);
  ::cfmakeraw(&t);  // no echo, no line editing, no CR/NL mapping, 8 bits
  t.c_cflag &= ~static_cast<tcflag_t>(PARENB | CSTOPB | CSIZE | CRTSCTS);
  t.c_cflag |= CS8 | CREAD | CLOCAL;  // 8N1, ignore modem lines
  t.c_iflag &= ~static_cast<tcflag_t>(IXON | IXOFF | IXANY);
  // VMIN 1: a read with nothing waiting fails with EAGAIN (non-blocking), so a read of 0 bytes
  // means end of file; with VMIN 0 the tty would return 0 for "nothing yet" as well
  t.c_cc[VMIN] = 1;
  t.c_cc[VTIME] = 0;
  if (::cfsetispeed(&t, speed) != 0 || ::cfsetospeed(&t, speed) != 0) fail("cannot set the baud rate", errno);
  if (::tcsetattr(fd_, TCSANOW, &t) != 0) fail("cannot configure (tcsetattr)", errno);
  ::tcflush(fd_, TCIFLUSH);  // what queued up before anyone listened is of another time
}

SerialPort::~SerialPort() {
  if (fd_ >= 0) ::close(fd_);
}

void SerialPort::fail(const std::string& what, int err) const {
  const std::string msg = path_ + ": " + what + ": " + std::strerror(err);
  if (fd_ >= 0) ::close(fd_);
  throw SerialError(msg);
}

size_t SerialPort::read_some(uint8_t* buf, size_t size) {
  for (;;) {
    const ssize_t n = ::read(fd_, buf, size);
    if (n > 0) return static_cast<size_t>(n);
    if (n == 0) throw SerialError(path_ + ": end of file (hung up)");
    if (errno == EINTR) continue;
    if (errno == EAGAIN || errno == EWOULDBLOCK) return 0;
    throw SerialError(path_ + ": read failed: " + std::strerror(errno));
  }
}

bool SerialPort::hung_up() const {
  pollfd p{fd_, POLLIN, 0};
  if (::poll(&p, 1, 0) < 0) return false;
  // asked after a read that gave nothing: a hang-up then is one even if POLLIN comes with it (a
  // ready fd that never yields bytes would call its callback on every turn of the host)
  return (p.revents & (POLLHUP | POLLERR | POLLNVAL)) != 0;
}

}  // namespace tandem::ultrasonic
