#include "image_codec.hpp"

#include "media.hpp"

#include <opencv2/imgcodecs.hpp>  // the flags only: the codecs are media()'s
#include <opencv2/imgproc.hpp>

#include <optional>
#include <stdexcept>
#include <string>
#include <utility>

namespace tandem::camera {

std::optional<std::pair<int, int>> jpeg_frame_size(const uint8_t* d, size_t n) {
  if (n < 4 || d[0] != 0xFF || d[1] != 0xD8) return std::nullopt;
  size_t i = 2;  // after SOI: segments FF <marker> [length, 2 bytes, including itself] <payload>
  while (i + 4 <= n) {
    if (d[i] != 0xFF) return std::nullopt;
    const uint8_t marker = d[i + 1];
    if (marker == 0xFF) {  // a fill byte
      ++i;
      continue;
    }
    if (marker == 0x01 || (marker >= 0xD0 && marker <= 0xD8)) {  // TEM, RSTn, SOI: no length
      i += 2;
      continue;
    }
    if (marker == 0xDA || marker == 0xD9) return std::nullopt;  // a scan or the end before any frame header
    const size_t len = (static_cast<size_t>(d[i + 2]) << 8) | d[i + 3];
    if (len < 2 || i + 2 + len > n) return std::nullopt;
    // SOF0-15 but DHT (C4), JPG (C8) and DAC (CC): precision, height, width, components
    if (marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 && marker != 0xCC) {
      if (len < 8) return std::nullopt;
      const int height = (d[i + 5] << 8) | d[i + 6], width = (d[i + 7] << 8) | d[i + 8];
      return std::make_pair(width, height);
    }
    i += 2 + len;
  }
  return std::nullopt;
}

image_t gray8_image(int64_t utime, int width, int height) {
  image_t m{};
  m.utime = utime;
  m.width = width;
  m.height = height;
  m.pixelformat = image_t::GRAY8;
  m.row_stride = width;
  m.data.resize(static_cast<size_t>(width) * static_cast<size_t>(height));
  m.size = static_cast<int32_t>(m.data.size());
  return m;
}

cv::Mat gray8_pixels(image_t& m) {
  return cv::Mat(m.height, m.width, CV_8U, m.data.data(), static_cast<size_t>(m.row_stride));
}

image_t encode_image(const cv::Mat& gray, int64_t utime, int pixelformat, int jpeg_quality) {
  if (pixelformat != image_t::MJPEG) {
    image_t m = gray8_image(utime, gray.cols, gray.rows);
    gray.copyTo(gray8_pixels(m));
    return m;
  }
  image_t m{};
  m.utime = utime;
  m.width = gray.cols;
  m.height = gray.rows;
  m.pixelformat = pixelformat;
  // a failed encoding is not published as an empty stream: the caller's host reports it
  if (!media().encode(".jpg", gray, m.data, {cv::IMWRITE_JPEG_QUALITY, jpeg_quality}) || m.data.empty())
    throw std::runtime_error("JPEG encoding of a " + std::to_string(gray.cols) + "x" + std::to_string(gray.rows) +
                             " frame failed");
  m.row_stride = 0;
  m.size = static_cast<int32_t>(m.data.size());
  return m;
}

cv::Mat decode_image(const image_t& m, std::string* error) {
  auto fail = [&](const std::string& why) {
    if (error) *error = why;
    return cv::Mat();
  };
  if (m.width <= 0 || m.height <= 0 || m.width > 16384 || m.height > 16384)
    return fail("CAMERA_IMAGE: bad width/height");
  if (m.size != static_cast<int32_t>(m.data.size())) return fail("CAMERA_IMAGE: size disagrees with data");
  if (m.pixelformat == image_t::GRAY8) {
    if (m.row_stride < m.width) return fail("CAMERA_IMAGE: row_stride smaller than width");
    if (static_cast<int64_t>(m.row_stride) * m.height > m.size)
      return fail("CAMERA_IMAGE: data shorter than height x row_stride");
    // shared, not copied: the frame is read while its message is there (vision's handler)
    return cv::Mat(m.height, m.width, CV_8U, const_cast<uint8_t*>(m.data.data()), static_cast<size_t>(m.row_stride));
  }
  if (m.pixelformat == image_t::RGB8) {
    if (m.row_stride < 3 * m.width) return fail("CAMERA_IMAGE: row_stride smaller than 3 x width");
    if (static_cast<int64_t>(m.row_stride) * m.height > m.size)
      return fail("CAMERA_IMAGE: data shorter than height x row_stride");
    cv::Mat rgb(m.height, m.width, CV_8UC3, const_cast<uint8_t*>(m.data.data()), static_cast<size_t>(m.row_stride));
    cv::Mat gray;
    cv::cvtColor(rgb, gray, cv::COLOR_RGB2GRAY);
    return gray;
  }
  if (m.pixelformat == image_t::MJPEG) {
    // a JPEG stream starts with SOI (FFD8) and ends with EOI (FFD9); a truncated one does not
    if (m.size < 4 || m.data[0] != 0xFF || m.data[1] != 0xD8) return fail("CAMERA_IMAGE: not a JPEG stream");
    if (m.data[m.size - 2] != 0xFF || m.data[m.size - 1] != 0xD9) return fail("CAMERA_IMAGE: truncated JPEG");
    // OpenCV allocates the frame its header declares before it reads any scan data: a 3 KB
    // stream claiming 16000 x 16000 px would cost 256 MB a frame. So the header is read first and
    // must agree with the message, and the frame be at most kMaxJpegPixels.
    const auto declared = jpeg_frame_size(m.data.data(), m.data.size());
    if (!declared) return fail("CAMERA_IMAGE: JPEG without a frame header");
    if (declared->first != m.width || declared->second != m.height)
      return fail("CAMERA_IMAGE: JPEG frame header declares " + std::to_string(declared->first) + "x" +
                  std::to_string(declared->second) + ", the message " + std::to_string(m.width) + "x" +
                  std::to_string(m.height));
    if (static_cast<int64_t>(m.width) * m.height > kMaxJpegPixels)
      return fail("CAMERA_IMAGE: JPEG larger than " + std::to_string(kMaxJpegPixels) + " px");
    cv::Mat gray;
    try {
      gray = media().decode(m.data, cv::IMREAD_GRAYSCALE);
    } catch (const cv::Exception&) {
      return fail("CAMERA_IMAGE: undecodable JPEG");
    }
    if (gray.empty()) return fail("CAMERA_IMAGE: undecodable JPEG");
    if (gray.cols != m.width || gray.rows != m.height)
      return fail("CAMERA_IMAGE: JPEG size disagrees with width/height");
    return gray;
  }
  return fail("CAMERA_IMAGE: unknown pixelformat");
}

}  // namespace tandem::camera
