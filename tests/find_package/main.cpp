// Encodes an EKF_STATE with the installed lcm-gen headers, decodes it back and checks every
// field: what another project gets from find_package(tandem) and tandem::lcmtypes.
#include <tandem/ekf_state_t.hpp>

#include <cstdio>
#include <vector>

int main() {
  tandem::ekf_state_t s{};
  s.utime = 1700000000123456;
  s.status = tandem::ekf_state_t::RUNNING;
  for (int i = 0; i < 4; ++i) s.state[i] = 0.25 * (i + 1);
  for (int i = 0; i < 16; ++i) s.covariance[i] = i % 5 == 0 ? 1e-4 : 0.0;
  s.fixes_accepted = 42;
  s.bias_body[2] = -0.0125;
  std::vector<uint8_t> buf(static_cast<size_t>(s.getEncodedSize()));
  if (s.encode(buf.data(), 0, static_cast<int>(buf.size())) != static_cast<int>(buf.size())) return 1;
  tandem::ekf_state_t d{};
  if (d.decode(buf.data(), 0, static_cast<int>(buf.size())) != static_cast<int>(buf.size())) return 1;
  bool same = d.utime == s.utime && d.status == s.status && d.fixes_accepted == 42 && d.bias_body[2] == s.bias_body[2];
  for (int i = 0; i < 4; ++i) same = same && d.state[i] == s.state[i];
  for (int i = 0; i < 16; ++i) same = same && d.covariance[i] == s.covariance[i];
  std::printf("ekf_state_t: %zu bytes, fingerprint %016llx, round trip %s\n", buf.size(),
              static_cast<unsigned long long>(tandem::ekf_state_t::getHash()), same ? "ok" : "DIFFERS");
  return same ? 0 : 1;
}
