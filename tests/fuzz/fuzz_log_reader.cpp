// libFuzzer target: the lcm-logger file reader (resynchronisation past damaged events). Bytes
// that hold no event are an error (thrown), anything else must read without a crash, and no
// event may claim bytes that are not there.
#include <tandem/log_io.hpp>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <stdexcept>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::vector<uint8_t> buf(data, data + size);
  size_t claimed = 0;
  try {
    tandem::LogReadStats st;
    tandem::read_log_bytes(
        buf, [&](const tandem::LogEvent& e) { claimed += e.channel.size() + e.data.size(); }, &st);
    if (claimed > size || st.bytes_skipped > static_cast<int64_t>(size)) std::abort();
  } catch (const std::runtime_error&) {}
  return 0;
}
