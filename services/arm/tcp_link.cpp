#include "tcp_link.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace tandem::arm {
namespace {
std::string err(const char* what, int e) { return std::string(what) + ": " + std::strerror(e); }
}  // namespace

bool is_numeric_address(const std::string& host) {
  in_addr a4;
  in6_addr a6;
  return inet_pton(AF_INET, host.c_str(), &a4) == 1 || inet_pton(AF_INET6, host.c_str(), &a6) == 1;
}

bool TcpLink::open(const std::string& host, int port, std::string* why) {
  close();
  sockaddr_storage addr{};
  socklen_t len = 0;
  auto* a4 = reinterpret_cast<sockaddr_in*>(&addr);
  auto* a6 = reinterpret_cast<sockaddr_in6*>(&addr);
  if (inet_pton(AF_INET, host.c_str(), &a4->sin_addr) == 1) {
    a4->sin_family = AF_INET;
    a4->sin_port = htons(static_cast<uint16_t>(port));
    len = sizeof *a4;
  } else if (inet_pton(AF_INET6, host.c_str(), &a6->sin6_addr) == 1) {
    a6->sin6_family = AF_INET6;
    a6->sin6_port = htons(static_cast<uint16_t>(port));
    len = sizeof *a6;
  } else {
    *why = "not a numeric address: " + host;
    return false;
  }
  fd_ = ::socket(addr.ss_family, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd_ < 0) {
    *why = err("socket", errno);
    return false;
  }
  const int one = 1;
  ::setsockopt(fd_, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);  // small packets at 125-500 Hz
  if (::connect(fd_, reinterpret_cast<sockaddr*>(&addr), len) == 0) {
    connecting_ = false;
    return true;
  }
  if (errno != EINPROGRESS) {
    *why = err("connect", errno);
    close();
    return false;
  }
  connecting_ = true;
  return true;
}

int TcpLink::check_connected(std::string* why) {
  if (fd_ < 0) {
    *why = "not open";
    return -1;
  }
  if (!connecting_) return 1;
  pollfd p{fd_, POLLOUT, 0};
  if (::poll(&p, 1, 0) <= 0) return 0;
  int e = 0;
  socklen_t n = sizeof e;
  if (::getsockopt(fd_, SOL_SOCKET, SO_ERROR, &e, &n) < 0) e = errno;
  if (e != 0) {
    *why = err("connect", e);
    return -1;
  }
  connecting_ = false;
  return 1;
}

TcpLink::Read TcpLink::read_some(std::vector<uint8_t>& out, std::string* why) {
  if (fd_ < 0 || connecting_) return Read::Nothing;
  uint8_t buf[8192];
  bool any = false;
  // at most 64 KiB per wake-up: a peer that floods must not hold the host's thread (the rest is
  // read on the next turn, the fd stays readable)
  for (size_t taken = 0; taken < 65536;) {
    const ssize_t n = ::recv(fd_, buf, sizeof buf, 0);
    if (n > 0) {
      out.insert(out.end(), buf, buf + n);
      any = true;
      taken += static_cast<size_t>(n);
      continue;
    }
    if (n == 0) return any ? Read::Data : Read::Closed;  // the close is seen on the next call
    if (errno == EINTR) continue;
    if (errno == EAGAIN || errno == EWOULDBLOCK) return any ? Read::Data : Read::Nothing;
    *why = err("recv", errno);
    return Read::Error;
  }
  return Read::Data;
}

bool TcpLink::write(const uint8_t* data, size_t size, std::string* why) {
  out_.insert(out_.end(), data, data + size);
  return flush(why);
}

bool TcpLink::flush(std::string* why) {
  if (fd_ < 0) {
    *why = "not open";
    return false;
  }
  if (connecting_) return true;
  size_t done = 0;
  while (done < out_.size()) {
    const ssize_t n = ::send(fd_, out_.data() + done, out_.size() - done, MSG_NOSIGNAL);
    if (n > 0) {
      done += static_cast<size_t>(n);
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) break;
    *why = err("send", errno);
    return false;
  }
  out_.erase(out_.begin(), out_.begin() + long(done));
  if (out_.size() > (1u << 16)) {  // the peer stopped reading
    *why = "send: 64 KiB not taken by the peer";
    return false;
  }
  return true;
}

void TcpLink::close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  connecting_ = false;
  out_.clear();
}

}  // namespace tandem::arm
