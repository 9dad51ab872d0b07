#pragma once
// CAMERA_IMAGE <-> cv::Mat, with every size field checked against the data.
#include <tandem/image_t.hpp>

#include <opencv2/core.hpp>

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <utility>

namespace tandem::camera {

// GRAY8 (raw rows) or MJPEG (JPEG stream, quality 1-100). MJPEG needs the video and image module
// (media.hpp): without it, or if the encoder fails, std::runtime_error saying why (a fault of the
// installation, not of the image; the hosts report it on STATUS).
image_t encode_image(const cv::Mat& gray, int64_t utime, int pixelformat, int jpeg_quality);
// A GRAY8 message of width x height whose pixels are to be written: gray8_pixels() of it.
image_t gray8_image(int64_t utime, int width, int height);
// The pixels of a GRAY8 message as an image (shared: no copy).
cv::Mat gray8_pixels(image_t& m);
// An 8-bit grey image, or empty with `error` set (sizes that disagree, truncated JPEG, …). A
// GRAY8 message's image shares its pixels (valid while m is, and unchanged); the others are decoded
// (MJPEG: throws std::runtime_error without the video and image module, as encode_image).
cv::Mat decode_image(const image_t& m, std::string* error);
// The largest JPEG frame decode_image decodes (4096 x 4096 px, 16 MB grey; a 4K camera is 8.3 M):
// its pixels are allocated before the stream is read, so a few bytes can ask for any size.
inline constexpr int64_t kMaxJpegPixels = int64_t{4096} * 4096;
// The width and height a JPEG stream's frame header (SOFn) declares, read from its segments
// before any decoding; nullopt if there is none before the first scan, or the stream is cut.
std::optional<std::pair<int, int>> jpeg_frame_size(const uint8_t* data, size_t size);

}  // namespace tandem::camera
