// libFuzzer target: CAMERA_IMAGE as vision meets it, through camera::decode_image. The first
// byte chooses how the rest is read:
//   even: an encoded image_t (the bytes as they come off the bus, its 8-byte hash included);
//   odd:  fields from the next 7 bytes (width, height, row_stride, pixel format from the first
//         byte's other bits) and the remainder as the data, so the fuzzer reaches the GRAY8, RGB8
//         and JPEG checks without having to build an LCM message.
// An image that comes out is read whole, row by row with memcpy (a GRAY8 one shares the
// message's bytes: a stride or height beyond them is an ASan finding). JPEG goes through OpenCV's decoder when
// TANDEM_MEDIA_MODULE names the video and image module (run_fuzzers.sh sets it), else its load
// failure is the expected exception. A crash, a sanitizer report or a huge allocation (a header
// that declares a giant frame) is a finding.
#include "camera/image_codec.hpp"

#include <tandem/bounded_decode.hpp>
#include <tandem/image_t.hpp>

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  tandem::image_t m{};
  if (data[0] % 2 == 0) {
    if (!tandem::decode_bounded(m, data + 1, size - 1)) return 0;
  } else {
    if (size < 8) return 0;
    const int formats[] = {tandem::image_t::GRAY8, tandem::image_t::RGB8, tandem::image_t::MJPEG, 77};
    m.pixelformat = formats[(data[0] >> 1) % 4];
    m.width = data[1] | (data[2] << 8);
    m.height = data[3] | (data[4] << 8);
    m.row_stride = data[5] | (data[6] << 8);
    m.data.assign(data + 8, data + size);
    // the size field as it should be, or off by the seventh byte's value
    m.size = static_cast<int32_t>(m.data.size()) + ((data[7] & 0x80) ? (data[7] & 0x7f) - 64 : 0);
  }
  std::string error;
  try {
    const cv::Mat img = tandem::camera::decode_image(m, &error);
    // every pixel read here, in instrumented code (OpenCV's own loops are not): a row beyond the
    // message's bytes is ASan's finding in the memcpy
    std::vector<uint8_t> row(static_cast<size_t>(img.cols) * img.elemSize());
    for (int r = 0; r < img.rows; ++r) std::memcpy(row.data(), img.ptr(r), row.size());
  } catch (const std::runtime_error&) {  // no video and image module: JPEG not decodable here
  }
  return 0;
}
