#pragma once
// A non-blocking TCP client connection for a device source (the node's side of the I/O seam):
// connect without blocking the host, read what is there, write with a buffer for what the
// socket does not take at once. No protocol, no clock.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace tandem::arm {

// True if `host` is a numeric IPv4 or IPv6 address (a name would need a blocking lookup).
bool is_numeric_address(const std::string& host);

class TcpLink {
 public:
  TcpLink() = default;
  TcpLink(const TcpLink&) = delete;
  TcpLink& operator=(const TcpLink&) = delete;
  ~TcpLink() { close(); }

  // Starts connecting (TCP_NODELAY set). False and `why` if not even that works.
  bool open(const std::string& host, int port, std::string* why);
  // While connecting: 1 connected, 0 not yet, -1 failed (`why`). Once connected: 1.
  int check_connected(std::string* why);
  enum class Read { Data, Nothing, Closed, Error };
  // Appends what can be read without blocking to `out`.
  Read read_some(std::vector<uint8_t>& out, std::string* why);
  // Queues the bytes and sends what the socket takes; false on an error (`why`).
  bool write(const uint8_t* data, size_t size, std::string* why);
  bool flush(std::string* why);
  void close();
  int fd() const { return fd_; }
  bool is_open() const { return fd_ >= 0; }
  bool connected() const { return fd_ >= 0 && !connecting_; }
  size_t pending_out() const { return out_.size(); }

 private:
  int fd_ = -1;
  bool connecting_ = false;
  std::vector<uint8_t> out_;
};

}  // namespace tandem::arm
