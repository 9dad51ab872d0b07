// libFuzzer target: the guarded decode of every tandem lcmtype. The first byte picks the type,
// the rest is the message (its 8-byte hash included). A crash, a sanitizer report or a huge
// allocation is a finding; a refused message is the expected outcome for most inputs.
#include <tandem/bounded_decode.hpp>

#include <tandem/arm_command_t.hpp>
#include <tandem/arm_state_t.hpp>
#include <tandem/ekf_state_t.hpp>
#include <tandem/image_t.hpp>
#include <tandem/imu_t.hpp>
#include <tandem/interaction_t.hpp>
#include <tandem/marker_detection_t.hpp>
#include <tandem/mobile_command_t.hpp>
#include <tandem/pose_t.hpp>
#include <tandem/position_fix_t.hpp>
#include <tandem/robot_position_t.hpp>
#include <tandem/status_t.hpp>
#include <tandem/wheel_ticks_t.hpp>

#include <cstddef>
#include <cstdint>

namespace {
template <class T>
void one(const uint8_t* d, size_t n) {
  T m{};
  if (tandem::decode_bounded(m, d, n)) {
    // a message that decoded must encode again
    std::vector<uint8_t> out(static_cast<size_t>(m.getEncodedSize()));
    m.encode(out.data(), 0, static_cast<int>(out.size()));
  }
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const uint8_t* d = data + 1;
  const size_t n = size - 1;
  switch (data[0] % 13) {
    case 0:
      one<tandem::arm_command_t>(d, n);
      break;
    case 1:
      one<tandem::arm_state_t>(d, n);
      break;
    case 2:
      one<tandem::ekf_state_t>(d, n);
      break;
    case 3:
      one<tandem::image_t>(d, n);
      break;
    case 4:
      one<tandem::imu_t>(d, n);
      break;
    case 5:
      one<tandem::interaction_t>(d, n);
      break;
    case 6:
      one<tandem::marker_detection_t>(d, n);
      break;
    case 7:
      one<tandem::mobile_command_t>(d, n);
      break;
    case 8:
      one<tandem::pose_t>(d, n);
      break;
    case 9:
      one<tandem::position_fix_t>(d, n);
      break;
    case 10:
      one<tandem::robot_position_t>(d, n);
      break;
    case 11:
      one<tandem::status_t>(d, n);
      break;
    case 12:
      one<tandem::wheel_ticks_t>(d, n);
      break;
  }
  return 0;
}
